"""Wall time of `mtaps tables` with 1 and 2 Dask workers, and the sweep speed-up from 1 to 2.

Both run through the real CLI (a LocalCluster of worker processes each time), one after the
other in this process, so the ratio compares like with like on this machine. Target:
`mtaps tables` under 60 s with 2 workers on a 2-core machine.

    python bench/tables_workers.py [--fmus build/fmus] [--sweep SWEEP.toml]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def timed(args: list[str]) -> float:
    start = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "orchestrator.cli", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
    )
    elapsed = time.perf_counter() - start
    if proc.returncode not in (0, 1):
        raise SystemExit(f"mtaps {' '.join(args)} failed:\n{proc.stderr[-2000:]}")
    return elapsed


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmus", default="build/fmus")
    ap.add_argument("--sweep", default="scenarios/sweeps/rig_hoist_length.toml")
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory(prefix="mtaps-bench-") as tmp:
        for what, cmd in (
            ("mtaps tables", ["tables", "--format", "csv", "--fmus", args.fmus]),
            ("mtaps sweep", ["sweep", args.sweep, "--fmus", args.fmus]),
        ):
            times = {}
            for workers in (1, 2):
                out = Path(tmp) / f"{cmd[0]}_{workers}"
                times[workers] = timed([*cmd, "--out", str(out), "--workers", str(workers)])
            rows.append((what, times[1], times[2]))
    print(f"{'command':14s} {'1 worker s':>11s} {'2 workers s':>12s} {'speed-up':>9s}")
    for what, t1, t2 in rows:
        print(f"{what:14s} {t1:11.1f} {t2:12.1f} {t1 / t2:8.2f}x")
    t2 = rows[0][2]
    print(
        f"target: mtaps tables < 60 s with 2 workers: "
        f"{'met' if t2 < 60 else 'NOT met'} ({t2:.0f} s)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
