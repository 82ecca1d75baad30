"""``smc-sitl``: the command line of the SITL flight controller.

    smc-sitl                                  # PX4 ports, real time, on the ground at the origin
    smc-sitl --scenario s3 --spawn scenario --lockstep
    smc-sitl --out udp:127.0.0.1:14551 --speed 5
    smc-sitl --lockstep --conditions windy --seed 7   # estimate, link, wind, mismatch
    smc-sitl --autopilot ardupilot --vehicle ardupilot-quad   # ArduCopter: tcp:127.0.0.1:5760
    smc-sitl --autopilot ardupilot --tcp 0 --out udp:127.0.0.1:14550   # any free TCP port
    smc-sitl --serial pty,57600 --lockstep    # a new pseudo-terminal: prints serial:/dev/pts/N
    smc-sitl --serial /dev/ttyUSB0,921600     # a serial device (USB adapter, socat pty)
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import signal
import sys
import threading
from collections.abc import Sequence
from pathlib import Path

from smc_offboard.conditions import condition_path, load_conditions
from smc_offboard.core import frames
from smc_offboard.core.params import PARAMS_DIR, load_scenario, load_vehicle, plant_params
from smc_offboard.core.params_check import ParamError
from smc_offboard.sim.disturbances import make_disturbance
from smc_offboard.sim.loop import initial_state
from smc_sitl.clock import request_realtime_priority
from smc_sitl.config import load_sitl
from smc_sitl.mavlink_serial import SerialLink, attach_serial, parse_serial
from smc_sitl.server import Sitl
from smc_sitl.streams import LinkSpec


def _host_port(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, got {text!r}")
    return host, int(port)


def _out(text: str) -> tuple[str, int]:
    if not text.startswith("udp:"):
        raise argparse.ArgumentTypeError(f"expected udp:HOST:PORT, got {text!r}")
    return _host_port(text[4:])


def _serial(text: str) -> tuple[str, int]:
    try:
        return parse_serial(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _positive(text: str) -> float:
    v = float(text)
    if not v > 0.0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return v


def _seed(text: str) -> int:
    v = int(text)
    if not 0 <= v < 2**32:
        raise argparse.ArgumentTypeError(f"seed must be within 0..2^32-1, got {text}")
    return v


def _port(text: str) -> int:
    v = int(text)
    if not 0 <= v < 65536:
        raise argparse.ArgumentTypeError(f"port out of range: {text}")
    return v


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="smc-sitl", description=(
        "Python quadrotor SITL speaking MAVLink 2 over UDP like PX4 SITL: the GCS link binds "
        "--gcs-port and speaks first to 127.0.0.1:14550, the API link binds --api-port and "
        "speaks to 127.0.0.1:14540; each then replies to its last peer."))
    p.add_argument("--params", type=Path, default=PARAMS_DIR, metavar="DIR",
                   help="parameter directory (vehicle.yaml, sitl.yaml, scenarios/)")
    p.add_argument("--autopilot", choices=("px4", "ardupilot"),
                   help="the autopilot played (default: sitl.yaml's autopilot.name, px4): px4 "
                        "speaks UDP like PX4 SITL; ardupilot is ArduCopter (ardupilot.yaml): a "
                        "TCP server (--tcp) first, UDP outputs with --out, EKF warm-up")
    p.add_argument("--vehicle", metavar="NAME|FILE",
                   help="vehicle: params/vehicles/NAME.yaml or a file (default vehicle.yaml)")
    p.add_argument("--tcp", type=_port, default=5760, metavar="PORT",
                   help="ardupilot: the TCP server's port (default 5760, as ArduPilot SITL's "
                        "SERIAL0; 0 = any free port, printed on stdout as tcp:HOST:PORT)")
    p.add_argument("--scenario", help="scenario name or YAML: disturbances, plant overrides")
    p.add_argument("--conditions", default="ideal", metavar="NAME|FILE.yaml",
                   help="realistic conditions, params/conditions/NAME.yaml or a file: estimate "
                        "noise / bias / lag, link latency / jitter / loss, wind, model mismatch "
                        "(default ideal: the exact state at once)")
    p.add_argument("--seed", type=_seed, metavar="N",
                   help="seed of the conditions' random streams (default: the file's)")
    p.add_argument("--spawn", choices=("ground", "scenario"), default="ground",
                   help="start on the ground at the origin, or armed and held at the "
                        "scenario's initial state (motors at hover) until OFFBOARD")
    p.add_argument("--bind", default="127.0.0.1", help="address the links bind to")
    p.add_argument("--gcs-port", type=_port, help="GCS link bind port (default 18570; 0 any)")
    p.add_argument("--api-port", type=_port, help="API link bind port (default 14580; 0 any)")
    p.add_argument("--gcs-remote", type=_host_port, metavar="HOST:PORT",
                   help="where the GCS link speaks first (default 127.0.0.1:14550)")
    p.add_argument("--api-remote", type=_host_port, metavar="HOST:PORT",
                   help="where the API link speaks first (default 127.0.0.1:14540)")
    p.add_argument("--out", type=_out, action="append", default=[], metavar="udp:HOST:PORT",
                   help="extra output link (GCS stream rates; ardupilot: MAV2_, MAV3_ "
                        "stream groups, at most two); repeatable")
    p.add_argument("--serial", type=_serial, metavar="DEVICE[,BAUD]",
                   help="also serve a serial link (px4: the api profile's default streams, "
                        "scaled to fit; ardupilot: the next MAVn_ stream groups, the clock "
                        "starting at its first bytes as at a TCP client's) on DEVICE at BAUD "
                        "(default 57600), its bandwidth "
                        "modelled: BAUD / 10 bytes/s each way, a message that finds the "
                        "transmit buffer full dropped; DEVICE pty: a new pseudo-terminal, "
                        "the path a client opens printed on stdout as serial:PATH")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--realtime", action="store_true", help="real time (default)")
    mode.add_argument("--lockstep", action="store_true",
                      help="simulated time advances only as setpoints arrive")
    p.add_argument("--lockstep-steps", type=int, metavar="N",
                   help="plant steps per accepted setpoint (default SIM_LS_STEPS; "
                        "plant rate / controller rate)")
    p.add_argument("--speed", type=_positive, default=1.0, help="real-time factor (free running)")
    p.add_argument("--spin-us", type=float, metavar="US",
                   help="real time: busy-poll this long before each deadline (default "
                        "SIM_RT_SPIN; one period = never sleep, most precise)")
    p.add_argument("--rt-priority", type=int, default=0, metavar="N",
                   help="real time: ask for SCHED_FIFO priority N (1-99; needs CAP_SYS_NICE)")
    p.add_argument("--px4-version", choices=("1.13", "1.14", "1.15"), metavar="1.13|1.14|1.15",
                   help="the PX4 release played (default SIM_PX4_VER of sitl.yaml, 1.13): "
                        "AUTOPILOT_VERSION, capabilities, accepted setpoints (1.14+ ignores "
                        "SET_ACTUATOR_CONTROL_TARGET, as PX4 does)")
    p.add_argument("--signing-key", metavar="PASSPHRASE",
                   help="MAVLink 2 signing, key = SHA-256 of the passphrase (as MAVProxy); "
                        "unsigned commands and setpoints are then refused")
    p.add_argument("--duration", type=_positive, metavar="S",
                   help="stop after S seconds of simulated time")
    p.add_argument("--quiet", action="store_true", help="no start-up line on stderr")
    return p


def make_sitl(args: argparse.Namespace) -> Sitl:
    """Build the SITL from parsed arguments (raises ParamError on bad parameter files)."""
    cfg = load_sitl(args.params)
    autopilot = getattr(args, "autopilot", None) or cfg.autopilot.name
    if getattr(args, "px4_version", None):
        major, minor = args.px4_version.split(".")
        cfg = dataclasses.replace(cfg, autopilot=dataclasses.replace(
            cfg.autopilot, px4_version=int(major) * 100 + int(minor)))
    vehicle = load_vehicle(args.params, getattr(args, "vehicle", None))
    conditions = load_conditions(args.conditions, args.params)
    if args.seed is not None:
        conditions = dataclasses.replace(conditions, seed=args.seed)
    plant_vehicle, dist = vehicle, make_disturbance(())
    airborne = args.spawn == "scenario"
    yaw_enu = frames.yaw_ned_to_enu(cfg.home.spawn_yaw_ned_rad)
    x0: Sequence[float] = (0.0,) * 11 + (yaw_enu,)
    if args.scenario:
        sc = load_scenario(args.scenario, args.params)
        plant_vehicle = plant_params(vehicle, sc, args.scenario)
        dist = make_disturbance(sc.disturbances)
        if airborne:
            x0 = initial_state(sc)
    elif airborne:
        raise ParamError("--spawn scenario needs --scenario")
    key = hashlib.sha256(args.signing_key.encode()).digest() if args.signing_key else None
    common = dict(airborne=airborne, lockstep=args.lockstep, lockstep_steps=args.lockstep_steps,
                  conditions=conditions,
                  conditions_source=str(condition_path(args.conditions, args.params)))
    if autopilot == "ardupilot":
        from smc_sitl.personalities.ardupilot.params import load_ardupilot
        from smc_sitl.personalities.ardupilot.sitl import ArduPilotSitl

        serial = getattr(args, "serial", None)
        if len(args.out) + bool(serial) > 2:
            raise ParamError("--autopilot ardupilot: at most two --out and --serial links "
                             "(MAV2_, MAV3_)")
        return ArduPilotSitl(cfg, vehicle, plant_vehicle, dist, (args.bind, args.tcp),
                             args.out, x0, ap=load_ardupilot(args.params),
                             params_dir=args.params, signing_key=key, serial=serial, **common)
    lk = cfg.link
    local = "127.0.0.1"
    links = [
        LinkSpec("gcs", (args.bind, lk.gcs_port if args.gcs_port is None else args.gcs_port),
                 args.gcs_remote or (local, lk.gcs_remote_port), "gcs"),
        LinkSpec("api", (args.bind, lk.api_port if args.api_port is None else args.api_port),
                 args.api_remote or (local, lk.api_remote_port), "api"),
    ]
    links += [LinkSpec(f"out{i}", (args.bind, 0), out, "gcs")
              for i, out in enumerate(args.out)]
    sitl = Sitl(cfg, vehicle, plant_vehicle, dist, links, x0, signing_key=key,
                **common)  # type: ignore[arg-type]
    if getattr(args, "serial", None):
        attach_serial(sitl.service, args.serial, lockstep=args.lockstep, signing_key=key)
    return sitl


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.lockstep_steps is not None and args.lockstep_steps < 1:
        print("smc-sitl: --lockstep-steps must be >= 1", file=sys.stderr)
        return 2
    try:
        sitl = make_sitl(args)
    except ParamError as exc:
        print(f"smc-sitl: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"smc-sitl: cannot open link: {exc}", file=sys.stderr)
        return 1

    def stop(_sig: int, _frame: object) -> None:
        sitl.stop = True

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, stop)
        signal.signal(signal.SIGINT, stop)
    tcp = getattr(sitl, "tcp", None)
    if tcp is not None and args.tcp == 0:  # the port picked: where a client connects
        print(f"tcp:{args.bind}:{tcp.port}", flush=True)
    serial = [lk for lk in sitl.links if isinstance(lk, SerialLink)]
    if serial and args.serial[0] == "pty":  # the path a client opens
        print(f"serial:{serial[0].device}", flush=True)
    if not args.quiet:
        where = ", ".join(
            f"{lk.name} tcp:{args.bind}:{lk.port} (waiting for a connection)" if lk is tcp else
            f"{lk.name} {lk.device} at {lk.baud} baud" if isinstance(lk, SerialLink) else
            f"{lk.name} {args.bind}:{lk.port} -> {lk.peer[0]}:{lk.peer[1]}" for lk in sitl.links)
        clock = "lockstep" if args.lockstep else f"real time x{args.speed:g}"
        c = sitl.cond.conditions
        print(f"smc-sitl: {sitl.personality.identity.name}; {where}; {clock}; "
              f"conditions {c.name} (seed {c.seed})",
              file=sys.stderr, flush=True)
    if args.rt_priority and not args.lockstep:
        why = request_realtime_priority(args.rt_priority)
        if why:
            print(f"smc-sitl: {why}", file=sys.stderr)
    try:
        if args.lockstep:
            sitl.run_lockstep(args.duration)
        else:
            sitl.run_realtime(args.speed, args.duration, args.spin_us)
    finally:
        sitl.close()
    return 0


def entry() -> None:
    sys.exit(main())


if __name__ == "__main__":
    entry()
