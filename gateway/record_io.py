"""What the validation record and its signature share: the error they raise and the capped,
regular-file-only read (orchestrator.files, worded for records). Its own module so that
gateway.signing (imported by gateway.record when it signs or verifies) does not import
gateway.record back."""

from __future__ import annotations

from pathlib import Path

from orchestrator.files import FileRefusedError, format_size, read_regular_file


class RecordError(ValueError):
    """The record is missing, malformed, failed, unsigned, or not for the FMU's bytes."""


def read_capped(path: Path | str, limit: int, what: str) -> bytes:
    """At most `limit` bytes of a regular file, read once through one descriptor opened
    without blocking (a FIFO or a device is refused, never waited on); RecordError naming
    it and, for an oversized file, the real limit ("4 KiB", "16 MiB") otherwise."""
    path = Path(path)
    try:
        return read_regular_file(path, limit)
    except FileRefusedError as exc:
        if exc.reason == "missing":
            raise RecordError(f"{path}: no {what}") from None
        if exc.reason == "not_regular":
            raise RecordError(f"{path}: {what} is not a regular file") from None
        if exc.reason == "too_large":
            raise RecordError(
                f"{path}: {what} larger than {format_size(limit)}, refused unread"
            ) from None
        why = str(exc).removeprefix("cannot be read: ")
        raise RecordError(f"{path}: cannot read the {what}: {why}") from None
