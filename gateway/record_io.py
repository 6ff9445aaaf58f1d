"""What the validation record and its signature share: the error they raise and the capped,
regular-file-only read. Its own module so that gateway.signing (imported by gateway.record
when it signs or verifies) does not import gateway.record back."""

from __future__ import annotations

import os
import stat
from pathlib import Path


class RecordError(ValueError):
    """The record is missing, malformed, failed, unsigned, or not for the FMU's bytes."""


def read_capped(path: Path | str, limit: int, what: str) -> bytes:
    """At most `limit` bytes of a regular file, read once; RecordError naming it otherwise."""
    path = Path(path)
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):  # a FIFO would block open()
            raise RecordError(f"{path}: {what} is not a regular file")
        with open(path, "rb") as f:
            if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
                raise RecordError(f"{path}: {what} is not a regular file")
            data = f.read(limit + 1)
    except FileNotFoundError:
        raise RecordError(f"{path}: no {what}") from None
    except OSError as exc:
        raise RecordError(f"{path}: cannot read the {what}: {exc.strerror or exc}") from None
    if len(data) > limit:
        raise RecordError(f"{path}: {what} larger than {limit >> 20} MiB, refused unread")
    return data
