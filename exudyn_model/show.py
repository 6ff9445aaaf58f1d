"""`mtaps run --show`: Exudyn's own OpenGL renderer on the running plant, when a display is
available.

Exudyn's renderer (GLFW) needs a display: without DISPLAY or WAYLAND_DISPLAY it is not
tried, and `display_problem` says so in one line. With one, a throw-away process opens and
closes the renderer first: on a display that cannot be opened (DISPLAY=:99 with no X server)
Exudyn's render thread aborts the whole process ("X11: Failed to open display", SIGABRT), which
must not take the run with it; a probe that fails is said in one line too.
Either way the run goes on without the view (the results are the run's purpose; `mtaps
animate` draws a recorded run without a display). The view runs the simulation at real time
(sim seconds = wall seconds): faster than that, a lift flashes past in a few seconds. It
shows the solver's current state (copied into Exudyn's visualization configuration each
communication point; the solver's own state is not touched, so the results are the same).
Not bundled into Crane.fmu.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Mapping
from typing import TYPE_CHECKING

import exudyn as exu

if TYPE_CHECKING:
    from exudyn_model.component import ExudynCrane

#: redraw at most this often, wall-clock s
REDRAW_S = 1.0 / 30.0


#: the probe: open Exudyn's renderer, let it draw, close it
_PROBE = (
    "import exudyn as exu\n"
    "sc = exu.SystemContainer()\n"
    "sc.AddSystem()\n"
    "ok = sc.renderer.Start()\n"
    "sc.renderer.DoIdleTasks(waitSeconds=0.2, printPauseMessage=False)\n"
    "sc.renderer.Stop()\n"
    "raise SystemExit(0 if ok else 3)\n"
)


def display_problem(probe: bool = True) -> str | None:
    """Why no renderer can open here (one line), or None when one can: a display must be set
    and, with `probe`, a throw-away process must open Exudyn's renderer on it."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return "no display (neither DISPLAY nor WAYLAND_DISPLAY is set)"
    if not probe:
        return None
    where = os.environ.get("WAYLAND_DISPLAY") or os.environ.get("DISPLAY")
    try:
        proc = subprocess.run(
            [sys.executable, "-c", _PROBE], capture_output=True, text=True, timeout=30
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"Exudyn's renderer could not be tried on display {where}: {exc}"
    if proc.returncode != 0:
        said = " ".join(proc.stderr.split())[:160] or f"exit status {proc.returncode}"
        return f"Exudyn's renderer cannot open a window on display {where} ({said})"
    return None


class RendererView:
    """Observer: starts the renderer on `crane`'s system at the first observation and
    redraws it at real time; `problem` holds why it is not showing (printed once to stderr
    with `label`), and `close` stops it."""

    def __init__(self, crane: ExudynCrane, label: str = "mtaps run") -> None:
        self.crane = crane
        self.label = label
        self.problem: str | None = display_problem()
        self._renderer = None
        self._t0 = self._wall0 = 0.0
        self._drawn = 0.0
        if self.problem:
            self._say()

    def _say(self) -> None:
        print(f"{self.label}: --show: {self.problem}; running without the 3D view", file=sys.stderr)

    def _start(self, t: float) -> None:
        mbs = self.crane.mbs
        renderer = mbs.GetSystemContainer().renderer
        try:
            started = renderer.Start()
        except Exception as exc:  # GLFW / OpenGL refused
            started, why = False, f"{type(exc).__name__}: {exc}"
        else:
            why = "the renderer did not start (no OpenGL or GLFW on this display?)"
        if not started:
            self.problem = f"Exudyn's renderer cannot open a window: {why}"
            self._say()
            return
        self._renderer = renderer
        self._t0, self._wall0 = t, time.monotonic()

    def observe(self, k: int, t: float, signals: Mapping[str, float]) -> None:
        if self.problem:
            return
        if self._renderer is None:
            self._start(t)
            if self._renderer is None:
                return
        mbs = self.crane.mbs
        now = time.monotonic()
        ahead = (t - self._t0) - (now - self._wall0)
        if now - self._drawn >= REDRAW_S or ahead > 0:
            vis = exu.ConfigurationType.Visualization
            data = mbs.systemData
            data.SetODE2Coordinates(data.GetODE2Coordinates(), configuration=vis)
            data.SetODE2Coordinates_t(data.GetODE2Coordinates_t(), configuration=vis)
            mbs.SendRedrawSignal()
            self._renderer.DoIdleTasks(waitSeconds=max(0.0, ahead), printPauseMessage=False)
            self._drawn = time.monotonic()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.Stop()
            self._renderer = None
