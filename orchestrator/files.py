"""The one bounded reader of the files a user names (scenarios, sweeps, params files, raos.csv,
operability specs, results folders, the gateway's records, maps and keys).

A named file is untrusted input: it must be a regular file (a FIFO would block the open or
the read for ever, /dev/zero or /dev/urandom would be read without end, a folder is no file),
it is read through one descriptor opened without blocking, never more than its caller's
`limit` bytes, and text must decode (UTF-8). Anything else is a FileRefusedError whose message
says why in a few words, without the path (the caller names the file and the key that named
it). `format_size` prints a limit as people read it ("4 KiB", "16 MiB", "512 bytes").

Ground floor: imports nothing of ours.
"""

from __future__ import annotations

import os
import stat
import tomllib
from pathlib import Path
from typing import Any

_FLAGS = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
_CHUNK = 1 << 20


class FileRefusedError(ValueError):
    """A named file that is not read; the message says why, without the path. `reason` is
    one of REASONS ("missing", "not_regular" (a folder, FIFO, socket or device),
    "too_large", "unreadable", "not_text"), for callers that word it their own way."""

    def __init__(self, why: str, reason: str = "unreadable") -> None:
        super().__init__(why)
        self.reason = reason

    @property
    def missing(self) -> bool:
        return self.reason == "missing"


REASONS = ("missing", "not_regular", "too_large", "unreadable", "not_text")


class NotTomlError(ValueError):
    """A file that is not valid TOML (the message is the parser's, one line)."""


def format_size(n: int | float) -> str:
    """A size in bytes as people read it: "512 bytes", "4 KiB", "1.5 MiB", "2 GiB"."""
    n = int(n)
    for unit, shift in (("GiB", 30), ("MiB", 20), ("KiB", 10)):
        if n >= 1 << shift:
            value = n / (1 << shift)
            return f"{value:.0f} {unit}" if value >= 100 else f"{value:.3g} {unit}"
    return f"{n} byte" if n == 1 else f"{n} bytes"


def open_regular(path: Path | str, limit: int) -> int:
    """A descriptor on the regular file `path` whose size is at most `limit` bytes, opened
    without blocking (a FIFO or a device is refused, never waited on); FileRefusedError if
    not. The caller closes it (and still reads at most `limit` bytes: a file may grow)."""
    try:
        fd = os.open(path, _FLAGS)
    except FileNotFoundError:
        raise FileRefusedError("file not found", "missing") from None
    except IsADirectoryError:
        raise FileRefusedError("is a folder, not a file", "not_regular") from None
    except (OSError, ValueError) as exc:  # ValueError: a NUL in the path
        raise FileRefusedError(f"cannot be read: {_why(exc)}") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise FileRefusedError("is a folder, not a file", "not_regular")
        if not stat.S_ISREG(st.st_mode):
            raise FileRefusedError(
                "not a regular file (a FIFO, socket or device is not read)", "not_regular"
            )
        if st.st_size > limit:
            raise FileRefusedError(f"larger than the {format_size(limit)} allowed", "too_large")
    except BaseException:
        os.close(fd)
        raise
    return fd


def read_regular_file(path: Path | str, limit: int) -> bytes:
    """The bytes of the regular file at `path`, at most `limit` of them, read once through
    one descriptor (see open_regular); FileRefusedError saying why not."""
    fd = open_regular(path, limit)
    try:
        chunks, n = [], 0
        while n <= limit and (chunk := os.read(fd, min(_CHUNK, limit + 1 - n))):
            chunks.append(chunk)
            n += len(chunk)
    except OSError as exc:
        raise FileRefusedError(f"cannot be read: {_why(exc)}") from None
    finally:
        os.close(fd)
    if n > limit:  # it grew after the size was checked
        raise FileRefusedError(f"larger than the {format_size(limit)} allowed", "too_large")
    return b"".join(chunks)


def decode_text(data: bytes, encoding: str = "utf-8") -> str:
    """`data` as text (FileRefusedError "not UTF-8 text (... at byte N)" if it is not)."""
    try:
        return data.decode(encoding)
    except UnicodeDecodeError as exc:
        raise FileRefusedError(
            f"not UTF-8 text ({exc.reason} at byte {exc.start})", "not_text"
        ) from None


def read_text_file(path: Path | str, limit: int, encoding: str = "utf-8") -> str:
    """The text of the regular file at `path` (at most `limit` bytes, decoded strictly;
    newlines as Path.read_text reads them); FileRefusedError saying why not."""
    text = decode_text(read_regular_file(path, limit), encoding)
    return text.replace("\r\n", "\n").replace("\r", "\n")


def read_toml_file(path: Path | str, limit: int) -> dict[str, Any]:
    """The TOML table in the regular file at `path` (at most `limit` bytes, UTF-8);
    FileRefusedError if it cannot be read, NotTomlError if it is not TOML (a document
    nested too deeply for the parser included, and bytes that are not UTF-8)."""
    data = read_regular_file(path, limit)
    try:
        text = data.decode("utf-8")
        return tomllib.loads(text.replace("\r\n", "\n").replace("\r", "\n"))
    except UnicodeDecodeError as exc:
        raise NotTomlError(f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise NotTomlError(" ".join(str(exc).split())) from None
    except RecursionError:
        raise NotTomlError("nested too deeply") from None


def _why(exc: BaseException) -> str:
    return str(getattr(exc, "strerror", None) or exc)
