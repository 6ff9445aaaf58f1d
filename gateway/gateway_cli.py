"""`mtaps gateway` (the controller FMU against the rig's PLC) and `mtaps rig-sim` (the virtual
rig served as a Modbus TCP PLC). Parsers and handlers only; the work is in gateway.loop,
gateway.regmap, gateway.modbus and gateway.virtual_rig."""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from gateway.regmap import DEFAULT_MAP
from orchestrator.errors import EXIT_CHECK_FAILED, EXIT_OK, UsageError

if TYPE_CHECKING:
    from gateway.loop import Controller, Gateway, LoopConfig, OutputSpec
    from gateway.record import Record
    from gateway.regmap import RegisterMap
    from orchestrator.fmu_archive import FmuArchive

DEFAULT_PLC = "127.0.0.1:5020"
DEFAULT_RECORD = "results/validate/validation-record.json"
#: the Modbus request timeout of a lock-step run when --timeout is not given: no deadline to
#: keep, so long enough that a busy machine's scheduler hiccups are ridden out, not retried
LOCKSTEP_REQUEST_TIMEOUT_S = 0.2
#: a run with more of its cycles (since the PLC was first reached) in the safe state did not
#: control the rig: it exits 1. Half: a healthy run spends a few cycles per fault episode
#: there (3 recovering cycles each); one that spends half its time there is no run of the
#: controller any more.
DEFAULT_MAX_SAFE_SHARE = 0.5

_GATEWAY_HELP = """\
Load a controller FMU and close the loop with the rig's PLC over Modbus TCP.

Every cycle (fixed rate, absolute deadlines on the monotonic clock) reads all input registers
in one request, steps the FMU and writes all output registers in one request. A watchdog
commands the safe pretensions F_s and raises the fault register when the PLC heartbeat is
stale, a read or write fails, an input is non-finite or outside the map's range, or the FMU
errs; it keeps reconnecting and resumes after a few healthy cycles. Commanded tensions are
clamped to [F_s - delta, F_s + delta] (the FMU's parameters) and to the map's min/max.

Every input register is read and watched; the FMU gets those it has inputs for (one map fits
MtapsController and MtapsPositioner), and an FMU input without a register is refused. An FMU
with a sample_time (MtapsPositioner) runs only at --rate 1 / sample_time; a stateful one that
a fault kept from stepping for more than 50 ms is re-instantiated before it commands again.

The FMU file is read once into a private copy; its sha256 must match a well-formed passing
validation record written by `mtaps validate` (--record), and only that copy is loaded, so a
file swapped after the check cannot run. With --trust KEY.pub the record must also carry a
valid Ed25519 signature by that key (RECORD.sig, `mtaps validate --sign-key`). Without a
record: --allow-unvalidated (for bench work only; logged loudly). It connects to loopback
unless --plc names another address. SIGINT/SIGTERM stop it cleanly: the safe state is written
a last time, then the per-cycle CSV log and its summary (.summary.json).

--lockstep (against `mtaps rig-sim --lockstep`): no clock; cycle k waits for the rig's
acknowledgement of plant step k (the map's [lockstep] registers), so the virtual rig
advances one step per cycle whatever the machine's load, and two runs of a case log the same
bytes. Everything else (map, codec, client, watchdog, FMU, clamp, record) is as on the rig.
At the end (and every --status seconds) it prints the swing figures of the PLC's readings
over the last --window seconds (half peak-to-peak, offset, peak per angle; tensions, slack)
beside its cycle, miss and fault counts.
Exit status: 0 a run that went as it should; 1 the PLC was never reached, more than
--max-safe-share of the cycles since it was reached were in the safe state, or a lock-step
partner stopped answering (--lockstep-timeout): one line says which; 2 bad input (map, FMU,
record, options)."""

_RIG_HELP = """\
Serve the Exudyn rig model as a Modbus TCP PLC for hardware-in-the-loop tests.

The ShipMotion FMU (the rig condition's roll/pitch) drives the crane model in its rig
configuration (payload sbp: slender beam in the ASPD; regular: compact payload on the hook),
advanced in real time (plant step --step on absolute deadlines). The register map's input
registers carry the sensors (swing angles and rates, tension measurements, hoist length, the
crane-base IMU: ship roll, pitch and their rates from the ShipMotion FMU) and a heartbeat
counter incremented every plant step; its output registers take the tension
commands and the gateway's fault register. Every plant step is logged (time, commands
received and applied, fault register, angles, tensions) to --log.

While no gateway has written the command block within --command-timeout, the winches hold
their pretensions F_s (a run without a gateway is the uncontrolled baseline; --no-taglines
detaches them instead). --inject replaces a sensor's value or freezes the heartbeat for a
time window, e.g. --inject theta1=nan@5+1 --inject heartbeat=freeze@8+0.5 (VALUE in the
register's unit, START and DURATION in seconds of plant time). The Modbus server runs in a
child process. Stop with SIGINT/SIGTERM or --duration.

--lockstep: instead of the clock, each plant step waits for the gateway's next command
block (`mtaps gateway --lockstep`, the map's [lockstep] registers); the run ends at
--duration, when the gateway stops, or (exit 1, one line) when no block comes within
--lockstep-timeout. At the end (and every --status seconds) it prints the plant's swing
figures over the last --window seconds: half peak-to-peak, offset and peak per angle, the
tensions' range and the slack samples."""


_KEYGEN_HELP = """\
Make an Ed25519 key pair for signing validation records: DIR/mtaps-record-key.pem (the
private key, PKCS#8 PEM, mode 0600: keep it off the gateway machine) and
DIR/mtaps-record-key.pub (the public key, PEM: give it to `mtaps gateway --trust`). Existing
keys are never overwritten. The same with openssl:
  openssl genpkey -algorithm ed25519 -out key.pem
  openssl pkey -in key.pem -pubout -out key.pub"""


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register `mtaps gateway`, `mtaps keygen` and `mtaps rig-sim`."""
    fmt = argparse.RawDescriptionHelpFormatter
    p = sub.add_parser(
        "gateway",
        help="run a validated controller FMU against the rig's PLC (Modbus TCP)",
        description=_GATEWAY_HELP,
        formatter_class=fmt,
    )
    _gateway_arguments(p)
    p.set_defaults(func=_cmd_gateway)

    p = sub.add_parser(
        "keygen",
        help="make an Ed25519 key pair to sign validation records (validate --sign-key)",
        description=_KEYGEN_HELP,
        formatter_class=fmt,
    )
    _keygen_arguments(p)
    p.set_defaults(func=_cmd_keygen)

    p = sub.add_parser(
        "rig-sim",
        help="serve the Exudyn rig model as a Modbus TCP PLC (virtual rig for HIL tests)",
        description=_RIG_HELP,
        formatter_class=fmt,
    )
    _rig_sim_arguments(p)
    p.set_defaults(func=_cmd_rig_sim, extra="sim")


def _gateway_arguments(p: argparse.ArgumentParser) -> None:
    """The options of `mtaps gateway`."""
    p.add_argument("--fmu", required=True, help="controller FMU (the exact validated file)")
    p.add_argument(
        "--map",
        required=True,
        metavar="MAP.toml",
        help=f"register map (the paper's rig: {DEFAULT_MAP})",
    )
    p.add_argument("--rate", type=float, default=100.0, metavar="HZ", help="loop rate (100)")
    p.add_argument(
        "--plc", default=DEFAULT_PLC, metavar="HOST:PORT", help=f"PLC address ({DEFAULT_PLC})"
    )
    p.add_argument(
        "--record",
        default=DEFAULT_RECORD,
        metavar="FILE",
        help=f"validation record of the FMU ({DEFAULT_RECORD})",
    )
    p.add_argument(
        "--trust",
        metavar="KEY.pub",
        help="accept only a record signed by this Ed25519 public key (PEM): RECORD.sig, "
        "written by `mtaps validate --sign-key`",
    )
    p.add_argument(
        "--rig",
        metavar="RIG.toml",
        help="refuse a record validated against any other rig file than this one (its "
        "sha256 must be the record's rig_sha256; default: any rig, the record's rig file "
        "checked when present)",
    )
    p.add_argument(
        "--allow-unvalidated",
        action="store_true",
        help="run an FMU without a matching passing record (bench work only)",
    )
    p.add_argument(
        "--log",
        default="results/gateway/cycles.csv",
        metavar="CSV",
        help="per-cycle log (results/gateway/cycles.csv); summary beside it",
    )
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    p.add_argument(
        "--timeout",
        type=float,
        metavar="S",
        help="Modbus request timeout, shorter than the period (default: 0.8 period, at most 50 ms)",
    )
    p.add_argument(
        "--spin-us",
        type=float,
        default=200.0,
        metavar="US",
        help="busy-wait the last US microseconds before each deadline (200)",
    )
    p.add_argument(
        "--rt-priority",
        type=int,
        metavar="N",
        help="run under SCHED_FIFO priority N (1..99; needs root or CAP_SYS_NICE)",
    )
    _lockstep_arguments(
        p, "each cycle waits for the rig's ack of its plant step (rig-sim --lockstep)"
    )
    _status_arguments(p, "the PLC's readings")
    p.add_argument(
        "--max-safe-share",
        type=float,
        default=DEFAULT_MAX_SAFE_SHARE,
        metavar="F",
        help="exit 1 if more than this share of the cycles since the PLC was first reached "
        f"were in the safe state ({DEFAULT_MAX_SAFE_SHARE:g})",
    )


def _status_arguments(p: argparse.ArgumentParser, source: str) -> None:
    """--status and --window, shared by `gateway` and `rig-sim`."""
    from gateway.swing import DEFAULT_WINDOW_S

    p.add_argument(
        "--status",
        type=float,
        metavar="S",
        help=f"print the swing figures of {source} every S seconds (default: at the end only)",
    )
    p.add_argument(
        "--window",
        type=float,
        default=DEFAULT_WINDOW_S,
        metavar="S",
        help=f"the swing figures cover the last S seconds ({DEFAULT_WINDOW_S:g})",
    )


def _lockstep_arguments(p: argparse.ArgumentParser, what: str) -> None:
    """--lockstep and --lockstep-timeout, shared by `gateway` and `rig-sim`."""
    from gateway.lockstep import DEFAULT_TIMEOUT_S

    p.add_argument(
        "--lockstep", action="store_true", help=f"lock-step instead of real time: {what}"
    )
    p.add_argument(
        "--lockstep-timeout",
        type=float,
        default=DEFAULT_TIMEOUT_S,
        metavar="S",
        help="lock-step: give up (exit 1) when the partner is silent for S s "
        f"({DEFAULT_TIMEOUT_S:g})",
    )


def _keygen_arguments(p: argparse.ArgumentParser) -> None:
    """The argument of `mtaps keygen`."""
    p.add_argument("dir", metavar="DIR", help="folder for the key pair (created if missing)")


def _rig_sim_arguments(p: argparse.ArgumentParser) -> None:
    """The options of `mtaps rig-sim`."""
    p.add_argument(
        "--listen", default=DEFAULT_PLC, metavar="HOST:PORT", help=f"address ({DEFAULT_PLC})"
    )
    p.add_argument("--condition", type=int, choices=(1, 2), default=1, help="rig condition (1)")
    p.add_argument(
        "--payload",
        choices=("sbp", "regular"),
        default="sbp",
        help="sbp: beam in the ASPD (MTAPS); regular: payload on the hook (sbp)",
    )
    p.add_argument(
        "--map", default=str(DEFAULT_MAP), metavar="MAP.toml", help="register map (paper rig)"
    )
    p.add_argument(
        "--log",
        default="results/rig-sim/steps.csv",
        metavar="CSV",
        help="per-step log of commands and sensors (results/rig-sim/steps.csv)",
    )
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    p.add_argument("--step", type=float, default=0.01, metavar="S", help="plant step (0.01)")
    p.add_argument(
        "--command-timeout",
        type=float,
        default=0.1,
        metavar="S",
        help="no write for S seconds: winches hold their pretensions (0.1)",
    )
    p.add_argument("--no-taglines", action="store_true", help="taglines detached")
    p.add_argument(
        "--inject",
        action="append",
        default=[],
        metavar="SIGNAL=VALUE@START+DURATION",
        help="fault injection (repeatable), e.g. theta1=nan@5+1, heartbeat=freeze@8+0.5",
    )
    p.add_argument(
        "--fmus", default="build/fmus", metavar="DIR", help="where ShipMotion.fmu is (build/fmus)"
    )
    p.add_argument(
        "--rt-priority",
        type=int,
        metavar="N",
        help="run under SCHED_FIFO priority N (1..99; needs root or CAP_SYS_NICE)",
    )
    _lockstep_arguments(p, "each plant step waits for the gateway's next command block")
    _status_arguments(p, "the plant")


def _realtime(priority: int | None, usage_error: type[Exception]) -> None:
    from gateway.loop import set_realtime

    if priority is None:
        return
    if not 1 <= priority <= 99:
        raise usage_error(f"--rt-priority must be 1..99, got {priority}")
    try:
        set_realtime(priority)
    except (OSError, AttributeError) as exc:
        raise usage_error(f"--rt-priority {priority}: cannot use SCHED_FIFO here: {exc}") from None


def _positive(value: float | None, option: str, usage_error: type[Exception]) -> None:
    if value is not None and not (value > 0 and value < float("inf")):
        raise usage_error(f"{option} must be a positive number, got {value}")


#: the default Modbus request timeout as a share of the period. Measured on loopback on this
#: project's 2-core machine (bench/modbus_roundtrip.py, docs/rig.md): the read round trip's
#: median is 0.45-0.5 ms, but its p99 5.4 ms with the neighbours' load alone (load 3.4) and
#: 12.8 ms with two CPU-bound processes beside it (max 24 ms). Half a period (5 ms at 100 Hz)
#: failed 3.4 % and 10.4 % of those reads (each a safe-state cycle, and a connection reset
#: when two came in a row); 0.8 period (8 ms) 0.03 % and 6.6 %, and still leaves 2 ms of the
#: cycle for the FMU step and the write. A dead PLC costs 3 ms more before its safe state.
TIMEOUT_SHARE_OF_PERIOD = 0.8


def default_timeout(rate: float) -> float:
    """The Modbus request timeout when --timeout is not given: 0.8 of a period, at most 50 ms
    (always shorter than the period, at any rate; TIMEOUT_SHARE_OF_PERIOD says why)."""
    return min(0.05, TIMEOUT_SHARE_OF_PERIOD / rate)


def _cmd_gateway(args: argparse.Namespace) -> int:
    from gateway.modbus import parse_address
    from gateway.regmap import MapError, load_map
    from orchestrator.fmu import FmuError
    from orchestrator.fmu_archive import FmuArchive

    _positive(args.rate, "--rate", UsageError)
    if args.rate > 10_000:
        raise UsageError(f"--rate {args.rate} Hz is beyond what a Modbus TCP loop can do")
    _positive(args.duration, "--duration", UsageError)
    _positive(args.timeout, "--timeout", UsageError)
    _positive(args.lockstep_timeout, "--lockstep-timeout", UsageError)
    _positive(args.status, "--status", UsageError)
    _positive(args.window, "--window", UsageError)
    if not 0.0 <= args.max_safe_share <= 1.0:
        raise UsageError(f"--max-safe-share must be within 0..1, got {args.max_safe_share}")
    period = 1.0 / args.rate
    if args.timeout is not None and args.timeout >= period and not args.lockstep:
        raise UsageError(
            f"--timeout {args.timeout:g} s must be shorter than the period {period:g} s "
            f"(--rate {args.rate:g} Hz): a request may not outlast its cycle"
        )
    if not args.spin_us >= 0:
        raise UsageError(f"--spin-us must be >= 0, got {args.spin_us}")
    if args.trust is not None and args.allow_unvalidated:
        raise UsageError("--trust and --allow-unvalidated contradict each other")
    if args.rig is not None and args.allow_unvalidated:
        raise UsageError("--rig and --allow-unvalidated contradict each other")
    try:
        host, port = parse_address(args.plc, 502)
    except ValueError as exc:
        raise UsageError(f"--plc: {exc}") from None
    fmu_path = Path(args.fmu)
    if not fmu_path.is_file():
        raise UsageError(f"--fmu: {fmu_path} does not exist")
    try:
        regmap = load_map(args.map)
    except MapError as exc:
        raise UsageError(_indent("invalid register map:", exc)) from None
    try:  # read once: the bytes hashed against the record are the only bytes loaded
        arc = FmuArchive.open(fmu_path, name="controller")
    except FmuError as exc:
        raise UsageError(str(exc)) from None
    try:
        return _run_gateway(args, arc, regmap, host, port, period)
    finally:
        arc.close()


def _run_gateway(
    args: argparse.Namespace,
    arc: object,
    regmap: object,
    host: str,
    port: int,
    period: float,
) -> int:
    from gateway.loop import format_summary, run_verdict

    fmu_path = Path(args.fmu)
    _check_record(args, arc, fmu_path)
    controller = _load_controller(arc, fmu_path)
    specs = _bind_controller(controller, regmap, args, period, fmu_path)
    gateway, cfg = _build_gateway(args, controller, regmap, host, port, specs)
    _realtime(args.rt_priority, UsageError)
    _on_stop_signals(gateway.stop)
    bands = ", ".join(f"{s.register.name} [{s.lo:g}, {s.hi:g}] N" for s in specs)
    mode = "in lock-step" if args.lockstep else "in real time"
    print(
        f"gateway: {fmu_path.name} (sha256 {arc.sha256[:16]}…, loaded from its private copy) "
        f"at {args.rate:g} Hz {mode} against {host}:{port}; bands {bands}",
        flush=True,
    )
    summary = gateway.run()
    print(f"gateway: {format_summary(summary)}", flush=True)
    print(f"gateway: {gateway.status_line()}", flush=True)
    if cfg.log:
        print(f"gateway: log {cfg.log}, summary {cfg.log.with_suffix('.summary.json')}")
    verdict = summary.get("failure") or run_verdict(summary, f"{host}:{port}", args.max_safe_share)
    if verdict:
        print(f"mtaps gateway: {verdict}", file=sys.stderr, flush=True)
        return EXIT_CHECK_FAILED
    return EXIT_OK


def _check_record(args: argparse.Namespace, arc: FmuArchive, fmu_path: Path) -> None:
    """The FMU's bytes against its validation record (UsageError if refused), or the loud
    warning of --allow-unvalidated."""
    from gateway.record import RecordError, require_valid

    if args.allow_unvalidated:
        print(
            "\n" + "!" * 78 + f"\n!! UNVALIDATED FMU: {fmu_path} is run without checking its "
            "validation record\n!! (--allow-unvalidated). Never do this on the rig with people "
            "or a real load.\n" + "!" * 78 + "\n",
            file=sys.stderr,
            flush=True,
        )
        return
    try:
        record = require_valid(
            fmu_path, args.record, sha256=arc.sha256, trust=args.trust, rig=args.rig
        )
    except RecordError as exc:
        raise UsageError(
            f"refusing to load the FMU: {exc} (validate it with `mtaps validate`, or "
            "--allow-unvalidated for bench work)"
        ) from None
    what = f"{record.model} {record.mode}, " if record.model else ""
    signed = f", signed by {args.trust}" if args.trust else ""
    print(
        f"validated: {fmu_path} sha256 {record.fmu_sha256[:16]}… ({what}{args.record}, "
        f"{record.created_utc}{signed})",
        flush=True,
    )
    print(f"validated for rig: {_rig_line(record, args.rig)}", flush=True)


def _rig_line(record: Record, rig: str | None) -> str:
    """Which rig file the record was validated against, its sha256, and how it was checked."""
    if rig is not None:
        how = f"the --rig {rig} given, same bytes"
    elif os.path.lexists(record.rig_file):
        how = "present here, same bytes"
    else:
        how = "not on this machine, not compared; --rig FILE to require it"
    return f"{record.rig_file} sha256 {record.rig_sha256} ({how})"


def _load_controller(arc: FmuArchive, fmu_path: Path) -> Controller:
    """The controller FMU instantiated from the archive's bytes, never the path again
    (UsageError if it cannot be, or if what loaded is not the bytes checked)."""
    from gateway.loop import Controller
    from orchestrator.fmu import FmuError

    try:
        controller = Controller(arc)  # the archive's bytes, never the path again
    except FmuError as exc:
        raise UsageError(str(exc)) from None
    loaded = getattr(getattr(controller.fmu, "archive", None), "sha256", None)
    if loaded != arc.sha256:  # what runs is what was hashed (and checked against the record)
        controller.terminate()
        raise UsageError(f"--fmu {fmu_path}: the loaded FMU is not the bytes that were checked")
    return controller


def _bind_controller(
    controller: Controller,
    regmap: RegisterMap,
    args: argparse.Namespace,
    period: float,
    fmu_path: Path,
) -> list[OutputSpec]:
    """The output specs of the FMU on the register map at --rate, the controller started
    (UsageError, the FMU terminated, if it does not fit or does not start)."""
    from gateway.loop import bind_map
    from orchestrator.fmu import FmuError

    fmu = controller.fmu
    specs, problems, warnings = bind_map(
        regmap,
        {n: p.unit for n, p in fmu.inputs.items()},
        {n: p.unit for n, p in fmu.outputs.items()},
        fmu.parameters,
    )
    sample_time = fmu.parameters.get("sample_time")
    if sample_time is not None and not math.isclose(sample_time, period, rel_tol=1e-9):
        problems.append(
            f"--rate {args.rate:g} Hz: {fmu_path.name} steps only at its sample_time "
            f"{sample_time:g} s (its deployed start value; {1.0 / sample_time:g} Hz)"
        )
    if problems:
        controller.terminate()
        raise UsageError(
            "the FMU does not fit the register map or the rate:\n  " + "\n  ".join(problems)
        )
    for w in warnings:
        print(f"mtaps gateway: warning: {w}", file=sys.stderr)
    try:
        controller.start(0.0)
    except FmuError as exc:
        controller.terminate()
        raise UsageError(str(exc)) from None
    return specs


def _build_gateway(
    args: argparse.Namespace,
    controller: Controller,
    regmap: RegisterMap,
    host: str,
    port: int,
    specs: list[OutputSpec],
) -> tuple[Gateway, LoopConfig]:
    """The PLC client and the loop as the options set them: (gateway, its LoopConfig)."""
    from gateway.loop import Gateway, LoopConfig
    from gateway.modbus import PlcClient

    if args.lockstep and regmap.lockstep is None:
        controller.terminate()
        raise UsageError(f"--lockstep: {regmap.path} has no [lockstep] registers (cycle, ack)")
    fallback = LOCKSTEP_REQUEST_TIMEOUT_S if args.lockstep else default_timeout(args.rate)
    plc = PlcClient(regmap, host, port, timeout=args.timeout or fallback)
    cfg = LoopConfig(
        rate=args.rate,
        duration=args.duration,
        log=Path(args.log) if args.log else None,
        spin_s=args.spin_us * 1e-6,
        lockstep=args.lockstep,
        lockstep_timeout=args.lockstep_timeout,
        window_s=args.window,
        status_s=args.status,
    )
    return Gateway(controller, plc, specs, cfg), cfg


def _cmd_keygen(args: argparse.Namespace) -> int:
    from gateway.signing import keygen

    try:
        private, public = keygen(args.dir)
    except OSError as exc:
        raise UsageError(f"{args.dir}: {exc}") from None
    print(f"private key: {private} (mode 0600; for `mtaps validate --sign-key`)")
    print(f"public key:  {public} (for `mtaps gateway --trust`)")
    return EXIT_OK


def _cmd_rig_sim(args: argparse.Namespace) -> int:
    from gateway.lockstep import LockstepTimeoutError
    from gateway.modbus import parse_address
    from gateway.regmap import MapError, load_map
    from gateway.virtual_rig import RigConfig, VirtualRig, parse_injection
    from orchestrator.fmu import FmuError

    _positive(args.duration, "--duration", UsageError)
    _positive(args.step, "--step", UsageError)
    _positive(args.command_timeout, "--command-timeout", UsageError)
    _positive(args.lockstep_timeout, "--lockstep-timeout", UsageError)
    _positive(args.status, "--status", UsageError)
    _positive(args.window, "--window", UsageError)
    try:
        host, port = parse_address(args.listen, 5020)
        injections = tuple(parse_injection(text) for text in args.inject)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    try:
        regmap = load_map(args.map)
    except MapError as exc:
        raise UsageError(_indent("invalid register map:", exc)) from None
    ship_fmu = Path(args.fmus) / "ShipMotion.fmu"
    if not ship_fmu.is_file():
        raise UsageError(f"{ship_fmu} does not exist (run `mtaps build-fmus`)")
    cfg = RigConfig(
        regmap=regmap,
        ship_fmu=ship_fmu,
        host=host,
        port=port,
        condition=args.condition,
        payload=args.payload,
        taglines=not args.no_taglines,
        step=args.step,
        duration=args.duration,
        command_timeout=args.command_timeout,
        log=Path(args.log) if args.log else None,
        injections=injections,
        lockstep=args.lockstep,
        lockstep_timeout=args.lockstep_timeout,
        window_s=args.window,
        status_s=args.status,
    )
    try:
        rig = VirtualRig(cfg)
    except (ValueError, FmuError) as exc:
        raise UsageError(str(exc)) from None
    _on_stop_signals(rig.stop)
    _realtime(args.rt_priority, UsageError)
    clock = "lock-step" if args.lockstep else "real time"
    what = f"condition {args.condition}, {args.payload}, step {args.step * 1e3:g} ms, {clock}"

    def ready() -> None:
        print(f"rig-sim: serving {regmap.path} on {host}:{port} ({what})", flush=True)

    try:
        summary = rig.run(on_ready=ready)
    except OSError as exc:
        raise UsageError(str(exc)) from None
    except LockstepTimeoutError as exc:
        print(f"mtaps rig-sim: {exc}", file=sys.stderr, flush=True)
        return EXIT_CHECK_FAILED
    ended = f", ended: {summary['ended']}" if "ended" in summary else ""
    print(
        f"rig-sim: {summary['steps']} steps ({summary['plant_time_s']:.2f} s), "
        f"{summary['gateway_steps']} under gateway command, {summary['overruns']} overruns"
        f"{ended}; log {cfg.log}",
        flush=True,
    )
    print(f"rig-sim: {rig.status_line()}", flush=True)
    return EXIT_OK


def _indent(title: str, exc: Exception) -> str:
    return title + "\n  " + str(exc).replace("\n", "\n  ")


def _on_stop_signals(stop: object) -> None:
    """SIGINT and SIGTERM call `stop()` (the loop finishes its cycle and cleans up)."""

    def handler(signum: int, frame: object) -> None:
        stop()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
