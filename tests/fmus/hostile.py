"""Builders of hostile FMUs, made the way an attacker with write access to the FMU folder
would: by editing the zip of a real, built FMU. Each function takes the real FMU and an output
folder and returns the path of the hostile copy; the real FMU is never changed.

The zips are written by our own small writer (`write_zip`), so that anything a zip can hold
can be expressed: absolute and `..` names, duplicates, symlink and FIFO members, precompressed
streams (a 2 GiB member in a 2 KB stream costs a few milliseconds to build) and directory
entries whose sizes lie about the data.

Used by tests/fmus/test_hostile_fmu.py and by the record and scenario tests.
"""

from __future__ import annotations

import functools
import re
import stat
import struct
import zipfile
import zlib
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

MiB = 1 << 20
PLATFORM_DIR = "binaries/linux64"
MD = "modelDescription.xml"


@dataclass(frozen=True)
class Entry:
    """One zip member as it will be written (sizes and CRC as the directory will claim)."""

    name: str
    data: bytes  # the stored bytes (raw deflate stream when method is ZIP_DEFLATED)
    size: int  # uncompressed size the headers claim
    crc: int
    method: int = zipfile.ZIP_DEFLATED
    mode: int = stat.S_IFREG | 0o644  # unix mode (high 16 bits of external_attr)


def entry(name: str, content: bytes, mode: int = stat.S_IFREG | 0o644) -> Entry:
    """An honest deflated member."""
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    return Entry(
        name, c.compress(content) + c.flush(), len(content), zlib.crc32(content), mode=mode
    )


@functools.lru_cache(maxsize=8)
def _zeros_crc(mib: int) -> int:
    z, crc = bytes(MiB), 0
    for _ in range(mib):
        crc = zlib.crc32(z, crc)
    return crc


def zeros_entry(name: str, mib: int) -> Entry:
    """An honest member of `mib` MiB of zeros, as a ~1 KB-per-MiB deflate stream built by
    repeating one fully flushed block (no need to compress gigabytes)."""
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    block = c.compress(bytes(MiB)) + c.flush(zlib.Z_FULL_FLUSH)
    final = zlib.compressobj(9, zlib.DEFLATED, -15).flush()
    return Entry(name, block * mib + final, mib * MiB, _zeros_crc(mib))


def read_members(fmu: Path) -> list[Entry]:
    """The members of a real FMU, as honest entries."""
    with zipfile.ZipFile(fmu) as zf:
        return [entry(i.filename, zf.read(i)) for i in zf.infolist()]


def write_zip(path: Path, entries: list[Entry]) -> Path:
    """A zip holding exactly `entries` (names, modes, sizes and CRCs as given)."""
    local, central = bytearray(), bytearray()
    for e in entries:
        name = e.name.encode("utf-8")
        flags = 0x800 if not e.name.isascii() else 0
        offset = len(local)
        local += struct.pack(
            "<4s5H3L2H",
            b"PK\x03\x04",
            20,
            flags,
            e.method,
            0,
            0x21,
            e.crc,
            len(e.data),
            e.size,
            len(name),
            0,
        )
        local += name + e.data
        central += struct.pack(
            "<4s6H3L5HLL",
            b"PK\x01\x02",
            (3 << 8) | 20,
            20,
            flags,
            e.method,
            0,
            0x21,
            e.crc,
            len(e.data),
            e.size,
            len(name),
            0,
            0,
            0,
            0,
            (e.mode << 16) | (0x10 if stat.S_ISDIR(e.mode) else 0),
            offset,
        )
        central += name
    end = struct.pack(
        "<4s4H2LH", b"PK\x05\x06", 0, 0, len(entries), len(entries), len(central), len(local), 0
    )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(bytes(local + central + end))
    return path


def _model_identifier(fmu: Path) -> str:
    with zipfile.ZipFile(fmu) as zf:
        md = zf.read(MD).decode()
    return re.search(r'<CoSimulation modelIdentifier="([^"]*)"', md).group(1)


def _edit_md(entries: list[Entry], edit: Callable[[str], str]) -> list[Entry]:
    out = []
    for e in entries:
        if e.name == MD:
            md = zlib.decompress(e.data, -15).decode()
            new = edit(md)
            assert new != md, "the edit changed nothing"
            e = entry(MD, new.encode())
        out.append(e)
    return out


def _out(out_dir: Path, fmu: Path, tag: str) -> Path:
    return Path(out_dir) / f"{fmu.stem}-{tag}.fmu"


# ---- the builders --------------------------------------------------------------------------


def escaping_identifier(fmu: Path, out_dir: Path, target: Path) -> Path:
    """modelIdentifier climbs out of binaries/<platform>/ to an absolute `target` (a path
    without the .so suffix): a naive loader dlopens `target`.so, outside the FMU. The real
    binary stays in the archive, so everything else about the FMU looks fine."""
    ident = "../" * 16 + str(Path(target)).lstrip("/")
    old = _model_identifier(fmu)
    entries = _edit_md(
        read_members(fmu),
        lambda md: md.replace(f'modelIdentifier="{old}"', f'modelIdentifier="{ident}"'),
    )
    return write_zip(_out(out_dir, fmu, "escaping-id"), entries)


def relative_escaping_identifier(fmu: Path, out_dir: Path, library: bytes | None = None) -> Path:
    """The issue's example: modelIdentifier `../../somewhere/evil`, with a library placed at
    somewhere/evil.so in the zip (`library`, else a copy of the real one): a loader that only
    checks that the file exists loads a library from outside binaries/<platform>/."""
    old = _model_identifier(fmu)
    entries = read_members(fmu)
    lib = next(e for e in entries if e.name == f"{PLATFORM_DIR}/{old}.so")
    entries = _edit_md(
        entries,
        lambda md: md.replace(f'modelIdentifier="{old}"', 'modelIdentifier="../../somewhere/evil"'),
    )
    if library is None:
        entries.append(replace(lib, name="somewhere/evil.so"))
    else:
        entries.append(entry("somewhere/evil.so", library))
    return write_zip(_out(out_dir, fmu, "relative-id"), entries)


def identifier_with_separator(fmu: Path, out_dir: Path) -> Path:
    """modelIdentifier `sub/evil` with its library present at binaries/<platform>/sub/evil.so."""
    old = _model_identifier(fmu)
    entries = read_members(fmu)
    lib = next(e for e in entries if e.name == f"{PLATFORM_DIR}/{old}.so")
    entries = _edit_md(
        entries, lambda md: md.replace(f'modelIdentifier="{old}"', 'modelIdentifier="sub/evil"')
    )
    entries.append(replace(lib, name=f"{PLATFORM_DIR}/sub/evil.so"))
    return write_zip(_out(out_dir, fmu, "separator-id"), entries)


def escaping_model_exchange(fmu: Path, out_dir: Path, ident: str = "../../x/evil") -> Path:
    """A ModelExchange interface added next to the (good) CoSimulation one, its
    modelIdentifier climbing out: a host that prefers Model Exchange would load it."""
    entries = _edit_md(
        read_members(fmu),
        lambda md: md.replace(
            "<CoSimulation ", f'<ModelExchange modelIdentifier="{ident}" />\n  <CoSimulation ', 1
        ),
    )
    return write_zip(_out(out_dir, fmu, "me-id"), entries)


def extra_member(fmu: Path, out_dir: Path, name: str, tag: str, content: bytes = b"evil\n") -> Path:
    """The real FMU plus one member called `name` (absolute, `..`, backslash, drive...)."""
    entries = [*read_members(fmu), entry(name, content)]
    return write_zip(_out(out_dir, fmu, tag), entries)


def absolute_member(fmu: Path, out_dir: Path, name: str = "/tmp/mtaps-evil.txt") -> Path:
    return extra_member(fmu, out_dir, name, "absolute")


def dotdot_member(fmu: Path, out_dir: Path, name: str = "resources/../../mtaps-evil.txt") -> Path:
    return extra_member(fmu, out_dir, name, "dotdot")


def symlink_member(
    fmu: Path,
    out_dir: Path,
    target: str = "/etc/passwd",
    name: str = "resources/link",
    tag: str = "symlink",
) -> Path:
    """A symlink member (unix mode S_IFLNK, the link target as its content), e.g. with
    name = the platform library so a naive extractor leaves a link to `target` in its place."""
    entries = [e for e in read_members(fmu) if e.name != name]
    entries.append(entry(name, target.encode(), mode=stat.S_IFLNK | 0o777))
    return write_zip(_out(out_dir, fmu, tag), entries)


def symlink_library(fmu: Path, out_dir: Path, target: Path) -> Path:
    """The platform library replaced by a symlink to `target` (a library outside the FMU)."""
    name = f"{PLATFORM_DIR}/{_model_identifier(fmu)}.so"
    return symlink_member(fmu, out_dir, str(target), name, "symlink-lib")


def fifo_member(fmu: Path, out_dir: Path, name: str = "resources/pipe") -> Path:
    """A member whose unix mode is a FIFO (not a regular file)."""
    entries = [*read_members(fmu), entry(name, b"", mode=stat.S_IFIFO | 0o644)]
    return write_zip(_out(out_dir, fmu, "fifo"), entries)


def duplicate_model_description(fmu: Path, out_dir: Path) -> Path:
    """Two modelDescription.xml members, the second naming another library: a reader that
    takes the first and a loader that takes the last disagree about what runs."""
    entries = read_members(fmu)
    md = next(e for e in entries if e.name == MD)
    old = _model_identifier(fmu)
    (evil,) = _edit_md(
        [md], lambda t: t.replace(f'modelIdentifier="{old}"', 'modelIdentifier="evil"')
    )
    return write_zip(_out(out_dir, fmu, "duplicate"), [*entries, evil])


def zip_bomb(fmu: Path, out_dir: Path, mib: int = 2048) -> Path:
    """A few-MB FMU whose one extra member is `mib` MiB (default 2 GiB) of zeros, honest
    sizes and CRC: a naive extractor writes all of it, per instance."""
    entries = [*read_members(fmu), zeros_entry("resources/bomb.bin", mib)]
    return write_zip(_out(out_dir, fmu, "bomb"), entries)


def big_member(fmu: Path, out_dir: Path, mib: int = 256) -> Path:
    """One 256 MiB member (zeros: cheap to build, ~260 KB in the zip)."""
    entries = [*read_members(fmu), zeros_entry("resources/big.bin", mib)]
    return write_zip(_out(out_dir, fmu, "big"), entries)


def many_small_bombs(fmu: Path, out_dir: Path, n: int = 60, mib: int = 1) -> Path:
    """Many members each just at the ratio floor (1 MiB of zeros, ~1 KB stored): no single
    member looks like a bomb, the archive as a whole does."""
    entries = [*read_members(fmu), *(zeros_entry(f"resources/z{k:04d}.bin", mib) for k in range(n))]
    return write_zip(_out(out_dir, fmu, "small-bombs"), entries)


def many_members(fmu: Path, out_dir: Path, n: int = 5000) -> Path:
    """`n` tiny extra members."""
    entries = [*read_members(fmu), *(entry(f"resources/f{k:05d}.txt", b"x") for k in range(n))]
    return write_zip(_out(out_dir, fmu, "many"), entries)


def lying_count(fmu: Path, out_dir: Path, n: int = 5000, claimed: int = 10) -> Path:
    """`n` extra members, the end record claiming only `claimed` entries in all (zipfile
    reads the whole directory whatever the count says)."""
    path = many_members(fmu, out_dir, n)
    data = bytearray(path.read_bytes())
    end = data.rfind(b"PK\x05\x06")
    struct.pack_into("<HH", data, end + 8, claimed, claimed)
    out = _out(out_dir, fmu, "lying-count")
    out.write_bytes(bytes(data))
    return out


def lying_size(fmu: Path, out_dir: Path, claimed: int = 1024, mib: int = 8) -> Path:
    """A member whose directory claims `claimed` bytes while its stream inflates to `mib`
    MiB (CRC of the full data): limits taken from the directory alone would let it through."""
    real = zeros_entry("resources/liar.bin", mib)
    entries = [*read_members(fmu), replace(real, size=claimed)]
    return write_zip(_out(out_dir, fmu, "lying"), entries)


def guid_mismatch(
    fmu: Path, out_dir: Path, guid: str = "{00000000-0000-0000-0000-000000000000}"
) -> Path:
    """modelDescription.xml with another GUID than the compiled binary: the archive is
    well-formed, fmi2Instantiate refuses it (the binary fails instantiate)."""
    entries = _edit_md(
        read_members(fmu), lambda md: re.sub(r'guid="[^"]*"', f'guid="{guid}"', md, count=1)
    )
    return write_zip(_out(out_dir, fmu, "guid"), entries)


def missing_binary(fmu: Path, out_dir: Path) -> Path:
    """The platform library removed."""
    entries = [e for e in read_members(fmu) if not e.name.startswith(f"{PLATFORM_DIR}/")]
    return write_zip(_out(out_dir, fmu, "no-binary"), entries)


def missing_model_description(fmu: Path, out_dir: Path) -> Path:
    entries = [e for e in read_members(fmu) if e.name != MD]
    return write_zip(_out(out_dir, fmu, "no-md"), entries)


def escaping_source_file(fmu: Path, out_dir: Path, name: str = "../../../etc/passwd") -> Path:
    """A <SourceFiles> entry naming a file outside the archive (a build from source would
    compile it)."""
    entries = _edit_md(
        read_members(fmu),
        lambda md: md.replace("<SourceFiles>", f'<SourceFiles>\n      <File name="{name}" />', 1),
    )
    return write_zip(_out(out_dir, fmu, "source"), entries)


def entity_model_description(fmu: Path, out_dir: Path) -> Path:
    """modelDescription.xml with a DTD declaring an external entity (XXE)."""

    def edit(md: str) -> str:
        head, sep, rest = md.partition("?>")
        dtd = '\n<!DOCTYPE fmiModelDescription [<!ENTITY x SYSTEM "file:///etc/passwd">]>'
        return head + sep + dtd + rest.replace('description="', 'description="&x; ', 1)

    entries = _edit_md(read_members(fmu), edit)
    return write_zip(_out(out_dir, fmu, "entity"), entries)


def marker_library_source(marker: Path) -> str:
    """C source of a shared library whose constructor writes `marker`: proof of loading."""
    return (
        "#include <stdio.h>\n"
        "__attribute__((constructor)) static void mark(void) {\n"
        f'    FILE *f = fopen("{marker}", "w");\n'
        '    if (f) { fputs("loaded\\n", f); fclose(f); }\n'
        "}\n"
    )
