"""Python's float arithmetic where numba's differs in the last bit, for the compiled loops
(:mod:`.compiled` puts these in place of :func:`smc_offboard.autopilots.px4_cascade.hypot` and
``square``): ``math.hypot`` is CPython's own algorithm, not libm's ``hypot``; ``x ** 2`` is
libm's ``pow``, which LLVM would fold into ``x * x``. Each equals Python's to the last bit
(``tests/test_sim_compiled_cascade.py``)."""

from __future__ import annotations

import math
import sys


def _two_sum(csum: float, x: float, frac: float) -> tuple[float, float]:
    """csum + x and the error it lost, added to ``frac`` (CPython's compensated sum)."""
    old = csum
    csum += x
    return csum, frac + ((old - csum) + x)


def _split(x: float) -> tuple[float, float]:
    """Veltkamp's split of x into hi + lo, each of 26 bits (Dekker 5.5-5.6)."""
    t = x * 134217729.0
    hi = t - (t - x)
    return hi, x - hi


def _mul12(x: float, y: float) -> tuple[float, float]:
    """x y = z + zz exactly (Dekker's mul12; what fma(x, y, -z) gives as zz)."""
    xh, xl = _split(x)
    yh, yl = _split(y)
    p, q = xh * yh, xh * yl + xl * yh
    z = p + q
    return z, p - z + q + xl * yl


def _norm_311(ax: float, ay: float, mx: float, max_e: int) -> float:
    """CPython 3.10-3.11 ``vector_norm`` of two finite magnitudes (max ``mx`` > 0)."""
    csum, f1, f2, f3 = 1.0, 0.0, 0.0, 0.0
    if max_e < -1023:  # ldexp(1, -max_e) would overflow: divide by the largest
        x = ax / mx
        csum, f1 = _two_sum(csum, x * x, f1)
        x = ay / mx
        csum, f1 = _two_sum(csum, x * x, f1)
        return mx * math.sqrt(csum - 1.0 + f1)
    scale = math.ldexp(1.0, -max_e)
    hi, lo = _split(ax * scale)
    csum, f1 = _two_sum(csum, hi * hi, f1)
    csum, f2 = _two_sum(csum, 2.0 * hi * lo, f2)
    f3 += lo * lo
    hi, lo = _split(ay * scale)
    csum, f1 = _two_sum(csum, hi * hi, f1)
    csum, f2 = _two_sum(csum, 2.0 * hi * lo, f2)
    f3 += lo * lo
    h = math.sqrt(csum - 1.0 + (f1 + f2 + f3))
    hi, lo = _split(h)
    csum, f1 = _two_sum(csum, -hi * hi, f1)
    csum, f2 = _two_sum(csum, -2.0 * hi * lo, f2)
    csum, f3 = _two_sum(csum, -lo * lo, f3)
    x = csum - 1.0 + (f1 + f2 + f3)
    return (h + x / (2.0 * h)) / scale


def _norm_312(ax: float, ay: float, mx: float, max_e: int) -> float:
    """CPython 3.12+ ``vector_norm`` of two finite magnitudes (max ``mx`` > 0)."""
    if max_e < -1023:  # subnormal: lifted to normal numbers
        dmin = 2.2250738585072014e-308
        m2 = mx / dmin
        return dmin * _norm_312(ax / dmin, ay / dmin, m2, math.frexp(m2)[1])
    scale = math.ldexp(1.0, -max_e)
    csum, f1, f2 = 1.0, 0.0, 0.0
    x = ax * scale
    hi, lo = _mul12(x, x)
    s = csum + hi
    f2 += (csum - s) + hi
    csum, f1 = s, f1 + lo
    x = ay * scale
    hi, lo = _mul12(x, x)
    s = csum + hi
    f2 += (csum - s) + hi
    csum, f1 = s, f1 + lo
    h = math.sqrt(csum - 1.0 + (f1 + f2))
    hi, lo = _mul12(-h, h)
    s = csum + hi
    f2 += (csum - s) + hi
    csum, f1 = s, f1 + lo
    x = csum - 1.0 + (f1 + f2)
    h += x / (2.0 * h)
    return h / scale


_HYPOT_311 = sys.version_info < (3, 12)


def cpython_hypot(x: float, y: float) -> float:
    """``math.hypot(x, y)`` to the last bit: CPython's own algorithm (``Modules/mathmodule.c``,
    ``vector_norm``; numba's hypot is libm's, which differs in the last bit about once in 300)."""
    ax, ay = abs(x), abs(y)
    mx = ax if ax > ay else (ay if ay > 0.0 else 0.0)
    if math.isinf(ax) or math.isinf(ay):
        return math.inf
    if math.isnan(ax) or math.isnan(ay):
        return math.nan
    if mx == 0.0:
        return mx
    max_e = math.frexp(mx)[1]
    return _norm_311(ax, ay, mx, max_e) if _HYPOT_311 else _norm_312(ax, ay, mx, max_e)


def libm_square(x: float) -> float:
    """``x ** 2`` as Python computes it, libm's ``pow(x, 2)``: the exponent is made at run
    time (2 + 0 x, 2 for every finite x) so that LLVM does not fold the call into ``x * x``."""
    if math.isinf(x):
        return math.inf
    return math.pow(x, 2.0 + 0.0 * x)
