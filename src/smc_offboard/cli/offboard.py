"""``smc-offboard``: fly the sliding-mode controllers over MAVLink from a companion computer.

Exit codes: 0 flown, 1 aborted or refused, 2 usage or a bad parameter file, 3 link (no
heartbeat, telemetry lost), 4 controller fault, 130 Ctrl-C, 143 SIGTERM.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from types import FrameType
from typing import Any, NamedTuple, NoReturn

from smc_offboard.cli.offboard_options import (
    add_process_options,
    add_safety_options,
    apply_process_options,
    envelope_of,
    is_lockstep,
    restore_scheduler,
    safety_problem,
    url_problem,
)
from smc_offboard.cli.offboard_results import summary, write_breach_only, write_outputs
from smc_offboard.cli.sim import package_version
from smc_offboard.conditions import Conditions, load_conditions
from smc_offboard.control import CONTROLLERS
from smc_offboard.core import params
from smc_offboard.offboard.commands import CommandRefused
from smc_offboard.offboard.config import (
    EXIT_ABORTED,
    EXIT_OK,
    EXIT_USAGE,
    FlightAborted,
    FlightConfig,
)
from smc_offboard.offboard.flight import OffboardFlight
from smc_offboard.offboard.outputs import OUTPUT_MODES
from smc_offboard.offboard.port import MavlinkPort
from smc_offboard.sim.loop import EULER_RATE_SOURCES
from smc_offboard.wire import link

AUTOPILOTS = ("px4", "ardupilot")
#: The law flown without --controller: the paper's SOSMC made fit for hardware.
DEFAULT_CONTROLLER = "sosmc_hw"
#: ``--identify``'s scenario (excitation.identification_scenario of the default schedule)
IDENTIFY_SCENARIO = params.PARAMS_DIR / "scenarios" / "identify.yaml"
PX4_VERSIONS = ("1.13", "1.14", "1.15")


class Terminated(Exception):
    """SIGTERM."""


DESCRIPTION = """\
Fly the sliding-mode controllers over MAVLink from a companion computer.

  smc-offboard --udp 14540                    listen as MAVSDK does; the autopilot speaks first
  smc-offboard --connect /dev/ttyACM0,921600  any pymavlink connection string
  smc-offboard --sitl --out runs/flight       the built-in SITL on loopback, lockstep
  smc-offboard --sitl --conditions windy --controller px4_cascade   PX4's own cascade"""

EPILOG = """\
exit codes: 0 flown, 1 aborted or refused, 2 usage or a bad parameter file, 3 link (no
heartbeat, telemetry lost), 4 controller fault, 130 Ctrl-C, 143 SIGTERM; after an abort or an
interruption in or after the scored phase, metrics.json says "scenario_completed"."""

#: What a flight writes into --out besides flight.tlog (a previous run's copies are removed
#: when a new flight starts, so that none of them is taken for this flight's).
OUTPUT_FILES = ("metrics.json", "history.npz", "trajectory_3d.png", "errors.png",
                "controls.png", "sliding.png", "error_rates.png")

class _Parser(argparse.ArgumentParser):
    """Usage errors in one line (the usage is in --help), exit 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: {message} (see {self.prog} --help)\n")


def _port(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a port number: {text!r}") from None
    if not 0 <= v <= 65535:
        raise argparse.ArgumentTypeError(f"port {v} is not within 0..65535")
    return v


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="smc-offboard", description=DESCRIPTION, epilog=EPILOG,
                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"%(prog)s {package_version()}")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--udp", type=_port, metavar="PORT",
                       help="listen on UDP PORT (udpin:0.0.0.0:PORT), e.g. 14540 for PX4's "
                            "API link or 14550 (default: 14540 when neither --connect nor "
                            "--sitl is given)")
    where.add_argument("--connect", metavar="URL",
                       help="pymavlink connection string: udpin:HOST:PORT, udpout:HOST:PORT, "
                            "tcp:HOST:PORT, tcpin:HOST:PORT, /dev/ttyUSB0,57600 ...")
    where.add_argument("--sitl", action="store_true",
                       help="start the built-in SITL on loopback (lockstep unless --realtime), "
                            "fly, stop it")
    _add_flight_options(p)
    _add_sitl_options(p)
    _add_link_options(p)
    add_safety_options(p)
    add_process_options(p)
    return p


def _add_flight_options(p: argparse.ArgumentParser) -> None:
    """What is flown, how, and where its results go."""
    p.add_argument("--scenario", default="s1",
                   help="s1, s2, s3 or a YAML path (default: %(default)s)")
    p.add_argument("--identify", action="store_true",
                   help="an identification flight for smc-log identify: hover 2 m above the "
                        "take-off point, doublets of the law's command on roll, pitch, yaw and "
                        "a collective step in turn, hover between them, land "
                        "(params/scenarios/identify.yaml)")
    p.add_argument("--controller", choices=CONTROLLERS, default=DEFAULT_CONTROLLER,
                   help="the law flown from here (default: %(default)s); sosmc_hw: the "
                        "paper's SOSMC made fit for real motors, sosmc: the paper's law as "
                        "written; px4_cascade: the autopilot's own PX4-style cascade flies "
                        "the reference (--output position)")
    p.add_argument("--output", choices=OUTPUT_MODES,
                   help="actuator: SET_ACTUATOR_CONTROL_TARGET (PX4 <= 1.13, built-in SITL); "
                        "rates / attitude: SET_ATTITUDE_TARGET (PX4, ArduPilot); position: "
                        "SET_POSITION_TARGET_LOCAL_NED of the reference, only with "
                        "--controller px4_cascade (which implies it) (default: the lowest "
                        "level the autopilot takes: actuator on PX4 <= 1.13, rates on PX4 "
                        "1.14+, on a PX4 that does not report its version and on ArduPilot)")
    p.add_argument("--rate", type=float, default=250.0, metavar="HZ",
                   help="control rate, 1..1000 (default: %(default)g)")
    p.add_argument("--out", type=Path, default=Path("runs/offboard"), metavar="DIR",
                   help="where flight.tlog, metrics.json, history.npz and the figures go "
                        "(default: %(default)s)")
    p.add_argument("--json", action="store_true", help="print the metrics JSON last on stdout")


def _add_sitl_options(p: argparse.ArgumentParser) -> None:
    """The built-in SITL's, and how the flight starts and ends."""
    p.add_argument("--realtime", action="store_true",
                   help="with --sitl: run the SITL in real time instead of lockstep")
    p.add_argument("--conditions", metavar="NAME|FILE.yaml",
                   help="with --sitl: the SITL's realistic conditions (params/conditions: "
                        "ideal, px4-ekf, windy, field, or a file) (default: ideal)")
    p.add_argument("--seed", type=int, metavar="N",
                   help="with --sitl: seed of the conditions (default: the file's)")
    p.add_argument("--lockstep", action="store_true",
                   help="the autopilot is a lockstep simulator: step only on new telemetry "
                        "(implied by --sitl without --realtime)")
    p.add_argument("--spawn", choices=("ground", "scenario"), default="ground",
                   help="with --sitl: start on the ground (take-off phase first) or at the "
                        "scenario's initial state (default: %(default)s)")
    p.add_argument("--no-takeoff", action="store_true",
                   help="start the scenario at once (the vehicle is already at its initial state)")
    p.add_argument("--no-land", action="store_true", help="switch to hold at the end, not land")
    p.add_argument("--euler-rates", choices=EULER_RATE_SOURCES[1:], default="differentiated",
                   help="Euler rates for the laws: differentiated, a backward difference of the "
                        "attitude, or rebuilt, W omega from the body rates "
                        "(default: %(default)s)")


def _add_link_options(p: argparse.ArgumentParser) -> None:
    """Timeouts, parameters, the vehicle and autopilot, the status line."""
    p.add_argument("--heartbeat-timeout", type=float, default=10.0, metavar="S",
                   help="give up (exit 3) when no autopilot HEARTBEAT came within S seconds "
                        "(default: %(default)g)")
    p.add_argument("--telemetry-timeout", type=float, default=1.0, metavar="S",
                   help="stop the flight (exit 3) when ATTITUDE or LOCAL_POSITION_NED is older "
                        "than S seconds; in lockstep at least 10 s of wall time, since the "
                        "simulator waits for us (default: %(default)g)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--params", type=Path, default=params.PARAMS_DIR, metavar="DIR",
                   help="parameter directory: vehicle.yaml, gains/, scenarios/, sitl.yaml "
                        "(default: %(default)s)")
    p.add_argument("--vehicle", metavar="NAME|FILE",
                   help="the vehicle flown: params/vehicles/NAME.yaml (e.g. ardupilot-quad, "
                        "px4-sihsim-quadx) or a YAML file; with --sitl also the SITL's "
                        "(default: the parameter directory's vehicle.yaml)")
    p.add_argument("--sitl-vehicle", metavar="NAME|FILE",
                   help="with --sitl: the SITL's vehicle when it is not the one the law is "
                        "given (a vehicle file identified from a flight, flown on the vehicle "
                        "it was identified from) (default: --vehicle's)")
    p.add_argument("--autopilot", choices=AUTOPILOTS,
                   help="with --sitl: the autopilot the SITL plays (ardupilot: ArduCopter, "
                        "reached over TCP) (default: px4)")
    p.add_argument("--px4-version", choices=PX4_VERSIONS, metavar="1.13|1.14|1.15",
                   help="with --sitl: the PX4 release the SITL plays (default: its sitl.yaml's, "
                        "1.13)")
    p.add_argument("--ekf-timeout", type=float, default=90.0, metavar="S",
                   help="wait up to S seconds for the autopilot's position estimate (ArduPilot: "
                        "EKF origin and home; arming is refused before) and retry a refused "
                        "arming within it (default: %(default)g)")
    p.add_argument("--set-guid-options", action="store_true",
                   help="ArduPilot without GUID_OPTIONS bit 3 (SET_ATTITUDE_TARGET thrust as "
                        "thrust): set it for the flight and restore it afterwards, also after "
                        "an abort (default: refuse to fly, naming the parameter)")
    p.add_argument("--quiet", action="store_true",
                   help="no live status line on stderr, nor the pre-flight checks that passed")


def _sitl_plant_hz(params_dir: Path) -> float:
    """The built-in SITL's plant rate; its sitl.yaml checked (ParamError) before starting it."""
    from smc_sitl.config import load_sitl  # only the embedded default knows the SITL

    return float(load_sitl(params_dir).rates.plant_rate_hz)


def _start_sitl(args: argparse.Namespace, port: int,
                plant_hz: float | None = None) -> subprocess.Popen[bytes]:
    """The SITL child: PX4 speaks first to our UDP ``port``; ArduPilot serves TCP ``port``."""
    if plant_hz is None:
        plant_hz = _sitl_plant_hz(args.params)
    cmd = [sys.executable, "-m", "smc_sitl.cli", "--params", str(args.params),
           "--scenario", args.scenario, "--spawn", args.spawn, "--quiet"]
    if args.autopilot == "ardupilot":
        cmd += ["--autopilot", "ardupilot", "--tcp", str(port)]
    else:
        cmd += ["--gcs-port", "0", "--api-port", "0", "--api-remote", f"127.0.0.1:{port}"]
    if args.px4_version is not None:
        cmd += ["--px4-version", args.px4_version]
    sitl_vehicle = args.sitl_vehicle or args.vehicle
    if sitl_vehicle is not None:
        cmd += ["--vehicle", sitl_vehicle]
    if not args.realtime:
        cmd += ["--lockstep", "--lockstep-steps", str(max(1, round(plant_hz / args.rate)))]
    if args.conditions is not None:
        cmd += ["--conditions", args.conditions]
    if args.seed is not None:
        cmd += ["--seed", str(args.seed)]
    if args.signing_key is not None:
        cmd += ["--signing-key", args.signing_key]
    # its stdout (the ports it serves) is not ours: --json prints the metrics there
    return subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            preexec_fn=_die_with_parent)


def _free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 nobody listens on now (for the ArduPilot SITL child)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _wait_listening(port: int, child: subprocess.Popen[bytes], timeout_s: float = 30.0) -> None:
    """Until the SITL child's TCP server on 127.0.0.1:``port`` accepts a connection (probed
    with a plain socket: pymavlink's own retries print to stdout)."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                return
        except OSError:
            if child.poll() is not None or time.monotonic() > deadline:
                raise
            time.sleep(0.1)


def _die_with_parent() -> None:
    """In the SITL child: get SIGTERM if smc-offboard dies, even by SIGKILL (Linux)."""
    if sys.platform.startswith("linux"):
        import ctypes

        pr_set_pdeathsig = 1
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(pr_set_pdeathsig, signal.SIGTERM)


def _stop_child(child: subprocess.Popen[bytes] | None) -> None:
    if child is None or child.poll() is not None:
        return
    child.terminate()
    try:
        child.wait(5.0)
    except subprocess.TimeoutExpired:
        child.kill()
        child.wait()


class _StatusLine:
    """The live status: on a terminal one line redrawn in place, kept when the phase changes
    (one line per phase stays); elsewhere a line at each phase change and every 5 s."""

    def __init__(self, quiet: bool) -> None:
        self.quiet = quiet
        self.tty = sys.stderr.isatty()
        self.next_line = 0.0
        self.open = False  # a redrawn line is on the terminal

    def __call__(self, text: str, keep: bool = False) -> None:
        if self.quiet:
            return
        if self.tty:
            if keep and self.open:
                print(file=sys.stderr)
            print(f"\r{text}", end="", file=sys.stderr, flush=True)
            self.open = True
        elif keep or time.monotonic() >= self.next_line:
            print(text, file=sys.stderr, flush=True)
            self.next_line = time.monotonic() + 5.0

    def note(self, text: str) -> None:
        """A one-off line (never suppressed by --quiet)."""
        self.end()
        print(f"smc-offboard: {text}", file=sys.stderr, flush=True)

    def end(self) -> None:
        if self.open:
            print(file=sys.stderr, flush=True)
            self.open = False


def _on_sigterm(_sig: int, _frame: FrameType | None) -> None:
    raise Terminated()


def _usage_problem(args: argparse.Namespace) -> str | None:
    """What is wrong with the options (one line), or None; resolves --output for px4_cascade
    (otherwise None: the autopilot's answer decides)."""
    if not 1.0 <= args.rate <= 1000.0:
        return "--rate must be within 1..1000 Hz"
    for name in ("heartbeat_timeout", "telemetry_timeout", "ekf_timeout"):
        if not getattr(args, name) > 0.0:
            return f"--{name.replace('_', '-')} must be > 0 s"
    safety = safety_problem(args)
    if safety is not None:
        return safety
    if args.identify:
        if args.controller == "px4_cascade" or args.output == "position" or args.shadow:
            return ("--identify excites the law flown from here: not with --controller "
                    "px4_cascade, --output position or --shadow")
        args.scenario = str(IDENTIFY_SCENARIO)
    if args.controller == "px4_cascade":
        if args.output not in (None, "position"):
            return (f"--controller px4_cascade is the autopilot's own cascade flying the "
                    f"reference (--output position), not --output {args.output}")
        args.output = "position"
    elif args.output == "position":
        return (f"--output position sends the reference to the autopilot's own cascade: "
                f"{args.controller} would not run; use --controller px4_cascade")
    if args.shadow:  # the autopilot's own controller flies; the law runs beside it
        args.output = "position"
    if (args.conditions is not None or args.seed is not None) and not args.sitl:
        return "--conditions and --seed are the built-in SITL's: they need --sitl"
    if args.sitl_vehicle is not None and not args.sitl:
        return "--sitl-vehicle is the built-in SITL's vehicle: it needs --sitl"
    if (args.autopilot is not None or args.px4_version is not None) and not args.sitl:
        return ("--autopilot and --px4-version choose what the built-in SITL plays: they need "
                "--sitl (a real autopilot says what it is)")
    if args.autopilot == "ardupilot" and args.px4_version is not None:
        return "--px4-version is for --autopilot px4"
    if args.out.exists() and not args.out.is_dir():
        return f"--out {args.out} is a file, not a directory"
    if args.connect is not None:
        return url_problem(args.connect)
    return None


class _Inputs(NamedTuple):
    """What the parameter directory gives a flight (loaded before the link opens)."""

    conditions: Conditions | None
    scenario: params.Scenario
    vehicle: params.VehicleParams
    loop: params.PositionLoopParams
    gains: Any
    plant_hz: float | None
    envelope: params.EnvelopeParams | None


def _load(args: argparse.Namespace) -> _Inputs:
    """The scenario, vehicle, gains (and with --sitl its conditions and plant rate); raises
    ParamError."""
    conditions = (load_conditions(args.conditions or "ideal", args.params) if args.sitl
                  else None)
    scenario = params.load_scenario(args.scenario, args.params)
    vehicle = params.load_vehicle(args.params, args.vehicle)
    if args.sitl and args.sitl_vehicle is not None:  # checked here, before the SITL starts
        params.load_vehicle(args.params, args.sitl_vehicle)
    loop = params.load_position_loop(args.params)
    gains = params.load_gains(args.controller, args.params)
    plant_hz = _sitl_plant_hz(args.params) if args.sitl else None
    return _Inputs(conditions, scenario, vehicle, loop, gains, plant_hz, envelope_of(args))


def _sitl_tcp(args: argparse.Namespace) -> bool:
    """The built-in SITL plays ArduPilot: it serves TCP."""
    return bool(args.sitl and args.autopilot == "ardupilot")


def _open_link(args: argparse.Namespace, plant_hz: float | None) -> tuple[
        Any, str, subprocess.Popen[bytes] | None] | None:
    """The connection, its address and the SITL child started for it (ArduPilot's, which
    serves TCP; PX4's starts once our UDP port is bound); None after a one-line error."""
    tcp_port = 0
    if _sitl_tcp(args):
        tcp_port = _free_tcp_port()  # ArduPilot's SITL serves TCP (5760 may be taken)
        url = f"tcp:127.0.0.1:{tcp_port}"
    elif args.sitl:
        url = "udpin:127.0.0.1:0"  # an ephemeral port, given to the SITL as its API peer
    elif args.connect:
        url = args.connect
    else:
        url = f"udpin:0.0.0.0:{args.udp if args.udp is not None else 14540}"
    child = None
    try:  # nothing is written before the link is open
        if _sitl_tcp(args):
            child = _start_sitl(args, tcp_port, plant_hz)
            _wait_listening(tcp_port, child)
        return link.connect(url, signing_passphrase=args.signing_key), url, child
    except (OSError, ValueError, OverflowError) as exc:
        _stop_child(child)
        print(f"smc-offboard: cannot open {url}: {exc}", file=sys.stderr)
    except ImportError as exc:  # pymavlink's serial link imports pyserial when it opens one
        print(f"smc-offboard: cannot open {url}: {exc} (pip install pyserial)", file=sys.stderr)
    return None


def _open_out(args: argparse.Namespace) -> link.TlogWriter:
    """--out made, a previous flight's outputs removed, flight.tlog opened (--check:
    check.tlog, the rest kept); raises OSError."""
    args.out.mkdir(parents=True, exist_ok=True)
    if args.check:
        return link.TlogWriter(args.out / "check.tlog")
    for name in OUTPUT_FILES:  # a previous flight's: not this one's
        (args.out / name).unlink(missing_ok=True)
    return link.TlogWriter(args.out / "flight.tlog")


def _flight_config(args: argparse.Namespace, inputs: _Inputs) -> FlightConfig:
    return FlightConfig(inputs.scenario, args.controller, args.output, args.rate,
                        takeoff=not (args.no_takeoff or args.spawn == "scenario"),
                        land=not args.no_land,
                        lockstep=is_lockstep(args),
                        euler_rates=args.euler_rates, heartbeat_timeout_s=args.heartbeat_timeout,
                        telemetry_timeout_s=args.telemetry_timeout,
                        ekf_timeout_s=args.ekf_timeout, set_guid_options=args.set_guid_options,
                        vehicle_file=args.vehicle or str(args.params / "vehicle.yaml"),
                        check_only=args.check, say_passed_checks=args.check or not args.quiet,
                        envelope=inputs.envelope, shadow=args.shadow,
                        identify=args.identify)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    problem = _usage_problem(args) or apply_process_options(args)
    if problem is not None:
        print(f"smc-offboard: {problem}", file=sys.stderr)
        return EXIT_USAGE
    try:
        return _open_and_fly(args)
    finally:
        restore_scheduler()


def _open_and_fly(args: argparse.Namespace) -> int:
    """The inputs read, the link and the log opened, then :func:`_fly`."""
    try:
        inputs = _load(args)
    except params.ParamError as exc:
        print(f"smc-offboard: {exc}", file=sys.stderr)
        return EXIT_USAGE
    opened = _open_link(args, inputs.plant_hz)
    if opened is None:
        return EXIT_USAGE
    conn, url, child = opened
    try:
        tlog = _open_out(args)
    except OSError as exc:
        conn.close()
        _stop_child(child)
        print(f"smc-offboard: cannot write into --out {args.out}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    return _fly(args, inputs, conn, url, child, tlog)


def _fly(args: argparse.Namespace, inputs: _Inputs, conn: Any, url: str,
         child: subprocess.Popen[bytes] | None, tlog: link.TlogWriter) -> int:
    """The flight over the open link, then land / hold after a fault, the results, and the
    link, the log and the SITL child closed whatever happens."""
    status = _StatusLine(args.quiet)
    cfg = _flight_config(args, inputs)
    flight = None
    code, reason = EXIT_OK, ""
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        try:
            if args.sitl and not _sitl_tcp(args):
                bound = link.local_port(conn)
                url = f"udpin:127.0.0.1:{bound}"
                child = _start_sitl(args, bound, inputs.plant_hz)
            port = MavlinkPort(conn, tlog, url)
            flight = OffboardFlight(cfg, port, inputs.vehicle, inputs.gains, inputs.loop,
                                    status, notify=status.note)
            flight.run()
            status.end()
        except (FlightAborted, CommandRefused) as exc:
            code, reason = exc.exit_code, str(exc)
        except KeyboardInterrupt:
            code, reason = 130, "interrupted"
        except Terminated:
            code, reason = 143, "terminated"
        except OSError as exc:
            code, reason = EXIT_USAGE, f"link {url} failed: {exc}"
        if reason:  # stop commanding, ask for land / hold; one line
            status.end()
            done = (flight.abort_to_safe_mode(reason) if flight is not None
                    else "nothing was flying")
            print(f"smc-offboard: {reason}; {done}", file=sys.stderr)
        _restore(flight)
        restore_scheduler()  # the results and figures are no real-time work
        tlog.close()
        _stop_child(child)
        child = None
        return _results(args, flight, inputs.scenario, inputs.conditions, code)
    except KeyboardInterrupt:
        print("smc-offboard: interrupted while stopping or writing the results",
              file=sys.stderr)
        return 130 if code == EXIT_OK else code
    except Terminated:
        print("smc-offboard: terminated while stopping or writing the results",
              file=sys.stderr)
        return 143 if code == EXIT_OK else code
    finally:
        signal.signal(signal.SIGTERM, previous)
        tlog.close()
        with contextlib.suppress(AttributeError, OSError):  # pymavlink's TCP after a lost link
            conn.close()
        _stop_child(child)


def _restore(flight: OffboardFlight | None) -> None:
    """Put back what the flight set on the autopilot (GUID_OPTIONS), one line."""
    if flight is None:
        return
    done = flight.restore_parameters()
    if done is not None:
        print(f"smc-offboard: {done}", file=sys.stderr)


def _results(args: argparse.Namespace, flight: OffboardFlight | None,
             scenario: params.Scenario, conditions: Conditions | None, code: int) -> int:
    """Write what the scored phase gave (also after an abort or an interruption: the metrics
    of a finished scored phase, or of the part flown, ``scenario_completed`` false)."""
    if args.check:
        return code
    if flight is not None and flight.breach is not None and flight.scored_steps() < 2:
        write_breach_only(args.out, flight.breach.as_json())
        return code
    if flight is None or flight.scored_steps() < 2:
        if code == EXIT_OK:
            print("smc-offboard: the scenario phase recorded no samples", file=sys.stderr)
            return EXIT_ABORTED
        return code
    result = flight.result()
    metrics = write_outputs(args, result, scenario, conditions)
    print(summary(metrics, scenario, args, result.scenario_completed,
                  float(result.history["t_s"][-1])), file=sys.stderr)
    if result.shadow is not None:
        print(f"smc-offboard: {result.shadow['summary']['line']}", file=sys.stderr)
    if args.json:
        print(json.dumps(metrics))
    return code


def entry() -> None:
    sys.exit(main())


if __name__ == "__main__":
    entry()
