"""Client compatibility: the real MAVSDK library (``pip install mavsdk``: the native binding,
its ``libcmavsdk`` inside the wheel) flies the SITL as it flies PX4 SITL, through Action,
Offboard, Mission / MissionRaw, Param and Telemetry, on the API link (``udpin`` as the MAVSDK
examples connect). The tests skip, saying why, only when the library cannot be loaded.

The SITL runs free at ``--speed 4`` (MAVSDK's own timeouts are wall-clock); the offboard
tests at 2, since MAVSDK re-sends their setpoints on the wall clock and COM_OF_LOSS_T (1 s) is
simulated time. Every wait is bounded and polls telemetry, so a busy machine only makes them
slower.
"""

from __future__ import annotations

import asyncio
import math
import socket
import subprocess
import sys
import time
from collections.abc import Awaitable, Callable

import pytest

pytestmark = [pytest.mark.loopback, pytest.mark.slow]

try:  # the native binding loads libcmavsdk.so on import
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.mission import MissionAsync
    from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
    from mavsdk.asyncio.plugins.offboard import OffboardAsync
    from mavsdk.asyncio.plugins.param import ParamAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.plugins.mission import MissionItem, MissionPlan
    from mavsdk.plugins.mission_raw import MissionItem as RawItem
    from mavsdk.plugins.offboard import (
        Attitude,
        PositionGlobalYaw,
        PositionNedYaw,
        VelocityBodyYawspeed,
    )
    from mavsdk.plugins.telemetry import FlightMode
except Exception as exc:  # noqa: BLE001 - ImportError or the shared library failing to load
    pytest.skip(f"MAVSDK cannot start here: {exc}", allow_module_level=True)

HOME = (47.397742, 8.545594, 488.0)  # params/sitl.yaml SIM_HOME_*
SPEED = 4.0
OFFBOARD_SPEED = 2.0


def _free_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = int(s.getsockname()[1])
    s.close()
    return port


class Flight:
    """A SITL child process and a MAVSDK instance connected to its API link."""

    def __init__(self, *sitl_args: str, speed: float = SPEED) -> None:
        self.port = _free_port()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "smc_sitl.cli", "--quiet", "--gcs-port", "0", "--api-port",
             "0", "--gcs-remote", "127.0.0.1:9", "--api-remote", f"127.0.0.1:{self.port}",
             "--speed", f"{speed:g}", *sitl_args], stderr=subprocess.PIPE, text=True)

    async def __aenter__(self) -> Flight:
        self.mavsdk = Mavsdk(Configuration.create_with_component_type(
            ComponentType.GROUND_STATION))
        await self.mavsdk.add_any_connection(f"udpin://127.0.0.1:{self.port}")
        system = await self.mavsdk.first_autopilot(timeout_s=20.0)
        assert system is not None, "MAVSDK found no autopilot"
        self.system = system
        self.action = ActionAsync(system)
        self.telemetry = TelemetryAsync(system)
        self.offboard = OffboardAsync(system)
        self.param = ParamAsync(system)
        self.mission = MissionAsync(system)
        self.mission_raw = MissionRawAsync(system)
        await self.until(self._healthy, 20.0, "health all ok")
        return self

    async def __aexit__(self, *exc: object) -> None:
        self.mavsdk.destroy()
        self.proc.terminate()
        try:
            self.proc.wait(5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        err = self.proc.stderr.read() if self.proc.stderr else ""
        if self.proc.stderr:
            self.proc.stderr.close()
        assert "Traceback" not in err, err

    async def _healthy(self) -> bool:
        h = await self.telemetry.health()
        return bool(h.is_gyrometer_calibration_ok and h.is_accelerometer_calibration_ok
                    and h.is_magnetometer_calibration_ok and h.is_local_position_ok
                    and h.is_global_position_ok and h.is_home_position_ok and h.is_armable)

    async def until(self, cond: Callable[[], Awaitable[bool]], timeout_s: float,
                    what: str) -> None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if await cond():
                return
            await asyncio.sleep(0.1)
        raise AssertionError(f"timed out waiting for {what}")

    async def rel_alt(self) -> float:
        return float((await self.telemetry.position()).relative_altitude_m)

    async def ned(self) -> tuple[float, float, float]:
        p = (await self.telemetry.position_velocity_ned()).position
        return p.north_m, p.east_m, p.down_m

    async def mode(self) -> FlightMode:
        return await self.telemetry.flight_mode()

    async def armed(self) -> bool:
        return bool(await self.telemetry.armed())


def run(coro: Awaitable[None]) -> None:
    asyncio.run(coro)  # type: ignore[arg-type]


def test_telemetry_action_takeoff_goto_return_to_launch():
    async def go() -> None:
        async with Flight() as f:
            # Telemetry: GPS (GPS_RAW_INT), home, health, flight mode
            gps = await f.telemetry.gps_info()
            assert gps.num_satellites >= 6 and gps.fix_type.name == "FIX_3D"
            home = await f.telemetry.home()
            assert (home.latitude_deg, home.longitude_deg) == pytest.approx(HOME[:2], abs=1e-6)
            assert home.absolute_altitude_m == pytest.approx(HOME[2], abs=0.1)
            assert await f.mode() == FlightMode.POSCTL
            # Action: takeoff altitude through MIS_TAKEOFF_ALT, arm, take off, reach it, hold
            await f.action.set_takeoff_altitude(4.0)
            assert await f.action.get_takeoff_altitude() == pytest.approx(4.0)
            await f.action.arm()
            await f.action.takeoff()
            await f.until(lambda: _near(f.rel_alt(), 4.0, 0.2), 20.0, "take-off altitude")
            await f.until(lambda: _is(f.mode(), FlightMode.HOLD), 10.0, "Hold after take-off")
            # goto_location: 15 m north of home at 6 m, facing east
            lat = HOME[0] + math.degrees(15.0 / 6378137.0)
            await f.action.goto_location(lat, HOME[1], HOME[2] + 6.0, 90.0)
            await f.until(lambda: _at_rest(f, (15.0, 0.0, -6.0), 0.5), 25.0, "goto target")
            heading = (await f.telemetry.heading()).heading_deg
            assert heading == pytest.approx(90.0, abs=3.0)
            # RTL with RTL_RETURN_ALT = 8 m: climbs to 8 m, flies home at 8 m, lands, disarms
            await f.param.set_param_float("RTL_RETURN_ALT", 8.0)
            await f.param.set_param_float("RTL_DESCEND_ALT", 8.0)
            assert await f.action.get_return_to_launch_altitude() == pytest.approx(8.0)
            track: list[tuple[float, float]] = []  # every position message: simulated time
            recorder = asyncio.create_task(_record_track(f, track))
            await f.action.return_to_launch()
            await f.until(lambda: _is(f.mode(), FlightMode.RETURN_TO_LAUNCH), 5.0, "RTL mode")
            await f.until(lambda: _not(f.armed()), 60.0, "RTL to land and disarm")
            recorder.cancel()
            # the leg home, before it first gets within 2 m of home: at RTL_RETURN_ALT (the
            # climb's own overshoot from hover, ~0.55 m, is the position loop's, not RTL's)
            home_at = next(i for i, (dist, _alt) in enumerate(track) if dist < 2.0)
            leg = [alt for dist, alt in track[:home_at] if dist < 10.0]
            assert len(leg) >= 5, track
            assert max(abs(alt - 8.0) for alt in leg) <= 0.3, leg
            n, e, _d = await f.ned()
            assert math.hypot(n, e) < 1.0
            # land: a second take-off and Action.land()
            await f.action.arm()
            await f.action.takeoff()
            await f.until(lambda: _near(f.rel_alt(), 4.0, 0.3), 20.0, "take-off again")
            await f.action.land()
            await f.until(lambda: _not(f.armed()), 30.0, "land and disarm")

    run(go())


def test_offboard_start_after_one_setpoint_position_body_velocity_attitude():
    async def go() -> None:
        async with Flight(speed=OFFBOARD_SPEED) as f:
            await f.action.arm()
            # as the MAVSDK examples: one setpoint, then start (PX4 accepts at once)
            await f.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -3.0, 0.0))
            await f.offboard.start()
            assert await f.offboard.is_active()
            await f.until(lambda: _is(f.mode(), FlightMode.OFFBOARD), 5.0, "OFFBOARD")
            await f.until(lambda: _at(f.ned(), (0.0, 0.0, -3.0), 0.2), 20.0, "position NED")
            await f.offboard.set_position_ned(PositionNedYaw(3.0, -2.0, -4.0, 90.0))
            await f.until(lambda: _at(f.ned(), (3.0, -2.0, -4.0), 0.2), 20.0, "second point")
            await f.until(lambda: _near(_heading(f), 90.0, 2.0), 10.0, "facing east")
            # body velocity (MAV_FRAME_BODY_NED): facing east, 1 m/s forward = east
            n0, e0, d0 = await f.ned()
            for _ in range(20):
                await f.offboard.set_velocity_body(VelocityBodyYawspeed(1.0, 0.0, 0.0, 0.0))
                await asyncio.sleep(0.1)
            n1, e1, d1 = await f.ned()
            assert e1 - e0 > 2.0 and abs(n1 - n0) < 1.0 and abs(d1 - d0) < 0.5
            # a body yaw rate turns the heading (yaw_rate is used)
            h0 = (await f.telemetry.heading()).heading_deg
            for _ in range(15):
                await f.offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 30.0))
                await asyncio.sleep(0.1)
            h1 = (await f.telemetry.heading()).heading_deg
            assert (h1 - h0) % 360.0 > 15.0
            # Param: the hover throttle, and an attitude setpoint flown with it holds height
            hover = await f.param.get_param_float("MPC_THR_HOVER")
            assert 0.2 < hover < 0.35  # this vehicle's, not PX4's usual 0.5
            z0 = (await f.ned())[2]
            for _ in range(20):
                await f.offboard.set_attitude(Attitude(0.0, 0.0, h1, hover))
                await asyncio.sleep(0.1)
            assert abs((await f.ned())[2] - z0) < 0.5
            await f.offboard.stop()
            await f.until(lambda: _is(f.mode(), FlightMode.HOLD), 5.0, "Hold after stop")
            await f.action.land()
            await f.until(lambda: _not(f.armed()), 40.0, "land and disarm")

    run(go())


def test_offboard_position_global_starts_offboard():
    async def go() -> None:
        async with Flight(speed=OFFBOARD_SPEED) as f:
            await f.action.arm()
            lat = HOME[0] + math.degrees(4.0 / 6378137.0)
            sp = PositionGlobalYaw(lat, HOME[1], 3.0, 0.0,
                                   PositionGlobalYaw.AltitudeType.REL_HOME)
            await f.offboard.set_position_global(sp)
            await f.offboard.start()
            await f.until(lambda: _at(f.ned(), (4.0, 0.0, -3.0), 0.3), 25.0, "global target")
            await f.offboard.stop()
            await f.action.land()

    run(go())


def test_mission_raw_and_mission_upload_download_start_progress():
    async def go() -> None:
        async with Flight() as f:
            n_lat = HOME[0] + math.degrees(10.0 / 6378137.0)
            e_lon = HOME[1] + math.degrees(8.0 / (6378137.0 * math.cos(math.radians(HOME[0]))))

            def raw(seq: int, cmd: int, lat: float, lon: float, alt: float,
                    p1: float = 0.0) -> RawItem:
                return RawItem(seq, 6, cmd, int(seq == 0), 1, p1, 0.0, 0.0, math.nan,
                               int(round(lat * 1e7)), int(round(lon * 1e7)), alt, 0)

            items = [raw(0, 22, HOME[0], HOME[1], 4.0), raw(1, 16, n_lat, HOME[1], 5.0),
                     raw(2, 19, n_lat, e_lon, 5.0, 1.0), raw(3, 21, n_lat, e_lon, 0.0)]
            # MissionRaw: upload, download the same items back
            await f.mission_raw.upload_mission(items)
            back = await f.mission_raw.download_mission()
            assert [(i.seq, i.command, i.x, i.y) for i in back] == [
                (i.seq, i.command, i.x, i.y) for i in items]
            assert [i.z for i in back] == pytest.approx([i.z for i in items])
            # geofence and rally lists exist (empty)
            assert await f.mission_raw.download_geofence() == []
            # start (arm, AUTO.MISSION) and follow the progress to the end
            await f.action.arm()
            await f.mission_raw.start_mission()
            seen = set()
            end = time.monotonic() + 90.0
            while time.monotonic() < end:
                prog = await f.mission_raw.mission_progress()
                seen.add(prog.current)
                if not await f.armed() and len(seen) > 2:
                    break
                await asyncio.sleep(0.2)
            assert {1, 2, 3} <= seen
            assert not await f.armed()
            n, e, _d = await f.ned()
            assert (n, e) == pytest.approx((10.0, 8.0), abs=1.5)
            # the Mission plugin (high level) uploads, downloads and clears too
            plan = MissionPlan([MissionItem(n_lat, HOME[1], 5.0, 3.0, True, math.nan,
                                            math.nan, MissionItem.CameraAction.NONE,
                                            math.nan, math.nan, 1.0, math.nan, math.nan,
                                            MissionItem.VehicleAction.NONE)])
            await f.mission.upload_mission(plan)
            got = await f.mission.download_mission()
            assert len(got.mission_items) == 1
            assert got.mission_items[0].latitude_deg == pytest.approx(n_lat, abs=1e-7)
            await f.mission.clear_mission()
            assert await f.mission_raw.download_mission() == []

    run(go())


# ------------------------------------------------------------------------------- helpers
async def _heading(f: Flight) -> float:
    return float((await f.telemetry.heading()).heading_deg)


async def _at_rest(f: Flight, target: tuple[float, float, float], tol: float) -> bool:
    """Within ``tol`` of ``target`` (NED) and still (< 0.1 m/s): a manoeuvre that starts
    from here starts from the same state whatever the wall-clock delay before it."""
    pv = await f.telemetry.position_velocity_ned()
    p, v = pv.position, pv.velocity
    return (all(abs(a - b) <= tol for a, b in zip((p.north_m, p.east_m, p.down_m), target,
                                                   strict=True))
            and math.sqrt(v.north_m_s**2 + v.east_m_s**2 + v.down_m_s**2) < 0.1)


async def _record_track(f: Flight, track: list[tuple[float, float]]) -> None:
    """(horizontal distance from home, altitude above it) of every position message: the
    SITL's stream in simulated time, however late a loaded machine delivers it."""
    k = math.radians(1.0) * 6378137.0
    async for p in f.telemetry.subscribe_position():
        n = (p.latitude_deg - HOME[0]) * k
        e = (p.longitude_deg - HOME[1]) * k * math.cos(math.radians(HOME[0]))
        track.append((math.hypot(n, e), float(p.relative_altitude_m)))


async def _near(v: Awaitable[float], target: float, tol: float) -> bool:
    return abs(await v - target) <= tol


async def _is(v: Awaitable[object], target: object) -> bool:
    return await v == target


async def _not(v: Awaitable[bool]) -> bool:
    return not await v


async def _at(v: Awaitable[tuple[float, float, float]], target: tuple[float, float, float],
              tol: float) -> bool:
    p = await v
    return all(abs(a - b) <= tol for a, b in zip(p, target, strict=True))
