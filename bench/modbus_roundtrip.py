"""The Modbus read round trip on loopback, idle and under load: what the gateway's default
request timeout (`mtaps gateway --timeout`) is chosen from.

`mtaps rig-sim` serves the paper rig's map (its Modbus server in its own process, as in the
HIL runs); the gateway's strict client (gateway.modbus.PlcClient) reads the whole read block
at 100 Hz on absolute deadlines, as the loop does, with a timeout far above any reply
(0.5 s), so every round trip is measured instead of cut off. Per load (idle; N CPU-bound
processes beside it) it prints the median, p99, p99.9 and max round trip, and the share of
reads that each candidate timeout would have turned into a `read_failed` cycle (the safe
state). Figures only, no assertions.

    python bench/modbus_roundtrip.py [--reads 3000] [--busy 0 2] [--fmus build/fmus]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from loopback import free_port, spin, wait_serving  # bench/loopback.py

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
MTAPS = [sys.executable, "-c", "import sys; from orchestrator.cli import main; sys.exit(main())"]
CANDIDATES_MS = (2.0, 5.0, 8.0, 10.0, 20.0, 50.0)
PERIOD = 0.01


def _uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def measure(port: int, reads: int) -> list[float]:
    """`reads` round trips (s) of the whole read block at 100 Hz; a failed read counts as inf."""
    from gateway.modbus import PlcClient
    from gateway.regmap import DEFAULT_MAP, load_map

    plc = PlcClient(load_map(DEFAULT_MAP), "127.0.0.1", port, timeout=0.5)
    if not plc.connect():
        raise RuntimeError(f"cannot connect to 127.0.0.1:{port}")
    out = []
    start = time.monotonic()
    try:
        for k in range(reads):
            delay = start + k * PERIOD - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            t0 = time.perf_counter()
            try:
                plc.read_raw()
            except Exception:
                out.append(float("inf"))
                plc.connect()
                continue
            out.append(time.perf_counter() - t0)
    finally:
        plc.close()
    return out


def quantile(sorted_values: list[float], q: float) -> float:
    return sorted_values[min(len(sorted_values) - 1, max(0, round(q * len(sorted_values)) - 1))]


def report(label: str, rtt: list[float]) -> None:
    s = sorted(rtt)
    ms = 1e3
    over = "  ".join(
        f">{c:g} ms {100 * sum(1 for v in s if v * ms > c) / len(s):.2f} %" for c in CANDIDATES_MS
    )
    print(
        f"{label:<8} median {quantile(s, 0.5) * ms:.3f}  p99 {quantile(s, 0.99) * ms:.3f}  "
        f"p99.9 {quantile(s, 0.999) * ms:.3f}  max {s[-1] * ms:.3f} ms   over: {over}",
        flush=True,
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--reads", type=int, default=3000, help="reads per load, at 100 Hz (3000)")
    ap.add_argument("--busy", type=int, nargs="+", default=[0, 2], help="busy processes (0 2)")
    ap.add_argument("--fmus", type=Path, default=REPO / "build" / "fmus")
    args = ap.parse_args()
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    print(
        f"Modbus read round trip on loopback ({os.cpu_count()} cores), {args.reads} reads at "
        f"100 Hz per load, the paper rig's read block from `mtaps rig-sim`"
    )
    with tempfile.TemporaryDirectory() as d:
        port = free_port()
        rig = subprocess.Popen(
            [*MTAPS, "rig-sim", "--listen", f"127.0.0.1:{port}", "--fmus", args.fmus,
             "--log", Path(d) / "rig.csv"],
            cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )  # fmt: skip
        try:
            wait_serving(port, rig, 120.0)
            for busy in args.busy:
                spinners = [mp.get_context("spawn").Process(target=spin) for _ in range(busy)]
                for s in spinners:
                    s.start()
                try:
                    time.sleep(1.0 if busy else 0.0)
                    rtt = measure(port, args.reads)
                    print(f"({_uptime()})")
                finally:
                    for s in spinners:
                        s.kill()
                        s.join()
                report(f"busy {busy}", rtt)
        finally:
            rig.terminate()
            rig.wait(30)


if __name__ == "__main__":
    main()
