"""The run-osp child's watchdog (orchestrator/osp/isolated.py), deterministically: a real
child process that never reports (it sleeps for ever) stands for a hung libcosim or FMU; the
watchdog's timeout is set small. The parent must kill it (exit status -SIGKILL: a sleeping
child ends no other way) and reap it, and say so in one line. Nothing is timed: the test
only waits for the parent to act. The whole command (exit 2, one line, nothing left in the
temp folder): tests/integration/test_hostile_osp.py."""

from __future__ import annotations

import signal
import sys
from pathlib import Path

from orchestrator.osp.isolated import run_isolated

#: a child that takes its arguments and never reports nor exits
SILENT = (sys.executable, "-c", "import time\nwhile True:\n    time.sleep(60)")


def test_a_child_that_reports_nothing_is_killed(tmp_path: Path):
    work = tmp_path / "work"
    work.mkdir()
    outcome = run_isolated(tmp_path / "staged", work, None, False, stall_s=0.2, child=SILENT)
    assert outcome.kind == "crash" and outcome.steps_done == 0 and outcome.frame is None
    assert outcome.error == (
        "no progress for 0.2 s: libcosim or an FMU hangs (the process was killed)"
    )
    assert outcome.exit_status == -signal.SIGKILL


def test_a_child_that_reports_then_falls_silent_is_killed_too(tmp_path: Path):
    """Progress resets the watchdog; silence after it is still a hang (the steps reported
    are kept)."""
    talk_then_hang = (
        sys.executable,
        "-c",
        "import os, sys, time\nfd = int(sys.argv[3])\nos.write(fd, b'loaded 50\\nsteps 1\\n')\n"
        "while True:\n    time.sleep(60)",
    )
    work = tmp_path / "work"
    work.mkdir()
    seen: list[tuple[int, int]] = []
    outcome = run_isolated(
        tmp_path / "staged",
        work,
        None,
        False,
        lambda k, n: seen.append((k, n)),
        stall_s=0.2,
        child=talk_then_hang,
    )
    assert seen[-1] == (1, 50)
    assert outcome.kind == "crash" and outcome.steps_done == 1
    assert outcome.exit_status == -signal.SIGKILL
