"""Lock-step: the virtual rig advances exactly one plant step per gateway cycle, synchronised
over the same Modbus TCP link as the real-time loop (the map's `[lockstep]` registers).

The gateway writes `cycle` = the number of command blocks it has sent (k + 1 after cycle k)
in the same write as its commands; the rig serves `ack` = the number of plant steps it has
done (n after step n - 1) in the same read block as the sensors of that step, written in one
go under the register lock. So:

- gateway cycle k waits (polling its one read) until `ack` == k: the sensors of t = k h;
- rig step k waits until `cycle` == k + 1: the gateway has read the sensors of step k and
  sent its command; the step then applies the command that came with `cycle` == k (computed
  from the sensors of t = (k - 1) h; the pretensions before the first), which is the
  Jacobi order of `mtaps run`: every part steps from the values the others had at the
  step's start, the controller's command reaching the winches one step later.

Both counters count modulo their type's range. Every wait is bounded (`timeout` of wall
time, LockstepTimeoutError: one line); a wait is also left when the peer stops (the gateway's
`stopped` fault bit, or a stop request), so a missing partner never hangs either side.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")

#: the first polls come quickly, then at most every POLL_MAX_S (a cycle's wait is usually one
#: plant step, ~0.1-1 ms; polling a 2-core machine harder only takes the rig's CPU)
POLL_MIN_S = 20e-6
POLL_MAX_S = 1e-3
DEFAULT_TIMEOUT_S = 30.0


class LockstepTimeoutError(RuntimeError):
    """The lock-step partner did not answer within the bound; the message is one line."""


def poll(
    attempt: Callable[[], T | None],
    timeout: float,
    what: Callable[[], str],
    stop: Callable[[], bool] = lambda: False,
) -> T | None:
    """Call `attempt` until it returns something other than None and return that; None if
    `stop()` turns true first; LockstepTimeoutError (`what()` says what was awaited) after
    `timeout` seconds of wall time. The pause between attempts doubles from POLL_MIN_S to
    POLL_MAX_S."""
    end = time.monotonic() + timeout
    pause = POLL_MIN_S
    while True:
        got = attempt()
        if got is not None:
            return got
        if stop():
            return None
        if time.monotonic() > end:
            raise LockstepTimeoutError(f"lock-step: {what()} within {timeout:g} s")
        time.sleep(pause)
        pause = min(POLL_MAX_S, 2 * pause)
