"""The PLC client: a strict Modbus TCP client (`ModbusTcp`) and `PlcClient`, which drives it
with one register map (gateway.regmap) through its codec (gateway.codec): one read of every
input, one write of every output.

`ModbusTcp` is a small strict Modbus TCP client on a plain socket rather than pymodbus' client:
every byte of a reply is checked against the request (transaction id, protocol id, length, unit
id, function code, byte count, echo), late replies are told apart by transaction id, each
request has its own timeout, and every failure is one PlcError, with no retries, threads or
framer recovery of its own. Wrapping pymodbus' client would mean guessing what its framer does
with a malformed or late frame; this is about 200 lines whose every path the hostile-PLC test
drives.
"""

from __future__ import annotations

import contextlib
import socket
import struct
import time
from collections import deque
from collections.abc import Sequence

from gateway.codec import Codec, PlcError
from gateway.regmap import RegisterMap

__all__ = ["EXCEPTIONS", "ModbusTcp", "PlcClient", "PlcError", "parse_address"]


def parse_address(text: str, default_port: int = 502) -> tuple[str, int]:
    """'HOST:PORT' (or 'HOST', or ':PORT') -> (host, port); loopback if no host. ValueError."""
    host, sep, port_text = text.rpartition(":")
    if not sep:
        host, port_text = text, ""
    host = host.strip("[]") or "127.0.0.1"
    try:
        port = int(port_text) if port_text else default_port
    except ValueError:
        raise ValueError(f"bad port in {text!r}") from None
    if not 0 < port < 65536:
        raise ValueError(f"port {port} out of range in {text!r}")
    return host, port


#: Modbus exception codes -> names (for the one-line PlcError message)
EXCEPTIONS = {
    1: "illegal function",
    2: "illegal data address",
    3: "illegal data value",
    4: "server device failure",
    5: "acknowledge",
    6: "server device busy",
    8: "memory parity error",
    10: "gateway path unavailable",
    11: "gateway target device failed to respond",
}
READ_FUNCTIONS = {"holding": 3, "input": 4}
WRITE_MULTIPLE = 16
_MAX_ADU_LENGTH = 254  # MBAP length field: unit id + PDU (at most 253 bytes)
_STALE_TIDS = 16  # unanswered requests whose late replies are still recognised and dropped
# A PLC this many requests behind (more than one cycle's read and write) is not catching up:
# each new request queues behind the old ones, so the connection is closed and re-opened. So
# is one that answers an old request and then not the current one in time: it stays one
# behind (measured: a server without TCP_NODELAY, once two replies are outstanding, holds
# each reply back until the next request acknowledges the one before, for good).
_MAX_BEHIND = 3


class ModbusTcp:
    """A strict Modbus TCP client on a plain blocking socket: read holding/input registers
    (function 3/4) and write multiple registers (16), one request at a time.

    A reply is taken only if it is the exact answer to the request just sent: its MBAP header
    has that request's transaction id, protocol id 0, a length within the frame limit and the
    map's unit id; its function code is the request's (or the request's + 0x80, an exception
    reply: PlcError naming the code); a read's byte count is 2 x count and the frame holds
    exactly that many bytes; a write's echo names the same address and count. Each request has
    its own deadline (`timeout` from the moment it is sent).

    A reply that arrives after its request timed out is recognised by its transaction id when
    it turns up later and dropped (never taken as the answer to a newer request); the
    connection stays up, so the next request can go out at once. A PLC that stays behind (a
    request timing out after a late reply to an older one came in, or _MAX_BEHIND requests
    unanswered) gets a fresh connection. A reply that cannot be framed (protocol id not 0,
    impossible length, an unknown transaction id, the peer closing or going silent mid-frame)
    leaves the byte stream at an unknown place: the socket is closed and `connect` must be
    called again. Every failure is a PlcError; nothing else escapes."""

    def __init__(self, host: str, port: int, unit: int, timeout: float) -> None:
        self.host, self.port, self.unit, self.timeout = host, port, unit, timeout
        self._sock: socket.socket | None = None
        self._address: tuple | None = None  # (family, type, proto, sockaddr) once resolved
        self._tid = 0
        self._stale: deque[int] = deque(maxlen=_STALE_TIDS)
        self.dropped_late = 0  # late replies recognised and dropped
        self._dropped_now = 0  # ... while waiting for the current request's reply

    @property
    def connected(self) -> bool:
        return self._sock is not None

    def connect(self) -> bool:
        """(Re)connect; True if connected. Any earlier socket is closed first. The address
        is resolved once (the first time it resolves): a name lookup can block for seconds,
        a reconnect in the loop must not."""
        self.close()
        sock = None
        try:
            if self._address is None:
                family, kind, proto, _, address = socket.getaddrinfo(
                    self.host, self.port, type=socket.SOCK_STREAM
                )[0]
                self._address = (family, kind, proto, address)
            family, kind, proto, address = self._address
            sock = socket.socket(family, kind, proto)
            sock.settimeout(self.timeout)
            sock.connect(address)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        except (OSError, ValueError, OverflowError, IndexError):
            if sock is not None:
                sock.close()
            return False
        self._sock = sock
        self._stale.clear()
        return True

    def close(self) -> None:
        sock, self._sock = self._sock, None
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.close()

    def read_registers(self, function: int, address: int, count: int) -> list[int]:
        """`count` registers from `address` with function 3 or 4."""
        body = self._transact(function, struct.pack(">HH", address, count))
        if len(body) < 1 or body[0] != 2 * count or len(body) != 1 + 2 * count:
            got = body[0] if body else "no"
            raise PlcError(
                f"read reply with byte count {got} and {max(0, len(body) - 1)} data bytes, "
                f"expected {2 * count} for {count} registers"
            )
        return list(struct.unpack(f">{count}H", body[1:]))

    def write_registers(self, address: int, values: Sequence[int]) -> None:
        """Write `values` (each 0..65535) from `address` with function 16."""
        n = len(values)
        try:
            data = struct.pack(f">HHB{n}H", address, n, 2 * n, *values)
        except struct.error as exc:
            raise PlcError(f"write block not encodable: {exc}") from None
        body = self._transact(WRITE_MULTIPLE, data)
        if body != struct.pack(">HH", address, n):
            raise PlcError(f"write reply {body.hex()} does not echo address {address} count {n}")

    # ---- one exchange ----------------------------------------------------------------------

    def _transact(self, function: int, data: bytes) -> bytes:
        """Send one request; the reply's data after its function code. PlcError otherwise."""
        sock = self._sock
        if sock is None:
            raise PlcError("not connected")
        self._tid = tid = self._tid % 0xFFFF + 1
        frame = struct.pack(">HHHBB", tid, 0, len(data) + 2, self.unit, function) + data
        deadline = time.monotonic() + self.timeout
        try:
            sock.settimeout(self.timeout)
            sock.sendall(frame)
        except OSError as exc:
            self.close()
            raise PlcError(f"send failed: {exc or type(exc).__name__}") from None
        self._dropped_now = 0
        while True:
            header = self._recv(7, deadline, tid, first=True)
            r_tid, r_pid, length, unit = struct.unpack(">HHHB", header)
            if r_pid != 0 or not 2 <= length <= _MAX_ADU_LENGTH:
                self.close()
                raise PlcError(
                    f"malformed reply header {header.hex()} (protocol id {r_pid}, length "
                    f"{length}): not a Modbus TCP frame"
                )
            pdu = self._recv(length - 1, deadline, tid, first=False)
            if r_tid == tid:
                break
            if r_tid in self._stale:  # the late answer to a request that timed out
                self._stale.remove(r_tid)
                self.dropped_late += 1
                self._dropped_now += 1
                continue
            self.close()
            raise PlcError(f"reply with transaction id {r_tid}, expected {tid}")
        if unit != self.unit:
            raise PlcError(f"reply from unit {unit}, expected {self.unit}")
        fc = pdu[0]
        if fc == function | 0x80:
            code = pdu[1] if len(pdu) == 2 else None
            name = EXCEPTIONS.get(code, "unknown code") if code is not None else "malformed"
            raise PlcError(f"exception reply to function {function}: code {code} ({name})")
        if fc != function:
            raise PlcError(f"reply with function code {fc}, expected {function}")
        return pdu[1:]

    def _recv(self, n: int, deadline: float, tid: int, first: bool) -> bytes:
        """Exactly n bytes by the deadline. A timeout before the first byte of a reply keeps
        the connection (the request's id is remembered as stale: its reply may come later);
        a timeout or EOF inside a frame closes it."""
        sock = self._sock
        assert sock is not None
        buf = bytearray()
        while len(buf) < n:
            left = deadline - time.monotonic()
            try:
                if left <= 0:
                    raise TimeoutError
                sock.settimeout(left)
                chunk = sock.recv(n - len(buf))
            except TimeoutError:
                if first and not buf:
                    self._stale.append(tid)
                    if self._dropped_now or len(self._stale) >= _MAX_BEHIND:
                        self.close()  # the PLC is behind and stays behind: start afresh
                        raise PlcError(
                            f"no reply within {self.timeout * 1e3:.1f} ms, "
                            f"{len(self._stale)} requests unanswered: connection reset"
                        ) from None
                    raise PlcError(f"no reply within {self.timeout * 1e3:.1f} ms") from None
                self.close()
                raise PlcError(f"reply cut off after {len(buf)} of {n} bytes (timeout)") from None
            except OSError as exc:
                self.close()
                raise PlcError(f"receive failed: {exc or type(exc).__name__}") from None
            if not chunk:
                self.close()
                raise PlcError(
                    "connection closed by the PLC"
                    + (f" mid-reply ({len(buf)} of {n} bytes)" if buf or not first else "")
                )
            buf += chunk
        return bytes(buf)


class PlcClient:
    """Modbus TCP client for one register map: one read of every input, one write of every
    output. Every failure (no connection, timeout, a malformed or refused reply, a block that
    does not fit the map) raises PlcError; `connect` may be called again at any time."""

    def __init__(self, regmap: RegisterMap, host: str, port: int, timeout: float = 0.02) -> None:
        self.codec = Codec(regmap)
        self.device_id = regmap.device_id
        self.host, self.port = host, port
        self.timeout = timeout
        self._function = READ_FUNCTIONS[regmap.read_function]
        self._modbus = ModbusTcp(host, port, regmap.device_id, timeout)

    @property
    def connected(self) -> bool:
        return self._modbus.connected

    @property
    def dropped_late(self) -> int:
        """Late replies recognised by transaction id and dropped."""
        return self._modbus.dropped_late

    def connect(self) -> bool:
        try:
            return self._modbus.connect()
        except Exception:  # never let a connection attempt end the gateway
            self._modbus.close()
            return False

    def read_raw(self) -> list[int]:
        """The read block: exactly `codec.read_count` registers."""
        c = self.codec
        try:
            regs = self._modbus.read_registers(self._function, c.read_address, c.read_count)
        except PlcError as exc:
            raise PlcError(f"read failed: {exc}") from None
        except Exception as exc:  # a bug must still end as a fault, never a crash
            self._modbus.close()
            raise PlcError(f"read failed: {type(exc).__name__}: {exc}") from None
        if len(regs) != c.read_count:
            raise PlcError(f"read {len(regs)} registers, expected {c.read_count}")
        return regs

    def read_inputs(self) -> tuple[dict[str, float], int]:
        """One read, decoded: SI inputs and the PLC heartbeat. PlcError on any failure."""
        regs = self.read_raw()
        try:
            return self.codec.read_inputs(regs)
        except PlcError:
            raise
        except Exception as exc:
            raise PlcError(f"read block not decodable: {type(exc).__name__}: {exc}") from None

    def read_lockstep(self) -> tuple[dict[str, float], int, int]:
        """One read, decoded: SI inputs, the PLC heartbeat and the lock-step `ack` count
        (the map must have [lockstep]). PlcError on any failure."""
        regs = self.read_raw()
        try:
            values, beat = self.codec.read_inputs(regs)
            ack = self.codec.read_ack(regs)
        except PlcError:
            raise
        except Exception as exc:
            raise PlcError(f"read block not decodable: {type(exc).__name__}: {exc}") from None
        if ack is None:
            raise PlcError("the register map has no [lockstep] registers")
        return values, beat, ack

    def write_raw(self, regs: Sequence[int]) -> None:
        """Write the write block (exactly `codec.write_count` registers)."""
        c = self.codec
        if len(regs) != c.write_count:
            raise PlcError(f"write block of {len(regs)} registers, expected {c.write_count}")
        try:
            self._modbus.write_registers(c.write_address, regs)
        except PlcError as exc:
            raise PlcError(f"write failed: {exc}") from None
        except Exception as exc:
            self._modbus.close()
            raise PlcError(f"write failed: {type(exc).__name__}: {exc}") from None

    def close(self) -> None:
        self._modbus.close()
