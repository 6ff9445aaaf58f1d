"""The files of an export folder read as untrusted input: every entry is looked at without
following links, every regular file is read once through one descriptor within a size
limit and hashed from the bytes read; the bytes of the files an export has (the system
files, the events, mtaps-export.json, the FMUs) are kept, so what is checked is what is
later handed to libcosim (from a private copy, never from the folder again).

Refused, one line naming the entry: a symlink, FIFO, device or socket (a symlink could
point anywhere, a FIFO blocks a reader forever, /dev/zero never ends), more than
MAX_ENTRIES entries, a file over its limit, more than MAX_TOTAL_BYTES in all. Sub-folders
are left alone (an export writes none; nothing in them is loaded).

The limits, beside our own files (the 26 exportable scenarios of scenarios/, 2026-12): the
largest OspSystemStructure.xml is 158 KB and SystemStructure.ssd 344 KB (the positioner's
design as initial values), mtaps-export.json 0.5 KB, an FMU 164 KB (Crane.fmu).
"""

from __future__ import annotations

import hashlib
import os
import stat
from dataclasses import dataclass
from pathlib import Path

from orchestrator.errors import UsageError
from orchestrator.files import format_size
from orchestrator.fmu_archive import DEFAULT_LIMITS, MiB, one_line

#: entries a folder may hold (an export writes 5 to 7 files)
MAX_ENTRIES = 256
#: the system files (OspSystemStructure.xml, SystemStructure.ssd): ours are at most 344 KB
MAX_SYSTEM_FILE_BYTES = 4 * MiB
#: mtaps-export.json and events.yml: ours are under 1 KB
MAX_SMALL_FILE_BYTES = 1 * MiB
#: an FMU: FmuArchive's own limit (ours are at most 164 KB)
MAX_FMU_BYTES = DEFAULT_LIMITS.max_file_bytes
#: any other file (only hashed for manifest.json, never loaded)
MAX_OTHER_BYTES = 64 * MiB
#: all files together
MAX_TOTAL_BYTES = 512 * MiB


@dataclass(frozen=True)
class FolderFile:
    """A regular file of the folder: its size, sha256 and (for the files an export has)
    the bytes read."""

    name: str
    size: int
    sha256: str
    data: bytes | None


def limit_for(name: str, small: set[str], system: set[str]) -> int:
    """The size limit of a file called `name`."""
    if name in system:
        return MAX_SYSTEM_FILE_BYTES
    if name in small:
        return MAX_SMALL_FILE_BYTES
    if name.endswith(".fmu"):
        return MAX_FMU_BYTES
    return MAX_OTHER_BYTES


def read_folder(folder: Path, small: set[str], system: set[str]) -> dict[str, FolderFile]:
    """Every regular file of `folder` by name (see the module docstring): the bytes kept of
    `small` and `system` files and of every .fmu, only the hash of the others."""
    entries = _entries(folder)
    out: dict[str, FolderFile] = {}
    total = 0
    for entry in entries:
        path = folder / entry.name
        try:
            st = entry.stat(follow_symlinks=False)
        except OSError as exc:
            raise UsageError(f"{one_line(path)}: cannot be read ({exc.strerror})") from None
        if stat.S_ISDIR(st.st_mode):
            continue
        if not stat.S_ISREG(st.st_mode):
            raise UsageError(
                f"{one_line(path)}: is {_kind(st.st_mode)}: an export folder holds regular "
                "files only"
            )
        limit = limit_for(entry.name, small, system)
        keep = entry.name in small or entry.name in system or entry.name.endswith(".fmu")
        total += st.st_size
        _check_size(path, st.st_size, limit, total)
        file = _read(path, limit, keep)
        total += file.size - st.st_size
        _check_size(path, file.size, limit, total)
        out[entry.name] = file
    return out


def _entries(folder: Path) -> list[os.DirEntry]:
    """The folder's entries, at most MAX_ENTRIES, sorted by name."""
    found: list[os.DirEntry] = []
    try:
        with os.scandir(folder) as it:
            for entry in it:
                found.append(entry)
                if len(found) > MAX_ENTRIES:
                    raise UsageError(
                        f"{one_line(folder)}: more than {MAX_ENTRIES} entries: not an export "
                        "folder (an export writes at most 8 files)"
                    )
    except OSError as exc:
        raise UsageError(f"{one_line(folder)}: cannot be listed ({exc.strerror})") from None
    return sorted(found, key=lambda e: e.name)


def _kind(mode: int) -> str:
    if stat.S_ISLNK(mode):
        return "a symlink"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _check_size(path: Path, size: int, limit: int, total: int) -> None:
    if size > limit:
        raise UsageError(
            f"{one_line(path)}: {format_size(size)}, more than the {format_size(limit)} a file "
            "of this kind may have in an export folder"
        )
    if total > MAX_TOTAL_BYTES:
        raise UsageError(
            f"{one_line(path)}: the folder's files pass {format_size(MAX_TOTAL_BYTES)} in all: "
            "not an export folder"
        )


def _read(path: Path, limit: int, keep: bool) -> FolderFile:
    """The file's size and sha256 (and bytes if `keep`), through one descriptor that does not
    follow a link and does not block (a file swapped for a FIFO after the listing)."""
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise UsageError(f"{one_line(path)}: cannot be read ({exc.strerror})") from None
    digest, chunks, size = hashlib.sha256(), [], 0
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise UsageError(f"{one_line(path)}: not a regular file")
        while size <= limit and (chunk := os.read(fd, 1 << 20)):
            digest.update(chunk)
            size += len(chunk)
            if keep:
                chunks.append(chunk)
    except OSError as exc:
        raise UsageError(f"{one_line(path)}: cannot be read ({exc.strerror})") from None
    finally:
        os.close(fd)
    name = path.name
    return FolderFile(name, size, digest.hexdigest(), b"".join(chunks) if keep else None)
