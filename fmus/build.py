"""Build the mtaps FMUs from their C sources with fmpy.build.

For each model folder (one with a ``variables.toml``) and each FMI version (2.0 and 3.0, from
the same model.c and spec: the neutral core plus that version's layer): generate
modelDescription.xml (and for FMI 3.0 sources/buildDescription.xml) and ``model_vars.h`` from
the spec, stage the FMU layout with every source inside it (so any
importer can rebuild it), compile the platform binary through fmpy's CMake template with
warnings as errors and libm linked, and zip it reproducibly (sorted entries, fixed time
stamps: the same sources give the same bytes, which the rig gateway's sha256 check needs).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

from fmus.spec import (
    CORE_SOURCES,
    FMI_VERSIONS,
    VENDOR_DIR,
    FmuSpec,
    build_description_xml,
    compute_guid,
    load_spec,
    model_description_xml,
    vr_header,
)

FMUS_DIR = Path(__file__).resolve().parent
COMMON_DIR = FMUS_DIR / "common"

#: Warnings are errors; symbols are hidden unless FMI2_Export/FMI3_Export marks them (the API);
#: no fused multiply-adds (FMA targets such as aarch64 would otherwise round differently: the
#: same seed must give the same sea on any machine).
C_FLAGS = (
    "-O2 -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion -Werror "
    "-fvisibility=hidden -ffp-contract=off"
)


class BuildError(RuntimeError):
    """The FMU could not be built; the message says why and what to install."""


#: Where build_all puts the FMI 3.0 builds, below its output folder (same file names).
FMI3_SUBDIR = "fmi3"


@dataclass(frozen=True)
class BuiltFmu:
    name: str
    path: Path
    sha256: str
    guid: str  # the FMI 3.0 instantiationToken for a 3.0 build
    fmi_version: str = "2.0"


def model_dirs() -> list[Path]:
    """Every FMU source folder, in a stable order."""
    return sorted(p.parent for p in FMUS_DIR.glob("*/variables.toml"))


def check_toolchain() -> tuple[str, str]:
    """Return (cmake, C compiler) or raise BuildError saying what is missing."""
    cmake = shutil.which("cmake")
    if cmake is None:
        raise BuildError(
            "CMake not found on PATH: the FMUs are compiled with fmpy.build, which drives CMake. "
            "Install it (Debian: apt-get install cmake; or pip install cmake) and retry."
        )
    candidates = [os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc", "clang"]
    for cc in candidates:
        found = shutil.which(cc)
        if found:
            return cmake, found
    raise BuildError(
        f"no C compiler found (tried {', '.join(candidates)}): install one "
        "(Debian: apt-get install gcc) or point CC at it."
    )


def _source_files(model_dir: Path, fmi_version: str = "2.0") -> list[Path]:
    """The core, its header, the version's layer and headers, the model's own files and the
    C files of the vendored libraries its spec names ([model] vendor; their licences are
    staged by _copy_sources)."""
    common = [COMMON_DIR / name for name in CORE_SOURCES[fmi_version]] + [
        COMMON_DIR / "model_core.h"
    ]
    headers = sorted((COMMON_DIR / f"fmi{fmi_version[0]}").glob("*.h"))
    own = sorted([*model_dir.glob("*.c"), *model_dir.glob("*.h")])
    return common + headers + own + _vendor_files(load_spec(model_dir / "variables.toml"))


def _vendor_files(spec: FmuSpec) -> list[Path]:
    """The .c and .h files of each vendored library the spec names, in a stable order."""
    out: list[Path] = []
    for name in spec.vendor:
        folder = VENDOR_DIR / name
        out += sorted([*folder.glob("*.c"), *folder.glob("*.h")])
    return out


def expected_guid(model_dir: Path, fmi_version: str = "2.0") -> str:
    """The GUID (FMI 3.0: instantiation token) a build of ``model_dir`` would get now: an
    existing FMU with another one was built from other sources."""
    model_dir = Path(model_dir)
    spec_path = model_dir / "variables.toml"
    spec = load_spec(spec_path)
    extra = [spec.defaults_path] if spec.defaults_path is not None else []
    extra += [VENDOR_DIR / name / "LICENSE" for name in spec.vendor]
    return compute_guid(spec_path, _source_files(model_dir, fmi_version) + extra)


def _deterministic_zip(src_dir: Path, target: Path) -> None:
    tmp = target.with_suffix(".fmu.part")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for path in sorted(p for p in src_dir.rglob("*") if p.is_file()):
            info = zipfile.ZipInfo(
                path.relative_to(src_dir).as_posix(), date_time=(1980, 1, 1, 0, 0, 0)
            )
            info.external_attr = 0o644 << 16
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, path.read_bytes())
    tmp.replace(target)


def _run(cmd: list[str], what: str) -> None:
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"{what} failed ({' '.join(cmd)}):\n{proc.stdout}\n{proc.stderr}".strip())


def build_fmu(model_dir: Path, out_dir: Path, fmi_version: str = "2.0") -> BuiltFmu:
    """Build one FMU (FMI ``fmi_version``, 2.0 or 3.0) from ``model_dir`` into
    ``out_dir/<name>.fmu``."""
    cmake, cc = check_toolchain()
    model_dir = Path(model_dir)
    spec_path = model_dir / "variables.toml"
    spec = load_spec(spec_path)
    if fmi_version not in FMI_VERSIONS:
        raise BuildError(f"FMI version {fmi_version!r} not supported (one of {FMI_VERSIONS})")
    sources = _source_files(model_dir, fmi_version)
    # The deployed start values are part of the interface: they change the GUID and travel
    # inside the FMU with the sources; so do the vendored libraries' licences.
    extra = [spec.defaults_path] if spec.defaults_path is not None else []
    extra += [VENDOR_DIR / name / "LICENSE" for name in spec.vendor]
    guid = expected_guid(model_dir, fmi_version)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)

    with tempfile.TemporaryDirectory(prefix=f"mtaps-{spec.name}-") as tmp:
        unzip = Path(tmp) / "fmu"
        _copy_sources(unzip / "sources", sources, spec_path, extra)
        _write_generated(unzip, spec, guid, fmi_version)
        _compile(unzip, Path(tmp) / "cmake", spec.name, (cmake, cc))
        target = out_dir / f"{spec.name}.fmu"
        _deterministic_zip(unzip, target)

    sha = hashlib.sha256(target.read_bytes()).hexdigest()
    return BuiltFmu(
        name=spec.name, path=target.resolve(), sha256=sha, guid=guid, fmi_version=fmi_version
    )


def _copy_sources(src_dir: Path, sources: list[Path], spec_path: Path, extra: list[Path]) -> None:
    """Stage the FMU's sources/: the C files, the spec and its deployed start values."""
    src_dir.mkdir(parents=True)
    for src in sources:
        shutil.copy2(src, src_dir / src.name)
    shutil.copy2(spec_path, src_dir / "variables.toml")
    for path in extra:
        # a vendored library's LICENSE is staged as LICENSE.<library>
        name = f"LICENSE.{path.parent.name}" if path.name == "LICENSE" else path.name
        shutil.copy2(path, src_dir / name)


def _write_generated(unzip: Path, spec: FmuSpec, guid: str, fmi_version: str) -> None:
    """Write what the spec generates: model_vars.h, modelDescription.xml and, for FMI 3.0,
    sources/buildDescription.xml."""
    src_dir = unzip / "sources"
    (src_dir / "model_vars.h").write_text(vr_header(spec, guid))
    (unzip / "modelDescription.xml").write_text(model_description_xml(spec, guid, fmi_version))
    if fmi_version == "3.0":  # FMI 3.0 lists its sources here, not in modelDescription.xml
        (src_dir / "buildDescription.xml").write_text(build_description_xml(spec, fmi_version))


def _compile(unzip: Path, build_dir: Path, name: str, toolchain: tuple[str, str]) -> None:
    """Compile the staged FMU's binary into its binaries/ folder through fmpy's CMake
    template (C99, C_FLAGS, libm linked), with the (cmake, C compiler) `toolchain`."""
    from fmpy.build import create_cmake_settings  # fmpy's CMake template and cache writer

    cmake, cc = toolchain
    build_dir.mkdir()
    create_cmake_settings(
        unzip,
        build_dir,
        cmake_options={
            "CMAKE_C_COMPILER:FILEPATH": cc,
            "CMAKE_C_STANDARD:STRING": "99",
            "CMAKE_C_EXTENSIONS:BOOL": "OFF",
            "CMAKE_C_FLAGS:STRING": C_FLAGS,
            # fmpy's template does not link libm; without it sin/cos stay unresolved.
            "CMAKE_C_STANDARD_LIBRARIES:STRING": "-lm",
        },
    )
    import fmpy

    template = Path(fmpy.__file__).parent / "c-code"
    _run([cmake, "-S", str(template), "-B", str(build_dir)], f"CMake configure of {name}")
    _run(
        [cmake, "--build", str(build_dir), "--target", "install", "--config", "Release"],
        f"compiling {name}",
    )


def build_all(out_dir: Path) -> list[BuiltFmu]:
    """Build every FMU under fmus/: FMI 2.0 into ``out_dir``, FMI 3.0 into
    ``out_dir/fmi3`` (same file names). The 2.0 builds come first in the list."""
    out_dir = Path(out_dir)
    dirs = model_dirs()
    fmi2 = [build_fmu(d, out_dir) for d in dirs]
    return fmi2 + [build_fmu(d, out_dir / FMI3_SUBDIR, "3.0") for d in dirs]
