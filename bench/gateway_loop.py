"""The gateway's real-time loop against the virtual rig on loopback: how fast can it run?

For each rate (100, 250, 500 Hz, 1 kHz) and each load (idle; the other core kept busy by a
spinning process), `mtaps gateway` runs the controller FMU against `mtaps rig-sim` (each in its
own processes, as on the rig PC) and reports, from the gateway's own summary, p50/p99/max cycle
latency (cycle start -> outputs written) and start jitter (cycle start - deadline), and the
deadline-miss rate (late cycles over scheduled slots: one overrun counts once, however many
slots it skipped). It then names the highest rate with misses < 0.1 % per load. Figures only,
no assertions.

    python bench/gateway_loop.py [--duration 10] [--rates 100 250 500 1000] [--fmus build/fmus]
    python bench/gateway_loop.py --rates 100 --loads busy --duration 600   # the 10-min target
    python bench/gateway_loop.py --rt-priority 50   # both under SCHED_FIFO (root/CAP_SYS_NICE)
    python bench/gateway_loop.py --fmu MtapsPositioner --rates 100   # the positioner (nx states)

An FMU with a sample_time parameter (MtapsPositioner) runs only at 1 / sample_time (the gateway
refuses any other rate); the other rates are skipped with a note.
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
from pathlib import Path

from loopback import free_port, spin, wait_serving  # bench/loopback.py

REPO = Path(__file__).resolve().parents[1]
MTAPS = [sys.executable, "-c", "import sys; from orchestrator.cli import main; sys.exit(main())"]
MISS_TARGET = 0.001


def _cmd(*args: object) -> list[str]:
    return [*MTAPS, *map(str, args)]


def run_one(
    fmu: Path, fmus: Path, rate: float, duration: float, busy: bool, tmp: Path, rt: list[str]
) -> dict:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    port = free_port()
    address = f"127.0.0.1:{port}"
    rig_cmd = _cmd("rig-sim", "--listen", address, "--fmus", fmus, "--log", tmp / "rig.csv", *rt)
    rig = subprocess.Popen(
        rig_cmd, cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    spinner = None
    try:
        wait_serving(port, rig)
        if busy:
            spinner = mp.get_context("spawn").Process(target=spin, daemon=True)
            spinner.start()
        log = tmp / f"gw_{rate:g}_{int(busy)}.csv"
        gw_cmd = _cmd(
            "gateway", "--fmu", fmu, "--map", REPO / "gateway" / "data" / "paper_rig_map.toml",
            "--plc", address, "--rate", rate, "--duration", duration, "--allow-unvalidated",
            "--max-safe-share", 1,
            "--log", log, *rt,
        )  # fmt: skip
        subprocess.run(
            gw_cmd, cwd=REPO, env=env, check=True, capture_output=True, timeout=duration + 120
        )
        return json.loads(log.with_suffix(".summary.json").read_text())
    finally:
        if spinner is not None:
            spinner.kill()
        rig.send_signal(signal.SIGTERM)
        rig.wait(30)


def _rates_for(fmu: Path, rates: list[float]) -> list[float]:
    """The requested rates the FMU can run at: all of them, or only 1 / sample_time."""
    from fmpy import read_model_description

    starts = {v.name: v.start for v in read_model_description(str(fmu)).modelVariables}
    if starts.get("sample_time") is None:
        return rates
    fixed = 1.0 / float(starts["sample_time"])
    keep = [r for r in rates if abs(r - fixed) <= 1e-9 * fixed]
    skipped = [f"{r:g}" for r in rates if r not in keep]
    if skipped:
        print(f"{fmu.name} steps only at {fixed:g} Hz (its sample_time): skipping {skipped} Hz")
    return keep


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--duration", type=float, default=10.0, help="seconds per run (10)")
    ap.add_argument("--rates", type=float, nargs="+", default=[100.0, 250.0, 500.0, 1000.0])
    ap.add_argument("--loads", nargs="+", choices=("idle", "busy"), default=["idle", "busy"])
    ap.add_argument("--fmus", type=Path, default=REPO / "build" / "fmus")
    ap.add_argument(
        "--fmu",
        default="MtapsController",
        choices=("MtapsController", "MtapsPositioner"),
        help="the controller FMU in --fmus (MtapsController)",
    )
    ap.add_argument(
        "--rt-priority",
        type=int,
        metavar="N",
        help="run gateway and rig-sim under SCHED_FIFO priority N (needs root/CAP_SYS_NICE)",
    )
    args = ap.parse_args()
    fmu = args.fmus / f"{args.fmu}.fmu"
    rates = _rates_for(fmu, args.rates)
    rt = [] if args.rt_priority is None else ["--rt-priority", str(args.rt_priority)]
    sched = f"SCHED_FIFO {args.rt_priority}" if rt else "normal scheduling"
    print(
        f"gateway loop ({fmu.name}) on loopback, {os.cpu_count()} cores, "
        f"{args.duration:g} s per run, {sched}"
    )
    print(f"(load average before: {os.getloadavg()[0]:.2f})")
    head = (
        f"{'rate':>6} {'load':>5} | {'latency p50/p99/max us':>24} | "
        f"{'jitter p50/p99/max us':>24} | {'miss %':>7} {'overrun':>7} {'faults':>6}"
    )
    print(head)
    print("-" * len(head))
    best: dict[str, float | None] = {}
    with tempfile.TemporaryDirectory() as d:
        for load in args.loads:
            best[load] = None
            for rate in rates:
                s = run_one(fmu, args.fmus, rate, args.duration, load == "busy", Path(d), rt)
                lat, jit = s["latency_s"], s["jitter_s"]
                us = 1e6
                print(
                    f"{rate:6g} {load:>5} | {lat['p50'] * us:7.0f} {lat['p99'] * us:7.0f} "
                    f"{lat['max'] * us:8.0f} | {jit['p50'] * us:7.0f} {jit['p99'] * us:7.0f} "
                    f"{jit['max'] * us:8.0f} | {100 * s['miss_rate']:7.3f} "
                    f"{s.get('overruns', 0):7d} {s['fault_cycles']:6d}",
                    flush=True,
                )
                if s["miss_rate"] < MISS_TARGET:
                    best[load] = max(best[load] or 0.0, rate)
    for load, rate in best.items():
        text = f"{rate:g} Hz" if rate else "none of the rates"
        print(f"highest rate with misses < {100 * MISS_TARGET:g} % ({load}): {text}")
    print(f"(load average after: {os.getloadavg()[0]:.2f})")


if __name__ == "__main__":
    main()
