"""FmuArchive: the one way an FMU file is read (run, validate, gateway, rig-sim, bench).

The file is read once into memory; everything after that (the hash, the vetting, the model
description, the private copy, every extraction) comes from those bytes, so a file swapped on
disk after `open` cannot reach the loader. The zip is vetted before anything is written:
member names must be plain relative paths (no absolute names, drive letters, backslashes,
`.` or `..` components, duplicates), members must be regular files or folders (no symlinks,
devices, FIFOs), and the sizes stay within `ArchiveLimits` (member count, per-member and
total uncompressed size, compression ratio). Extraction writes only the vetted members with
our own code (never `zipfile.extractall`) and counts the bytes it actually writes, so a zip
directory that lies about sizes cannot beat the limits. The library that will be loaded is
`binaries/<platform>/<modelIdentifier><ext>`, where modelIdentifier must be a plain C
identifier and the library a regular member of the archive.

    with FmuArchive.open(path, name="controller") as arc:
        folder = arc.extract()          # a fresh private folder per instance
        lib = arc.library_path(folder)  # vetted: inside `folder`, a regular file
        ...
        arc.remove(folder)
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import os
import pickle
import re
import shutil
import stat
import struct
import tempfile
import threading
import weakref
import zipfile
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

MiB = 1 << 20

_IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_DRIVE = re.compile(r"^[A-Za-z]:")
_DTD = re.compile(r"<!\s*(DOCTYPE|ENTITY)", re.IGNORECASE)
_SAFE_FILE_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.+-]{0,100}$")
_CHUNK = 1 << 16
_MAX_CENTRAL_ENTRY = 46 + 1024  # central directory entry: fixed part and room for name/extra
_SUPPORTED_COMPRESSION = {
    zipfile.ZIP_STORED,
    zipfile.ZIP_DEFLATED,
    zipfile.ZIP_BZIP2,
    zipfile.ZIP_LZMA,
}
MODEL_DESCRIPTION = "modelDescription.xml"
Where = Callable[[str], str]  # cause -> the one-line message naming the FMU


class FmuError(RuntimeError):
    """An FMU that cannot be loaded or initialised (bad file, parameter, GUID...)."""


@dataclass(frozen=True)
class ArchiveLimits:
    """What an FMU archive may hold. Our FMUs (2026-12): files of 30-103 KB, 10-11 members,
    at most 0.92 MB uncompressed (MtapsPositioner), largest member 448 KB (its
    modelDescription.xml), worst member ratio 19.6 and overall ratio 9.1; a Python FMU of the
    crane was 236 KB and may grow to several MB. The defaults leave a wide margin over those
    and still refuse a 2 MB file expanding to 2 GiB or a 256 MiB member."""

    #: the FMU file itself (it is read into memory once)
    max_file_bytes: int = 64 * MiB
    #: entries in the zip directory (files and folders)
    max_members: int = 4096
    #: uncompressed size of one member
    max_member_bytes: int = 64 * MiB
    #: uncompressed size of all members together (written to disk on every extract)
    max_total_bytes: int = 128 * MiB
    #: uncompressed / compressed size of one member, checked once it exceeds ratio_floor_bytes
    max_member_ratio: float = 100.0
    #: total uncompressed size / file size, checked once the total exceeds ratio_floor_bytes
    max_total_ratio: float = 50.0
    #: below this many uncompressed bytes a ratio is not checked (tiny repetitive files)
    ratio_floor_bytes: int = 1 * MiB


DEFAULT_LIMITS = ArchiveLimits()


def one_line(text: object, limit: int = 400) -> str:
    """`text` on one line, control characters shown escaped, long text shortened."""
    s = str(text)
    s = "".join(ch if ch.isprintable() else repr(ch)[1:-1] for ch in s)
    return s if len(s) <= limit else s[: limit - 3] + "..."


def _member(name: str) -> str:
    return repr(one_line(name, 120))


def _fmt_bytes(n: float) -> str:
    if n >= MiB:
        return f"{n / MiB:.1f} MiB"
    if n >= 1024:
        return f"{n / 1024:.1f} KiB"
    return f"{int(n)} B"


def _path_problem(name: str) -> str | None:
    """Why `name` is not a plain relative path inside the archive, or None."""
    if not name:
        return "an empty name"
    if "\x00" in name:
        return "a NUL character"
    if "\\" in name:
        return "a backslash"
    if name.startswith("/"):
        return "an absolute name"
    if _DRIVE.match(name):
        return "a drive letter"
    parts = name.rstrip("/").split("/") if name != "/" else [""]
    if any(p == ".." for p in parts):
        return "a '..' component"
    if any(p in ("", ".") for p in parts):
        return "an empty or '.' component"
    if any(not p.isprintable() for p in parts):
        return "a control character"
    return None


def _platform() -> tuple[str, str, str]:
    """fmpy's platform folder (FMI 1/2), platform tuple (FMI 3) and library extension."""
    from fmpy import platform, platform_tuple, sharedLibraryExtension

    return platform, platform_tuple, sharedLibraryExtension


def _cleanup(root: str, pid: int) -> None:
    """Remove an archive's private folder, only in the process that made it (a forked
    worker collecting its inherited copy of the object must not delete the parent's)."""
    if os.getpid() == pid:
        shutil.rmtree(root, ignore_errors=True)


class FmuArchive:
    """A vetted FMU, read once. See the module docstring; build one with `FmuArchive.open`."""

    path: Path
    name: str
    sha256: str
    copy: Path
    model_description: Any
    limits: ArchiveLimits

    def __init__(self) -> None:  # use FmuArchive.open
        raise TypeError("use FmuArchive.open(path, name=...)")

    # ---- opening ------------------------------------------------------------------------

    @classmethod
    def open(
        cls, path: Path | str, name: str = "fmu", limits: ArchiveLimits = DEFAULT_LIMITS
    ) -> FmuArchive:
        """Read `path` once, vet it and keep a private copy; FmuError (one line) if refused."""
        path = Path(path)
        data = _read_once(path, name, limits)
        return cls._from_bytes(data, path, name, limits)

    @classmethod
    def _from_bytes(cls, data: bytes, path: Path, name: str, limits: ArchiveLimits) -> FmuArchive:
        self = object.__new__(cls)
        self.path = path
        self.name = name
        self.limits = limits
        self._data = data
        self.sha256 = hashlib.sha256(data).hexdigest()
        self._members, self._dirs = _vet_zip(data, self._where, limits)
        self.model_description = DESCRIPTIONS.get(data, self._where)
        self._library_member = _vet_model_description(
            self.model_description, set(self._members), self._where
        )
        self._materialise()
        return self

    def _materialise(self) -> None:
        """The private folder and the copy of the bytes in it."""
        self._closed = False
        self._extracted: set[str] = set()
        try:
            root = tempfile.mkdtemp(prefix="mtaps-fmu-")
        except OSError as exc:
            raise FmuError(self._where(f"cannot make a private folder: {exc}")) from exc
        os.chmod(root, 0o700)
        self._root = Path(root)
        self._finalizer = weakref.finalize(self, _cleanup, root, os.getpid())
        try:
            name = self.path.name
            self.copy = self._root / (name if _SAFE_FILE_NAME.match(name) else "model.fmu")
            fd = os.open(self.copy, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600)
            with os.fdopen(fd, "wb") as f:
                f.write(self._data)
        except OSError as exc:
            self._finalizer()
            raise FmuError(self._where(f"cannot write its private copy: {exc}")) from exc

    def reopen(self) -> FmuArchive:
        """A fresh archive (new private folder and copy) from the same bytes, already vetted
        (never the path again), e.g. to set a component up again after close()."""
        new = object.__new__(type(self))
        for key in ("path", "name", "limits", "_data", "sha256", "_members", "_dirs"):
            setattr(new, key, getattr(self, key))
        new.model_description = self.model_description
        new._library_member = self._library_member
        new._materialise()
        return new

    # ---- using ----------------------------------------------------------------------------

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def model_identifier(self) -> str:
        """The Co-Simulation modelIdentifier (else the Model Exchange one)."""
        md = self.model_description
        return (md.coSimulation or md.modelExchange).modelIdentifier

    @property
    def members(self) -> list[str]:
        """The vetted file members (folders left out), in archive order."""
        return list(self._members)

    def read(self, member: str) -> bytes:
        """One vetted member's bytes (within the limits), from memory."""
        if member not in self._members:
            raise FmuError(self._where(f"no member {_member(member)}"))
        with zipfile.ZipFile(io.BytesIO(self._data)) as zf:
            out = io.BytesIO()
            _copy_member(zf, zf.getinfo(member), out, self.limits, [0], self._where)
            return out.getvalue()

    def extract(self) -> Path:
        """A fresh private folder (0700) holding the vetted members; remove it with remove()."""
        if self._closed:
            raise FmuError(self._where("the archive was closed"))
        try:
            folder = Path(tempfile.mkdtemp(prefix="x-", dir=self._root))
        except OSError as exc:
            raise FmuError(self._where(f"cannot make an extraction folder: {exc}")) from exc
        self._extracted.add(str(folder))
        try:
            _extract_into(self._data, folder, self._members, self._dirs, self.limits, self._where)
            self.library_path(folder)  # vetted again on disk
        except BaseException:
            self.remove(folder)
            raise
        return folder

    def library_path(self, folder: Path) -> Path:
        """The platform library inside an extracted `folder`, checked to be a regular file
        inside it (not a symlink, not resolving elsewhere)."""
        folder = Path(folder)
        lib = folder / self._library_member
        real_folder = folder.resolve()
        try:
            inside = lib.resolve().is_relative_to(real_folder)
        except OSError:
            inside = False
        if not inside or lib.is_symlink() or not lib.is_file():
            raise FmuError(
                self._where(
                    f"library {_member(self._library_member)} is not a file inside {folder}"
                )
            )
        for parent in lib.relative_to(folder).parents:
            if (folder / parent).is_symlink():
                raise FmuError(self._where(f"library folder {_member(str(parent))} is a symlink"))
        return lib

    def remove(self, folder: Path) -> None:
        """Remove a folder made by extract() (anything else is left alone)."""
        key = str(folder)
        if key in self._extracted:
            self._extracted.discard(key)
            shutil.rmtree(key, ignore_errors=True)

    def close(self) -> None:
        """Remove the private copy and every extracted folder (also done at garbage
        collection and interpreter exit)."""
        self._closed = True
        self._extracted.clear()
        self._finalizer()

    def __enter__(self) -> FmuArchive:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __reduce__(self) -> Any:
        raise TypeError(
            "an FmuArchive is not sent to another process: pass its private copy (arc.copy) "
            "and open that there"
        )

    def __repr__(self) -> str:
        return f"FmuArchive({str(self.path)!r}, sha256={self.sha256[:12]}...)"

    def _where(self, cause: str) -> str:
        return _refused(self.name, self.path, cause)


# ---- reading and vetting ------------------------------------------------------------------


def _refused(name: str, path: Path, cause: str) -> str:
    return f"{name}: FMU {one_line(path)} refused: {one_line(cause, 600)}"


def _read_once(path: Path, name: str, limits: ArchiveLimits) -> bytes:
    """The file's bytes, read through one descriptor (no stat-then-open race)."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise FmuError(
            f"{name}: FMU file {one_line(path)} does not exist (run `mtaps build-fmus`)"
        ) from None
    except OSError as exc:
        raise FmuError(f"{name}: cannot read FMU file {one_line(path)}: {exc.strerror}") from exc
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise FmuError(_refused(name, path, "not a regular file"))
        if st.st_size > limits.max_file_bytes:
            raise FmuError(
                _refused(
                    name,
                    path,
                    f"the file is {_fmt_bytes(st.st_size)}, more than the "
                    f"{_fmt_bytes(limits.max_file_bytes)} allowed",
                )
            )
        chunks, n = [], 0
        while n <= limits.max_file_bytes and (chunk := os.read(fd, 1 << 20)):
            chunks.append(chunk)
            n += len(chunk)
        data = b"".join(chunks)
    except OSError as exc:
        raise FmuError(f"{name}: cannot read FMU file {one_line(path)}: {exc}") from exc
    finally:
        os.close(fd)
    if len(data) > limits.max_file_bytes:  # grew between fstat and read
        raise FmuError(
            _refused(name, path, f"the file is more than {_fmt_bytes(limits.max_file_bytes)}")
        )
    return data


def _directory_size(data: bytes) -> tuple[int, int] | None:
    """(entry count, central directory bytes) claimed by the end records, or None if there
    are none (zipfile then says what is wrong). Read before zipfile builds one object per
    entry, so that a directory of a million entries is refused without parsing it."""
    end = data.rfind(b"PK\x05\x06", max(0, len(data) - 22 - 0xFFFF))
    if end < 0 or end + 22 > len(data):
        return None
    count, cd_size = struct.unpack_from("<HL", data, end + 10)
    loc = end - 20
    if loc >= 0 and data[loc : loc + 4] == b"PK\x06\x07":  # zip64 end locator
        (off,) = struct.unpack_from("<Q", data, loc + 8)
        if off + 56 <= len(data) and data[off : off + 4] == b"PK\x06\x06":
            count, cd_size = struct.unpack_from("<QQ", data, off + 32)
    return count, cd_size


def _vet_zip(data: bytes, where: Where, limits: ArchiveLimits) -> tuple[list[str], list[str]]:
    """The file members and folder members of a zip whose directory passes every check."""
    _vet_claimed_size(data, where, limits)
    infos = _zip_members(data, where, limits)
    files, dirs, total = _vet_members(infos, where, limits)
    _vet_total_ratio(total, len(data), where, limits)
    _vet_nesting(files, dirs, where)
    if MODEL_DESCRIPTION not in files:
        raise FmuError(where("not a valid FMU (no modelDescription.xml)"))
    return files, dirs


def _vet_claimed_size(data: bytes, where: Where, limits: ArchiveLimits) -> None:
    """Refuse a zip whose end records claim more members than allowed, before zipfile parses
    its directory."""
    claimed = _directory_size(data)
    if claimed is not None:
        count, cd_size = claimed
        # zipfile reads entries until cd_size bytes are consumed (whatever the count says):
        # at least 46 bytes each, so cd_size bounds the number it would parse
        if count > limits.max_members:
            raise FmuError(where(f"{count} members, more than the {limits.max_members} allowed"))
        if cd_size > limits.max_members * _MAX_CENTRAL_ENTRY:
            raise FmuError(
                where(
                    f"a zip directory of {_fmt_bytes(cd_size)}, room for more than the "
                    f"{limits.max_members} members allowed"
                )
            )


def _zip_members(data: bytes, where: Where, limits: ArchiveLimits) -> list[zipfile.ZipInfo]:
    """The zip directory's entries (FmuError if it is no zip or has too many)."""
    try:
        zf = zipfile.ZipFile(io.BytesIO(data))
    except (zipfile.BadZipFile, zipfile.LargeZipFile, ValueError, OSError) as exc:
        raise FmuError(where(f"not a valid FMU (not a zip archive: {exc})")) from exc
    with zf:
        infos = zf.infolist()
    if len(infos) > limits.max_members:
        raise FmuError(where(f"{len(infos)} members, more than the {limits.max_members} allowed"))
    return infos


def _vet_members(
    infos: list[zipfile.ZipInfo], where: Where, limits: ArchiveLimits
) -> tuple[list[str], list[str], int]:
    """Every member's name, type and size checked in directory order: the file members, the
    folder members and the files' total uncompressed size."""
    files: list[str] = []
    dirs: list[str] = []
    seen: dict[str, str] = {}
    total = 0
    for info in infos:
        raw = info.orig_filename
        _vet_member_name(info, seen, where)
        is_dir = _vet_member_kind(info, where)
        if is_dir:
            if info.file_size:
                raise FmuError(where(f"folder member {_member(raw)} has content"))
            dirs.append(raw)
            continue
        _vet_member_size(info, where, limits)
        total += info.file_size
        if total > limits.max_total_bytes:
            raise FmuError(
                where(
                    f"members expand to more than the {_fmt_bytes(limits.max_total_bytes)} "
                    f"allowed in all (at {_member(raw)})"
                )
            )
        files.append(raw)
    return files, dirs, total


def _vet_member_name(info: zipfile.ZipInfo, seen: dict[str, str], where: Where) -> None:
    """A member's name is a plain relative path, seen once (case-insensitively); it is
    added to `seen`."""
    raw = info.orig_filename
    problem = _path_problem(raw)
    if problem is None and raw != info.filename:
        problem = "a name zipfile rewrites"
    if problem:
        raise FmuError(where(f"member {_member(raw)} has {problem}"))
    key = raw.rstrip("/").casefold()
    if key in seen:
        raise FmuError(where(f"member {_member(raw)} appears twice"))
    seen[key] = raw


def _vet_member_kind(info: zipfile.ZipInfo, where: Where) -> bool:
    """A member is a regular file or folder, as its name says, neither encrypted nor in an
    unsupported compression; whether it is a folder."""
    raw = info.orig_filename
    mode = info.external_attr >> 16
    kind = stat.S_IFMT(mode)
    is_dir = raw.endswith("/")
    if kind:  # unix attributes present (high 16 bits)
        if stat.S_ISLNK(mode):
            raise FmuError(where(f"member {_member(raw)} is a symlink"))
        if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
            raise FmuError(where(f"member {_member(raw)} is not a regular file"))
        if stat.S_ISDIR(mode) != is_dir:
            raise FmuError(where(f"member {_member(raw)}: name and file type disagree"))
    if info.flag_bits & 0x1:
        raise FmuError(where(f"member {_member(raw)} is encrypted"))
    if info.compress_type not in _SUPPORTED_COMPRESSION:
        raise FmuError(
            where(f"member {_member(raw)}: unsupported compression {info.compress_type}")
        )
    return is_dir


def _vet_member_size(info: zipfile.ZipInfo, where: Where, limits: ArchiveLimits) -> None:
    """A file member's uncompressed size and compression ratio are within the limits."""
    raw = info.orig_filename
    size = info.file_size
    if size > limits.max_member_bytes:
        raise FmuError(
            where(
                f"member {_member(raw)} expands to {_fmt_bytes(size)}, more than the "
                f"{_fmt_bytes(limits.max_member_bytes)} allowed per member"
            )
        )
    ratio = size / max(info.compress_size, 1)
    if size > limits.ratio_floor_bytes and ratio > limits.max_member_ratio:
        raise FmuError(
            where(
                f"member {_member(raw)} expands {ratio:.0f}x ({_fmt_bytes(size)}), more "
                f"than the {limits.max_member_ratio:g}x allowed"
            )
        )


def _vet_total_ratio(total: int, file_bytes: int, where: Where, limits: ArchiveLimits) -> None:
    """The archive as a whole expands no more than the ratio allowed."""
    ratio = total / max(file_bytes, 1)
    if total > limits.ratio_floor_bytes and ratio > limits.max_total_ratio:
        raise FmuError(
            where(
                f"the archive expands {ratio:.0f}x ({_fmt_bytes(file_bytes)} to "
                f"{_fmt_bytes(total)}), more than the {limits.max_total_ratio:g}x allowed"
            )
        )


def _vet_nesting(files: list[str], dirs: list[str], where: Where) -> None:
    """A file member may not also be a folder (a/b next to a file a)."""
    file_keys = {f.casefold() for f in files}
    for name in files + dirs:
        parts = name.rstrip("/").split("/")
        for k in range(1, len(parts)):
            prefix = "/".join(parts[:k]).casefold()
            if prefix in file_keys:
                raise FmuError(where(f"member {_member(name)} lies under a file member"))


class DescriptionCache:
    """Parsed model descriptions by archive SHA-256, so the same FMU bytes are parsed once per
    process (a scenario load opens two FMUs and FMPy's parse was 73 % of it; sweeps, validate
    and the test suite load the same files again and again).

    - The key is the digest of the whole archive, so any changed byte is a new parse, and the
      DTD and UTF-8 checks ran on exactly the bytes the entry stands for.
    - Only a description that parsed and passed those checks is stored; a refused archive is
      parsed (and refused) again on every open.
    - The entry is a pickle of FMPy's ModelDescription, and every get() returns a fresh
      unpickled copy: a caller that edits its description cannot change what the next open
      sees. The pickle is made here, in memory, from our own parse; it is never read from disk.
    - A description pickle cannot copy is returned uncached (none of ours; a guard so that
      an odd FMPy object can never turn an accepted FMU into a crash).
    - At most `max_entries` descriptions are kept (least recently used goes first)."""

    def __init__(self, max_entries: int = 16) -> None:
        self.max_entries = max_entries
        self._entries: OrderedDict[str, bytes] = OrderedDict()
        self._lock = threading.Lock()
        self.parses = 0  # descriptions parsed and accepted (the misses), for tests and benches

    def get(self, data: bytes, where: Where) -> Any:
        """The description of the archive `data` (the key is its digest, computed here so that
        no caller can pair a digest with other bytes)."""
        sha256 = hashlib.sha256(data).hexdigest()
        with self._lock:
            blob = self._entries.get(sha256)
            if blob is not None:
                self._entries.move_to_end(sha256)
        if blob is None:
            md = _read_model_description(data, where)  # FmuError for a refused one
            with self._lock:
                self.parses += 1
            try:
                blob = pickle.dumps(md, protocol=pickle.HIGHEST_PROTOCOL)
            except (pickle.PicklingError, TypeError, AttributeError, RecursionError):
                return md  # a description FMPy parsed but pickle cannot copy: used uncached
            with self._lock:
                self._entries[sha256] = blob
                self._entries.move_to_end(sha256)
                while len(self._entries) > self.max_entries:
                    self._entries.popitem(last=False)
            return md  # this parse is nobody else's: the stored pickle is the shared one
        return pickle.loads(blob)  # our own in-memory pickle (see the docstring)

    def __len__(self) -> int:
        return len(self._entries)

    def __contains__(self, sha256: object) -> bool:
        return sha256 in self._entries

    def clear(self) -> None:
        with self._lock:
            self._entries.clear()


#: the process's description cache (FmuArchive.open uses it)
DESCRIPTIONS = DescriptionCache()


def _read_model_description(data: bytes, where: Where) -> Any:
    """fmpy's ModelDescription, parsed from the in-memory bytes (no DTD, UTF-8)."""
    from fmpy import read_model_description

    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        xml = zf.read(MODEL_DESCRIPTION)  # within the limits (vetted above)
    try:
        text = xml.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise FmuError(where(f"modelDescription.xml is not UTF-8 ({exc.reason})")) from exc
    if _DTD.search(text):
        raise FmuError(where("modelDescription.xml has a DTD or entity declaration"))
    try:
        return read_model_description(io.BytesIO(data))
    except Exception as exc:  # fmpy and lxml raise several kinds for a broken description
        raise FmuError(where(f"not a valid FMU (modelDescription.xml: {exc})")) from exc


def _vet_model_description(md: Any, members: set[str], where: Where) -> str:
    """The library member to load; every path taken from the description is checked."""
    interfaces = [
        (k, i)
        for k, i in (("CoSimulation", md.coSimulation), ("ModelExchange", md.modelExchange))
        if i is not None
    ]
    if not interfaces:
        raise FmuError(where("no CoSimulation or ModelExchange interface"))
    platform, platform_tuple, ext = _platform()
    folder = platform_tuple if str(md.fmiVersion).startswith("3") else platform
    library = None
    for kind, interface in interfaces:
        ident = interface.modelIdentifier
        if not isinstance(ident, str) or not _IDENTIFIER.match(ident):
            raise FmuError(
                where(f"{kind} modelIdentifier {_member(str(ident))} is not a plain identifier")
            )
        member = f"binaries/{folder}/{ident}{ext}"
        if member not in members:
            raise FmuError(where(f"no binary for this platform ({member} is missing)"))
        if library is None:
            library = member
    for config in md.buildConfigurations or ():
        for file_set in config.sourceFileSets:
            for entry in [*file_set.sourceFiles, *file_set.includeDirectories]:
                problem = _path_problem(entry or "")
                if problem:
                    raise FmuError(where(f"source file {_member(str(entry))} has {problem}"))
    return library


# ---- extraction ---------------------------------------------------------------------------


def _copy_member(
    zf: zipfile.ZipFile,
    info: zipfile.ZipInfo,
    out: Any,
    limits: ArchiveLimits,
    total: list[int],
    where: Where,
) -> None:
    """Decompress one member into `out`, counting the bytes actually produced: never more
    than the directory declared, the per-member limit or (with `total`, the bytes of this
    extraction so far) the total limit."""
    written = 0
    cap = min(info.file_size, limits.max_member_bytes)
    what = f"member {_member(info.filename)}"
    try:
        src = zf.open(info)
    except Exception as exc:  # BadZipFile (bad local header), NotImplementedError ...
        raise FmuError(where(f"{what} is corrupt ({one_line(exc)})")) from exc
    with src:
        while True:
            try:
                chunk = src.read(_CHUNK)
            except Exception as exc:  # BadZipFile (CRC), zlib.error, EOFError, LZMAError ...
                raise FmuError(where(f"{what} is corrupt ({one_line(exc)})")) from exc
            if not chunk:
                break
            written += len(chunk)
            total[0] += len(chunk)
            if written > cap:
                raise FmuError(where(f"{what} expands beyond its declared size"))
            if total[0] > limits.max_total_bytes:
                raise FmuError(
                    where(
                        f"members expand to more than the {_fmt_bytes(limits.max_total_bytes)} "
                        "allowed in all"
                    )
                )
            try:
                out.write(chunk)
            except OSError as exc:  # e.g. no space left on the temp file system
                raise FmuError(where(f"cannot write {what}: {exc.strerror or exc}")) from exc
    if written != info.file_size:
        raise FmuError(where(f"{what} is shorter than its declared size"))


def _extract_into(
    data: bytes,
    folder: Path,
    files: list[str],
    dirs: list[str],
    limits: ArchiveLimits,
    where: Where,
) -> None:
    """Write the vetted members under `folder` (new files only, never through a link)."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW
    total = [0]
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        for d in dirs:
            _make_dirs(folder, d.rstrip("/"), where)
        for name in files:
            parent, _, _ = name.rpartition("/")
            if parent:
                _make_dirs(folder, parent, where)
            mode = 0o700 if name.startswith("binaries/") else 0o600
            try:
                fd = os.open(folder / name, flags, mode)
            except OSError as exc:
                raise FmuError(where(f"cannot write member {_member(name)}: {exc}")) from exc
            try:
                with os.fdopen(fd, "wb") as out:
                    _copy_member(zf, zf.getinfo(name), out, limits, total, where)
            except OSError as exc:  # the flush at close: e.g. no space left
                raise FmuError(where(f"cannot write member {_member(name)}: {exc}")) from exc


def _make_dirs(folder: Path, rel: str, where: Where) -> None:
    """Create folder/rel one component at a time, refusing to pass through a symlink."""
    here = folder
    for part in rel.split("/"):
        here = here / part
        with contextlib.suppress(FileExistsError):
            os.mkdir(here, 0o700)
        if here.is_symlink() or not here.is_dir():
            raise FmuError(where(f"extraction: {here} is not a plain folder"))
