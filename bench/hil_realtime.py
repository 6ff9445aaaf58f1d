"""The real-time HIL run's physics, with the machine's load: what the tests no longer judge.

The HIL tests judge swing, offsets and bands in lock-step (`--lockstep`: the same figures on
every run, busy machine or not). In real time the figures depend on the machine: a late
gateway cycle, a read timeout, a safe-state episode or a hand-back ramp change what the rig
does. This bench runs the real-time pair (`mtaps rig-sim` + `mtaps gateway` at 100 Hz, each
in its own processes, condition 1, beam in the ASPD) beside an uncontrolled rig-sim, the same
case once in lock-step for reference, and prints per run: the load (`uptime`), the share of
plant steps under gateway command, deadline misses, overruns, fault episodes and the share of
cycles in the safe state, and per angle the half peak-to-peak / offset / peak over the last
10 s of plant time against the uncontrolled rig and the lock-step run. Figures only, no
assertions.

    python bench/hil_realtime.py                          # MtapsController, 20 s, 1 run
    python bench/hil_realtime.py --repeat 3 --busy 2      # two CPU-bound processes beside it
    python bench/hil_realtime.py --fmu MtapsPositioner    # against the detached taglines
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
from loopback import free_port, spin, wait_serving  # bench/loopback.py

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
MTAPS = [sys.executable, "-c", "import sys; from orchestrator.cli import main; sys.exit(main())"]
MAP = REPO / "gateway" / "data" / "paper_rig_map.toml"
ANGLES = ("theta1", "psi1", "theta2", "psi2")
SHIP_PERIODS = (6.0, 10.0)  # rig condition 1: roll, pitch (s)
ENV = {**os.environ, "PYTHONPATH": str(REPO)}


def _uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    except OSError:
        return "load average: " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def _start(args: list[object], out: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [*MTAPS, *map(str, args)],
        cwd=REPO,
        env=ENV,
        stdout=out.open("w"),
        stderr=subprocess.STDOUT,
    )


def _rig(tmp: Path, name: str, duration: float, *extra: object) -> tuple[subprocess.Popen, int]:
    port = free_port()
    proc = _start(
        ["rig-sim", "--listen", f"127.0.0.1:{port}", "--log", tmp / f"{name}.csv",
         "--condition", 1, "--payload", "sbp", "--duration", duration, *extra],
        tmp / f"{name}.out",
    )  # fmt: skip
    wait_serving(port, proc, 120.0)
    return proc, port


def _gateway(tmp: Path, fmu: Path, port: int, *extra: object) -> subprocess.Popen:
    return _start(
        ["gateway", "--fmu", fmu, "--map", MAP, "--plc", f"127.0.0.1:{port}",
         "--allow-unvalidated", "--max-safe-share", 1, "--log", tmp / "gw.csv", *extra],
        tmp / "gw.out",
    )  # fmt: skip


def figures(rig: pd.DataFrame, lo: float, hi: float) -> dict[str, tuple[float, float, float]]:
    """Per angle over plant time [lo, hi): (half peak-to-peak, offset, peak |angle|) in deg,
    the offset the constant of a fit with the ship's harmonics (as validate takes it)."""
    from gateway.validation.closed_loop import offset_fit

    w = rig[(rig.t >= lo) & (rig.t < hi)]
    out = {}
    for a in ANGLES:
        x = w[a].to_numpy()
        out[a] = (
            float(np.degrees(x.max() - x.min()) / 2),
            float(np.degrees(offset_fit(w.t.to_numpy(), x, SHIP_PERIODS))),
            float(np.degrees(np.abs(x).max())),
        )
    return out


def run_realtime(tmp: Path, fmu: Path, duration: float, free_args: tuple) -> dict:
    """One real-time HIL run beside the uncontrolled rig: rig logs, gateway summary."""
    free, _ = _rig(tmp, "free", duration, *free_args)
    gw = None
    try:
        port = free_port()
        gw = _gateway(tmp, fmu, port)
        time.sleep(1.0)  # the gateway holds the safe state until the rig serves
        ctrl = _start(
            ["rig-sim", "--listen", f"127.0.0.1:{port}", "--log", tmp / "ctrl.csv",
             "--condition", 1, "--payload", "sbp", "--duration", duration],
            tmp / "ctrl.out",
        )  # fmt: skip
        ctrl.wait(duration + 300)
        free.wait(duration + 300)
    finally:
        if gw is not None:
            gw.send_signal(signal.SIGTERM)
            gw.wait(60)
        if free.poll() is None:
            free.kill()
    return {
        "ctrl": pd.read_csv(tmp / "ctrl.csv"),
        "free": pd.read_csv(tmp / "free.csv"),
        "summary": json.loads((tmp / "gw.summary.json").read_text()),
    }


def run_lockstep(tmp: Path, fmu: Path, duration: float) -> pd.DataFrame:
    """The same case in lock-step: its rig log."""
    rig, port = _rig(tmp, "lockstep", duration, "--lockstep")
    gw = _start(
        ["gateway", "--fmu", fmu, "--map", MAP, "--plc", f"127.0.0.1:{port}", "--lockstep",
         "--duration", duration, "--allow-unvalidated", "--log", tmp / "gw_ls.csv"],
        tmp / "gw_ls.out",
    )  # fmt: skip
    gw.wait(duration * 20 + 300)
    rig.wait(120)
    return pd.read_csv(tmp / "lockstep.csv")


def _row(label: str, fig: dict, ref: dict | None = None) -> str:
    cells = []
    for a in ANGLES:
        amp, off, peak = fig[a]
        cell = f"{a} {amp:5.2f}/{off:+5.2f}/{peak:5.2f}"
        if ref is not None:
            cell += f" (offset {off - ref[a][1]:+.2f})"
        cells.append(cell)
    return f"  {label:<12} " + ", ".join(cells)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--duration", type=float, default=20.0, help="plant time per run, s (20)")
    ap.add_argument("--repeat", type=int, default=1, help="real-time runs (1)")
    ap.add_argument("--busy", type=int, default=0, help="CPU-bound processes beside it (0)")
    ap.add_argument("--fmus", type=Path, default=REPO / "build" / "fmus")
    ap.add_argument(
        "--fmu", default="MtapsController", choices=("MtapsController", "MtapsPositioner")
    )
    args = ap.parse_args()
    fmu = args.fmus / f"{args.fmu}.fmu"
    free_args = ("--no-taglines",) if args.fmu == "MtapsPositioner" else ()
    window = (args.duration - 10.0, args.duration)
    spinners = [mp.get_context("spawn").Process(target=spin, daemon=True) for _ in range(args.busy)]
    for s in spinners:
        s.start()
    try:
        print(
            f"HIL in real time, {fmu.name}, rig condition 1, beam in the ASPD, "
            f"{args.duration:g} s, {os.cpu_count()} cores, {args.busy} busy process(es)"
        )
        print(f"half p-p/offset/peak in deg over plant time {window[0]:g}..{window[1]:g} s")
        with tempfile.TemporaryDirectory() as d:
            ls = run_lockstep(Path(d), fmu, args.duration)
            ls_fig = figures(ls, *window)
            for n in range(1, args.repeat + 1):
                tmp = Path(d) / f"run{n}"
                tmp.mkdir()
                before = _uptime()
                run = run_realtime(tmp, fmu, args.duration, free_args)
                after = _uptime()
                free_fig = figures(run["free"], *window)
                s = run["summary"]
                share = float((run["ctrl"][run["ctrl"].t >= 2.0].source == 1).mean())
                print(f"run {n}: before: {before}\n       after:  {after}")
                print(
                    f"  {100 * share:.1f} % of the plant steps under gateway command; "
                    f"deadline misses {s['deadline_misses']}, overruns {s['overruns']}, "
                    f"fault episodes {s['fault_episodes']}, fault cycles {s['fault_cycles']}, "
                    f"safe-state share {100 * (s['safe_share'] or 0):.1f} %, reconnects "
                    f"{s['reconnects']}, read latency p99 {1e3 * s['latency_s']['p99']:.2f} ms"
                )
                print(_row("uncontrolled", free_fig))
                print(_row("lock-step", ls_fig, free_fig))
                print(_row("real time", figures(run["ctrl"], *window), free_fig), flush=True)
    finally:
        for s in spinners:
            s.kill()


if __name__ == "__main__":
    main()
