"""The one frames module: the paper's ENU/FLU on one side, MAVLink's NED/FRD on the other.

* World: ENU (x east, y north, z up) <-> NED (x north, y east, z down): ``(y, x, -z)``, the same
  map both ways (positions, velocities, accelerations alike).
* Body: FLU (x forward, y left, z up) <-> FRD: ``(x, -y, -z)``, both ways (rates, torques).
* ZYX Euler angles: roll the same, pitch negated, ``yaw_ned = pi/2 - yaw_enu`` wrapped to
  (-pi, pi].
* Quaternions ``(w, x, y, z)``, Hamilton product, body-to-world:
  ``q_ned_frd = q_ned_enu (x) q_enu_flu (x) q_flu_frd`` with ``q_ned_enu = (0, sqrt 1/2, sqrt 1/2,
  0)`` and ``q_flu_frd = (0, 1, 0, 0)``.

Pure ``math`` on tuples: it runs on every telemetry and setpoint message.
"""

from __future__ import annotations

import math

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

_H = math.sqrt(0.5)
#: Rotation taking ENU world vectors to NED world vectors.
Q_NED_ENU: Quat = (0.0, _H, _H, 0.0)
#: Rotation taking FRD body vectors to FLU body vectors.
Q_FLU_FRD: Quat = (0.0, 1.0, 0.0, 0.0)


def wrap_pi(a: float) -> float:
    """``a`` wrapped to (-pi, pi]."""
    w = math.fmod(a + math.pi, 2.0 * math.pi)
    if w <= 0.0:
        w += 2.0 * math.pi
    return w - math.pi


# ------------------------------------------------------------------------------ world vectors
def enu_to_ned(v: Vec3) -> Vec3:
    """A world vector (position, velocity, acceleration) from ENU to NED."""
    return (v[1], v[0], -v[2])


def ned_to_enu(v: Vec3) -> Vec3:
    """A world vector from NED to ENU."""
    return (v[1], v[0], -v[2])


# ------------------------------------------------------------------------------- body vectors
def flu_to_frd(v: Vec3) -> Vec3:
    """A body vector (rates, torques, forces) from FLU to FRD."""
    return (v[0], -v[1], -v[2])


def frd_to_flu(v: Vec3) -> Vec3:
    """A body vector from FRD to FLU."""
    return (v[0], -v[1], -v[2])


# ------------------------------------------------------------------------------------- Euler
def euler_enu_to_ned(e: Vec3) -> Vec3:
    """ZYX Euler (roll, pitch, yaw) of FLU w.r.t. ENU -> of FRD w.r.t. NED."""
    return (e[0], -e[1], wrap_pi(0.5 * math.pi - e[2]))


def euler_ned_to_enu(e: Vec3) -> Vec3:
    """ZYX Euler of FRD w.r.t. NED -> of FLU w.r.t. ENU."""
    return (e[0], -e[1], wrap_pi(0.5 * math.pi - e[2]))


# -------------------------------------------------------------------------------- quaternions
def quat_mul(a: Quat, b: Quat) -> Quat:
    """Hamilton product ``a (x) b``."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


def quat_conj(q: Quat) -> Quat:
    return (q[0], -q[1], -q[2], -q[3])


def quat_normalise(q: Quat) -> Quat:
    """``q / |q|``; raises ValueError for a zero or non-finite quaternion."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if not (n > 0.0 and math.isfinite(n)):
        raise ValueError(f"cannot normalise quaternion {q}")
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def quat_rotate(q: Quat, v: Vec3) -> Vec3:
    """``q v q*``: a body vector expressed in the world frame (unit ``q``)."""
    w, x, y, z = q
    vx, vy, vz = v
    # t = 2 (q_vec x v); v' = v + w t + q_vec x t
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (vx + w * tx + y * tz - z * ty,
            vy + w * ty + z * tx - x * tz,
            vz + w * tz + x * ty - y * tx)


def quat_from_rotation_vector(v: Vec3) -> Quat:
    """The rotation by |v| (rad) about ``v``: ``exp(v / 2)`` (ArduPilot's
    ``Quaternion::from_axis_angle(Vector3f)``)."""
    angle = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if angle < 1e-12:
        return (1.0, 0.5 * v[0], 0.5 * v[1], 0.5 * v[2])
    s = math.sin(0.5 * angle) / angle
    return (math.cos(0.5 * angle), s * v[0], s * v[1], s * v[2])


def rotation_vector(q: Quat) -> Vec3:
    """The rotation vector (axis times angle, the angle wrapped to (-pi, pi]) of unit ``q``:
    ``2 log q``, the inverse of :func:`quat_from_rotation_vector` (ArduPilot's
    ``Quaternion::to_axis_angle``)."""
    w, x, y, z = q
    n = math.sqrt(x * x + y * y + z * z)
    if n < 1e-12:
        k = 2.0 if w >= 0.0 else -2.0
        return (k * x, k * y, k * z)
    k = wrap_pi(2.0 * math.atan2(n, w)) / n
    return (k * x, k * y, k * z)


def quat_from_euler(e: Vec3) -> Quat:
    """ZYX Euler (roll, pitch, yaw) -> body-to-world unit quaternion ``qz qy qx``."""
    hr, hp, hy = 0.5 * e[0], 0.5 * e[1], 0.5 * e[2]
    cr, sr = math.cos(hr), math.sin(hr)
    cp, sp = math.cos(hp), math.sin(hp)
    cy, sy = math.cos(hy), math.sin(hy)
    return (cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy)


def euler_from_quat(q: Quat) -> Vec3:
    """Body-to-world quaternion (normalised here) -> ZYX Euler; pitch in [-pi/2, pi/2]."""
    w, x, y, z = quat_normalise(q)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    pitch = math.asin(1.0 if s > 1.0 else -1.0 if s < -1.0 else s)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return (roll, pitch, yaw)


def quat_enu_to_ned(q_enu_flu: Quat) -> Quat:
    """Attitude of FLU w.r.t. ENU -> of FRD w.r.t. NED (``q_ned_enu (x) q (x) q_flu_frd``)."""
    return quat_mul(quat_mul(Q_NED_ENU, q_enu_flu), Q_FLU_FRD)


def quat_ned_to_enu(q_ned_frd: Quat) -> Quat:
    """Attitude of FRD w.r.t. NED -> of FLU w.r.t. ENU."""
    return quat_mul(quat_mul(quat_conj(Q_NED_ENU), q_ned_frd), quat_conj(Q_FLU_FRD))


def quat_from_matrix(r: tuple[Vec3, Vec3, Vec3]) -> Quat:
    """Rotation matrix (rows) -> unit quaternion with w >= 0 (Shepperd's method)."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = r
    tr = m00 + m11 + m22
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = (0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s)
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        q = ((m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s)
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        q = ((m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        q = ((m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s)
    return q if q[0] >= 0.0 else (-q[0], -q[1], -q[2], -q[3])


# ------------------------------------------------------------------------------- yaw, geodesy
def yaw_ned_to_enu(yaw_ned_rad: float) -> float:
    """Heading: ``pi/2 - yaw`` wrapped (the same map both ways)."""
    return wrap_pi(0.5 * math.pi - yaw_ned_rad)


def yaw_enu_to_ned(yaw_enu_rad: float) -> float:
    """Heading the other way (the same map as :func:`yaw_ned_to_enu`)."""
    return wrap_pi(0.5 * math.pi - yaw_enu_rad)


def yaw_rate_ned_to_enu(rate_ned_rad_s: float) -> float:
    """Yaw rate about down -> about up (the same map both ways)."""
    return -rate_ned_rad_s


#: WGS-84 equatorial radius (m), for the flat-earth local <-> geodetic map.
EARTH_RADIUS_M = 6378137.0


def ned_to_geodetic(pos_ned_m: Vec3, lat0_deg: float, lon0_deg: float,
                    alt0_m: float) -> tuple[float, float, float]:
    """Local NED about a home point -> (lat deg, lon deg, alt m AMSL), flat-earth (small areas)."""
    lat = lat0_deg + math.degrees(pos_ned_m[0] / EARTH_RADIUS_M)
    lon = lon0_deg + math.degrees(pos_ned_m[1] / (EARTH_RADIUS_M * math.cos(math.radians(
        lat0_deg))))
    return (lat, lon, alt0_m - pos_ned_m[2])


def geodetic_to_ned(lat_deg: float, lon_deg: float, alt_m: float, lat0_deg: float,
                    lon0_deg: float, alt0_m: float) -> Vec3:
    """(lat deg, lon deg, alt m AMSL) -> local NED about a home point: the inverse of
    :func:`ned_to_geodetic` (the same flat earth)."""
    north = math.radians(lat_deg - lat0_deg) * EARTH_RADIUS_M
    east = math.radians(lon_deg - lon0_deg) * EARTH_RADIUS_M * math.cos(math.radians(lat0_deg))
    return (north, east, alt0_m - alt_m)
