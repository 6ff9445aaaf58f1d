"""Run a staged export in libcosim in a child process (orchestrator/osp/child.py), so that
whatever libcosim or an FMU does, `mtaps run-osp` lives to report it in one line and to
remove every temporary file.

Why a process: libcosim calls std::terminate (SIGABRT) when an FMU returns an error status
during initialisation (our C FMUs do for a refused parameter), and an FMU is native code
that may crash. The child's TMPDIR is a folder inside the caller's private folder, so
libcosim's unpacked FMUs (libcosim_* folders) go with it whatever happens to the child; its
output goes to a log file there (the crash message is read from it). It runs in its own
session: Ctrl-C reaches `mtaps`, which passes one SIGINT on (the child then stops and
writes the rows so far).

The watchdog: a child that reports no progress for `stall_s` (STALL_S, or `mtaps run-osp
--stall-s`) is killed and reaped, and the outcome says so ("crash", exit status -SIGKILL).
The child's command is a parameter (CHILD_COMMAND by default), so a test can run the
watchdog against a real child that never reports (tests/osp/test_watchdog.py, and the whole
command in tests/integration/test_hostile_osp.py).
"""

from __future__ import annotations

import dataclasses
import json
import os
import select
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from orchestrator.fmu_archive import one_line
from orchestrator.osp.child import STALL_S
from orchestrator.osp.export_system import NS_PER_S

#: the child: orchestrator/osp/child.py, given STAGED RESULT FD [--stop S] [--ssp]
CHILD_COMMAND = (sys.executable, "-P", "-m", "orchestrator.osp.child")
#: how long an interrupted child may take to write its rows
_INTERRUPT_WAIT_S = 60.0
_LOG = "child.log"
_MAX_LINE = 200


@dataclass(frozen=True)
class ChildOutcome:
    """What the child gave: the rows (None if it wrote none), the error and its kind ("run",
    "interrupted", "load", "crash"; "" for none), the steps done, the step (ns) and how its
    process ended (its exit status; -N for signal N, -9 when the watchdog killed it)."""

    frame: pd.DataFrame | None
    error: str | None
    kind: str
    steps_done: int
    step_ns: int | None
    exit_status: int | None = None

    def in_folder(self, staged: Path, folder: Path) -> ChildOutcome:
        """The outcome with the staged copy's path in its message read as `folder` (the
        user's: the copy is gone when the message is read)."""
        if self.error is None:
            return self
        error = self.error.replace(str(staged), str(folder))
        return dataclasses.replace(self, error=error)

    def complete(self, n_steps: int) -> ChildOutcome:
        """The outcome, a run that ended without an error but short of its rows made one."""
        rows = 0 if self.frame is None else len(self.frame)
        if self.error is not None or rows == n_steps + 1:
            return self
        error = f"libcosim recorded {rows} of {n_steps + 1} rows"
        return dataclasses.replace(self, error=error, kind="run")


def run_isolated(
    staged: Path,
    work: Path,
    stop: float | None,
    ssp: bool,
    on_progress: Callable[[int, int], None] | None = None,
    stall_s: float = STALL_S,
    child: Sequence[str] | None = None,
) -> ChildOutcome:
    """Run the export staged in `staged` in a child process (`child`, default CHILD_COMMAND,
    given STAGED RESULT FD [--stop S] [--ssp]); `work` (private) holds its temporary folder,
    log and results. `on_progress(steps_done, n_steps)` after each report; killed after
    `stall_s` without one."""
    result = work / "result"
    tmp = work / "tmp"
    result.mkdir(mode=0o700)
    tmp.mkdir(mode=0o700)
    read_fd, write_fd = os.pipe()
    cmd = [*(CHILD_COMMAND if child is None else child), str(staged), str(result)]
    cmd += [str(write_fd)] + (["--stop", repr(stop)] if stop is not None else [])
    cmd += ["--ssp"] if ssp else []
    with open(work / _LOG, "wb") as log:
        proc = subprocess.Popen(
            cmd,
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=log,
            pass_fds=(write_fd,),
            cwd=work,
            env=_child_env(tmp),
            start_new_session=True,
        )
    os.close(write_fd)
    try:
        steps, n_steps, stalled = _follow(proc, read_fd, on_progress, stall_s)
    finally:
        os.close(read_fd)
    return _outcome(proc, result, work / _LOG, steps, n_steps, stalled, stall_s)


def _child_env(tmp: Path) -> dict[str, str]:
    """The environment with TMPDIR in the private folder and this code first on the path."""
    root = str(Path(__file__).resolve().parents[2])
    env = dict(os.environ)
    env["TMPDIR"] = str(tmp)
    env["PYTHONPATH"] = os.pathsep.join([root, *filter(None, [env.get("PYTHONPATH")])])
    return env


def _follow(
    proc: subprocess.Popen,
    fd: int,
    on_progress: Callable[[int, int], None] | None,
    stall_s: float,
) -> tuple[int, int, bool]:
    """Read the child's reports until it closes the pipe: (steps done, steps, stalled).
    Ctrl-C is passed on to the child once."""
    buffer, steps, n_steps = b"", 0, 0
    last = time.monotonic()
    interrupted_at: float | None = None
    while True:
        try:
            limit = _INTERRUPT_WAIT_S if interrupted_at is not None else stall_s
            ready, _, _ = select.select([fd], [], [], min(1.0, limit))
            now = time.monotonic()
            if not ready:
                if now - (interrupted_at or last) > limit:
                    proc.kill()
                    proc.wait()
                    return steps, n_steps, interrupted_at is None
                continue
            chunk = os.read(fd, 4096)
            if not chunk:
                proc.wait()
                return steps, n_steps, False
            last = now
            buffer += chunk
            *lines, buffer = buffer.split(b"\n")
            buffer = buffer[-_MAX_LINE:]
            for line in lines:
                steps, n_steps = _report(line, steps, n_steps)
                if on_progress is not None:
                    on_progress(steps, n_steps)
        except KeyboardInterrupt:
            if interrupted_at is None and proc.poll() is None:
                interrupted_at = time.monotonic()
                proc.send_signal(signal.SIGINT)


def _report(line: bytes, steps: int, n_steps: int) -> tuple[int, int]:
    words = line.decode(errors="replace").split()
    if len(words) == 2 and words[1].isdigit():
        if words[0] == "loaded":
            return steps, int(words[1])
        if words[0] == "steps":
            return int(words[1]), n_steps
    return steps, n_steps


def _outcome(
    proc: subprocess.Popen,
    result: Path,
    log: Path,
    steps: int,
    n_steps: int,
    stalled: bool,
    stall_s: float,
) -> ChildOutcome:
    """The child's results, or the reason it left none."""
    status_path = result / "status.json"
    if proc.returncode == 0 and status_path.is_file():
        status = json.loads(status_path.read_text())
        if "load_error" in status:
            return ChildOutcome(None, status["load_error"], "load", 0, None, proc.returncode)
        frame = _frame(result, status["step_ns"])
        return ChildOutcome(
            frame, status["error"], status["kind"], status["steps_done"], status["step_ns"], 0
        )
    if stalled:
        why = f"no progress for {stall_s:g} s: libcosim or an FMU hangs (the process was killed)"
    else:
        why = f"its process ended with {_ended(proc.returncode)}: {_last_words(log)}"
    return ChildOutcome(None, why, "crash", steps, None, proc.returncode)


def _frame(result: Path, step_ns: int) -> pd.DataFrame:
    columns = json.loads((result / "columns.json").read_text())
    values = np.load(result / "values.npy", allow_pickle=False)
    rows = values.shape[0] if values.ndim == 2 else 0
    data = {"time": np.round(np.arange(rows) * step_ns / NS_PER_S, 9)}
    data.update({name: values[:, i] for i, name in enumerate(columns)})
    return pd.DataFrame(data)


def _ended(returncode: int | None) -> str:
    if returncode is not None and returncode < 0:
        try:
            return signal.Signals(-returncode).name
        except ValueError:
            return f"signal {-returncode}"
    return f"exit status {returncode}"


def _last_words(log: Path) -> str:
    """The message a crashed child left: the exception libcosim terminated on (its what()),
    else the last line of its output, else a note that there was none."""
    try:
        with open(log, "rb") as f:
            f.seek(max(0, f.seek(0, os.SEEK_END) - 65536))
            tail = f.read().decode(errors="replace")
    except OSError:
        tail = ""
    lines = [line.strip() for line in tail.splitlines() if line.strip()]
    for line in reversed(lines):
        if line.startswith("what():"):
            return one_line(line.removeprefix("what():").strip(), 300)
    return one_line(lines[-1], 300) if lines else "no message"
