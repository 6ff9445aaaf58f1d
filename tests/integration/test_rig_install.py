"""The rig PC's install: `pip install mtaps` without the [sim] extra runs `mtaps gateway` and
`mtaps keygen`, and has no Exudyn, pandas or matplotlib.

Three checks, from cheapest to closest to a real install:

- in this interpreter with the simulation modules blocked (a None entry in sys.modules makes
  their import fail): `mtaps gateway --help` works and imports none of them, a simulation
  command says "install mtaps[sim]" in one line and exits 2;
- a fresh venv (not --system-site-packages) that sees only the distributions the base
  `dependencies` of pyproject.toml pull in (their closure, linked from this environment's
  site-packages, so no network) and the repository: `mtaps gateway --help`, the gateway's
  runtime modules and a key pair work there, the simulation modules are not importable;
- `pip install` of the repository (no extra) into a fresh venv from the package registry, then
  the same (about 30 s with the network; MTAPS_RIG_PIP=0 skips it where there is none).
"""

from __future__ import annotations

import importlib.metadata
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tomllib
import venv
from pathlib import Path

import pytest

from orchestrator.cli import SIM_MODULES

REPO = Path(__file__).resolve().parents[2]
BLOCKED = ("exudyn", "pandas", "matplotlib")
#: what `mtaps gateway`, `mtaps keygen` and `mtaps build-fmus` import when they run
RIG_RUNTIME = (
    "fmus.build",
    "gateway.gateway_cli",
    "gateway.loop",
    "gateway.modbus",
    "gateway.record",
    "gateway.signing",
    "orchestrator.fmu",
    "orchestrator.fmu_archive",
)


def _pyproject() -> dict:
    return tomllib.loads((REPO / "pyproject.toml").read_text())


def _name(requirement: str) -> str:
    match = re.match(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)", requirement)
    assert match, requirement
    return re.sub(r"[-_.]+", "-", match.group(1)).lower()


def test_sim_modules_are_the_sim_extra():
    """orchestrator.cli.SIM_MODULES (by import name) is pyproject's [sim] extra."""
    sim = {_name(r) for r in _pyproject()["project"]["optional-dependencies"]["sim"]}
    assert {m.replace("_", "-") for m in SIM_MODULES} == sim
    base = {_name(r) for r in _pyproject()["project"]["dependencies"]}
    assert not base & {"exudyn", "pandas", "matplotlib"}


def _run(
    python: str, code: str, cwd: Path, env: dict | None = None, args: tuple = ()
) -> subprocess.CompletedProcess:
    return subprocess.run(
        [python, "-c", code, *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=300
    )


MTAPS = "import sys; from orchestrator.cli import main; sys.exit(main())"  # the console script


def test_gateway_help_with_the_simulation_modules_blocked(tmp_path):
    block = "; ".join(f"sys.modules[{m!r}] = None" for m in BLOCKED)
    code = f"""
import sys
{block}
from orchestrator.cli import main
try:
    rc = main(["gateway", "--help"])
except SystemExit as exc:
    rc = exc.code
assert rc == 0, rc
for name in {RIG_RUNTIME!r}:
    __import__(name)
heavy = sorted(m for m in sys.modules if m.split(".")[0] in {SIM_MODULES!r} and sys.modules[m])
assert not heavy, heavy
print("rc", main(["run", "scenario.toml", "--out", "out"]))
"""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = _run(sys.executable, code, tmp_path, env)
    assert proc.returncode == 0, proc.stderr
    assert "usage: mtaps gateway" in proc.stdout
    assert proc.stdout.strip().endswith("rc 2")
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "install mtaps[sim]" in lines[0], proc.stderr


def _closure(requirements: list[str]) -> list[importlib.metadata.Distribution]:
    """The installed distributions a list of requirements pulls in (extras' own requirements
    left out: the base install asks for none)."""
    seen: dict[str, importlib.metadata.Distribution] = {}
    todo = [_name(r) for r in requirements]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        try:
            dist = importlib.metadata.distribution(name)
        except importlib.metadata.PackageNotFoundError:
            continue  # a requirement whose marker is false here (e.g. Windows only)
        seen[name] = dist
        for req in dist.requires or []:
            if "extra ==" not in req.partition(";")[2]:
                todo.append(_name(req))
    return list(seen.values())


def _link_farm(dists: list[importlib.metadata.Distribution], farm: Path) -> None:
    """Symlinks to each distribution's top-level files (packages, modules, dist-info)."""
    farm.mkdir()
    site = Path(sysconfig.get_paths()["purelib"])
    for dist in dists:
        for file in dist.files or []:
            top = file.parts[0]
            if top in ("..", "__pycache__") or (farm / top).exists():
                continue
            source = Path(dist.locate_file(top))
            if source.exists() and source.parent == site:
                (farm / top).symlink_to(source)


def _rig_venv(tmp_path: Path) -> str:
    """A fresh venv that sees the base dependencies' closure and the repository only."""
    env_dir = tmp_path / "rig-venv"
    venv.EnvBuilder(with_pip=False, system_site_packages=False, symlinks=True).create(env_dir)
    python = env_dir / "bin" / "python"
    site = Path(
        _run(
            str(python), "import sysconfig; print(sysconfig.get_paths()['purelib'])", tmp_path
        ).stdout.strip()
    )
    farm = tmp_path / "rig-site"
    _link_farm(_closure(_pyproject()["project"]["dependencies"]), farm)
    (site / "rig.pth").write_text(f"{farm}\n{REPO}\n")
    return str(python)


def _check_rig_python(python: str, cwd: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    for name in BLOCKED:
        proc = _run(python, f"import {name}", cwd, env)
        assert proc.returncode != 0 and "ModuleNotFoundError" in proc.stderr, name
    proc = _run(python, MTAPS, cwd, env, ("gateway", "--help"))
    assert proc.returncode == 0, proc.stderr
    assert "usage: mtaps gateway" in proc.stdout
    imports = "; ".join(f"import {m}" for m in RIG_RUNTIME)
    code = f"""
import sys
{imports}
from gateway.signing import keygen
keygen({str(cwd / "keys")!r})
heavy = sorted(m for m in sys.modules if m.split(".")[0] in {SIM_MODULES!r})
assert not heavy, heavy
"""
    proc = _run(python, code, cwd, env)
    assert proc.returncode == 0, proc.stderr
    proc = _run(python, MTAPS, cwd, env, ("run", "scenario.toml", "--out", "out"))
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "install mtaps[sim]" in proc.stderr, proc.stderr


def test_rig_venv_with_only_the_base_dependencies(tmp_path):
    python = _rig_venv(tmp_path)
    _check_rig_python(python, tmp_path)


@pytest.mark.skipif(os.environ.get("MTAPS_RIG_PIP") == "0", reason="MTAPS_RIG_PIP=0")
def test_pip_install_of_the_rig_set(tmp_path):
    """The real thing: pip installs the repository (base dependencies only) into a new venv."""
    src = tmp_path / "src"  # a copy: the build writes mtaps.egg-info next to pyproject.toml
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(REPO / name, src / name)
    junk = shutil.ignore_patterns("__pycache__", "*.pyc")
    for package in {p.split(".")[0] for p in _pyproject()["tool"]["setuptools"]["packages"]}:
        shutil.copytree(REPO / package, src / package, ignore=junk)
    env_dir = tmp_path / "pip-venv"
    venv.EnvBuilder(with_pip=True, system_site_packages=False, symlinks=True).create(env_dir)
    python = str(env_dir / "bin" / "python")
    proc = subprocess.run(
        [python, "-m", "pip", "install", "--quiet", "--disable-pip-version-check", str(src)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=1800,
    )
    assert proc.returncode == 0, proc.stderr
    _check_rig_python(python, tmp_path)
