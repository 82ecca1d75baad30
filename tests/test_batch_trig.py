"""The batch engine's sines and cosines (``arrays.sincos``, ``Trig``): the values of
``math.sin`` and ``math.cos`` (libm's, as the scalar simulator's) bit for bit, whether the pair
comes from numba's compiled loop or from numpy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smc_offboard.batch import arrays
from smc_offboard.batch.trig import Trig

SPECIAL = [0.0, -0.0, math.pi, -math.pi / 2, 1e-310, 5e-324, 1e16 + 1, 2.0**52, 710.0, 1e22,
           1e300, -1e300, math.inf, -math.inf, math.nan]


def _values() -> np.ndarray:
    rng = np.random.default_rng(23)
    return np.concatenate([SPECIAL, rng.uniform(-4.0, 4.0, 20000), rng.uniform(-1e6, 1e6, 5000),
                           1e-3 * rng.standard_normal(5000)])


def _bits(a: np.ndarray) -> list[int]:
    """Each value's bits (every NaN one value)."""
    return [-1 if math.isnan(v) else int(np.float64(v).view(np.int64)) for v in a.tolist()]


@pytest.mark.parametrize("compiled", [True, False])
@pytest.mark.filterwarnings("ignore:invalid value encountered")
def test_sincos_is_libms_sin_and_cos_bit_for_bit(compiled: bool,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    if not compiled:  # numpy's pair, as without numba
        monkeypatch.setattr(arrays, "compiled_sincos", lambda: None)
    x = _values()
    s, c = arrays.sincos(x)
    assert _bits(s) == _bits(np.array([math.sin(v) if math.isfinite(v) else math.nan
                                        for v in x.tolist()]))
    assert _bits(c) == _bits(np.array([math.cos(v) if math.isfinite(v) else math.nan
                                        for v in x.tolist()]))
    strided = np.repeat(x, 3)[::3]  # a row of a stack: not contiguous
    s2, c2 = arrays.sincos(strided)
    assert _bits(s2) == _bits(s) and _bits(c2) == _bits(c)


@pytest.mark.filterwarnings("ignore:invalid value encountered")
def test_trig_gives_each_arrays_pair_stored_or_not() -> None:
    x = _values()
    phi, theta, psi = x[:100], x[100:200], x[200:300]
    trig = Trig((phi, theta, psi))
    other = x[300:400] * 0.5
    assert trig.cos(other) is trig.cos(other)  # kept for the sine's ask
    for a in (phi, theta, psi, other):
        assert _bits(trig.sin(a)) == _bits(np.sin(a)) and _bits(trig.cos(a)) == _bits(np.cos(a))
    sub = np.array([3, 1, 4, 1, 5])
    part = trig.subset(sub, (phi[sub], theta[sub], psi[sub]))
    assert _bits(part.sin(psi[sub])) == _bits(part.sin(part._a[2]))
    assert _bits(part.cos(part._a[0])) == _bits(np.cos(phi)[sub])
