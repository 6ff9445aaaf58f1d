"""The process that runs a checked, staged export in libcosim for `mtaps run-osp`
(started by orchestrator/osp/isolated.py; not a command of its own).

libcosim ends its process (std::terminate, SIGABRT) when an FMU returns an error status
during initialisation, and an FMU's native code may crash it: here that ends this process,
not `mtaps`. It reports on the file descriptor it is given ("loaded N", then "steps K" after
each chunk) and leaves in RESULT: status.json (the error and its kind, the steps done),
columns.json and values.npy (the rows recorded, without the time column).

    python -P -m orchestrator.osp.child STAGED RESULT FD [--stop S] [--ssp]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
from pathlib import Path

#: steps per report after the first (which also initialises the system)
CHUNK = 100
#: no report from the child for this long: the parent (orchestrator/osp/isolated.py) takes
#: it as hung and kills it (our slowest scenario, full scale, takes < 1 s for CHUNK steps;
#: loading, before the first report, a few seconds); `mtaps run-osp --stall-s` sets it, up
#: to MAX_STALL_S
STALL_S = 300.0
MAX_STALL_S = 86_400.0


def main(argv: list[str]) -> int:
    """Run the staged export; exit 0 whenever the results were written."""
    p = argparse.ArgumentParser(prog="orchestrator.osp.child")
    p.add_argument("staged", type=Path)
    p.add_argument("result", type=Path)
    p.add_argument("fd", type=int)
    p.add_argument("--stop", type=float)
    p.add_argument("--ssp", action="store_true")
    args = p.parse_args(argv)
    report = os.fdopen(args.fd, "w", buffering=1)
    status = _run(args, report)
    (args.result / "status.json").write_text(json.dumps(status))
    return 0


def _run(args: argparse.Namespace, report: object) -> dict:
    import numpy as np

    from orchestrator.osp.run import ExportedRun, OspLoadError, OspRunError

    try:
        run = ExportedRun(args.staged, args.stop, args.ssp, log_level="fatal")
    except OspLoadError as exc:
        return {"load_error": " ".join(str(exc).split())}
    print(f"loaded {run.n_steps}", file=report)
    error, kind = None, ""
    try:
        while run.steps_done < run.n_steps:
            run.advance(1 if run.steps_done == 0 else CHUNK)
            print(f"steps {run.steps_done}", file=report)
    except OspRunError as exc:
        error, kind = str(exc), "run"
    except KeyboardInterrupt:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        error, kind = f"interrupted at t = {run.time_reached:.6g} s", "interrupted"
    try:
        frame = run.frame()
    except OspRunError as exc:  # the observer lost samples: no rows
        frame = None
        error, kind = error or str(exc), kind or "run"
    columns = [] if frame is None else [c for c in frame.columns if c != "time"]
    values = np.zeros((0, 0)) if frame is None else frame[columns].to_numpy(dtype=float)
    np.save(args.result / "values.npy", values, allow_pickle=False)
    (args.result / "columns.json").write_text(json.dumps(columns))
    return {
        "error": None if error is None else " ".join(error.split()),
        "kind": kind,
        "steps_done": run.steps_done,
        "n_steps": run.n_steps,
        "step_ns": run.step_ns,
    }


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
