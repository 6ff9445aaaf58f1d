"""Progress of a long bound: a heartbeat line on stderr while a solver runs."""

from __future__ import annotations

import sys
import threading
import time

#: a solve taking longer than this prints a heartbeat on stderr, s
PROGRESS_AFTER_S = 5.0


class Heartbeat:
    """A line on stderr every PROGRESS_AFTER_S while HiGHS runs (it releases the GIL):
    "<who>: <what> (<seconds> s)"."""

    def __init__(self, what: str, who: str = "clairvoyant bound") -> None:
        self.what, self.who, self.t0 = what, who, time.perf_counter()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.wait(PROGRESS_AFTER_S):
            print(
                f"{self.who}: {self.what} ({time.perf_counter() - self.t0:.0f} s)",
                file=sys.stderr,
                flush=True,
            )

    def __enter__(self) -> Heartbeat:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()
