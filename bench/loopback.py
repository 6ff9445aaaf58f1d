"""What the loopback HIL benches share: a CPU-bound spinner, a free TCP port, and the wait for
`mtaps rig-sim` to serve (gateway_loop.py, hil_realtime.py, modbus_roundtrip.py)."""

from __future__ import annotations

import socket
import subprocess
import time


def spin() -> None:
    """A CPU-bound loop, the busy neighbour a bench runs beside the loop it measures."""
    while True:
        pass


def free_port() -> int:
    """A TCP port on loopback that nothing listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_serving(port: int, proc: subprocess.Popen, timeout: float = 60.0) -> None:
    """Until `proc` (a rig-sim) accepts connections on `port`; RuntimeError if it exits first
    or does not within `timeout` s."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.poll() is not None:
            raise RuntimeError("rig-sim exited before serving")
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.05)
    raise RuntimeError(f"rig-sim not serving on {port}")
