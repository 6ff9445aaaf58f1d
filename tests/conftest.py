"""Shared fixtures: the built FMUs and a small name-based FMPy handle for tests."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator, Mapping
from ctypes import byref
from pathlib import Path

import pytest
from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.logging import addLoggerProxy
from hypothesis import settings

from fmus.build import build_all

REPO = Path(__file__).resolve().parents[1]

# Property tests judge deterministically (docs/testing.md): the same examples on every run and
# machine, none replayed from a local database, so CI and a developer see one verdict.
# MTAPS_HYPOTHESIS=explore draws fresh random examples for a search by hand.
settings.register_profile("mtaps", derandomize=True, database=None)
settings.register_profile("explore", derandomize=False)
settings.load_profile("explore" if os.environ.get("MTAPS_HYPOTHESIS") == "explore" else "mtaps")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Under `bench/mutation.py` only: run the tests fastest first, by the durations mutmut
    recorded (MTAPS_MUTATION_STATS names its stats file). mutmut passes a mutant's tests in
    set order with -x, which varies from run to run; this order is reproducible and changes
    no verdict (measured: no speed-up of the scenario group, whose tests all take ~50 ms)."""
    stats = os.environ.get("MTAPS_MUTATION_STATS")
    if not stats or not Path(stats).is_file():
        return
    try:
        durations = json.loads(Path(stats).read_text()).get("duration_by_test", {})
    except (OSError, ValueError):
        return
    items.sort(key=lambda item: durations.get(item.nodeid, 0.0))


def run_mtaps(
    *args: object, timeout: float = 600, tmpdir: Path | None = None
) -> subprocess.CompletedProcess:
    """The `mtaps` CLI in a fresh interpreter, from the repository root (a hang fails at the
    timeout). `tmpdir`: its TMPDIR, made if needed and asserted empty after the run (nothing
    left behind)."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    if tmpdir is not None:
        tmpdir.mkdir(exist_ok=True)
        env["TMPDIR"] = str(tmpdir)
    proc = subprocess.run(
        [sys.executable, "-m", "orchestrator.cli", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=REPO,
        env=env,
        timeout=timeout,
    )
    if tmpdir is not None:
        assert list(tmpdir.iterdir()) == [], "left in TMPDIR"
    return proc


#: what `mtaps build-fmus` writes: the C FMUs (FMI 2.0, and FMI 3.0 in fmi3/) and Crane.fmu
C_FMUS = ("MtapsController", "MtapsMpc", "MtapsPositioner", "ShipMotion")
BUILT_FMUS = (
    *(f"{n}.fmu" for n in C_FMUS),
    *(f"fmi3/{n}.fmu" for n in C_FMUS),
    "Crane.fmu",
)


def _current(path: Path) -> bool:
    """Every FMU is there and the C ones were built from the current sources (their GUID)."""
    from fmus.build import expected_guid, model_dirs

    if not all((path / name).is_file() for name in BUILT_FMUS):
        return False
    if os.environ.get("MTAPS_FMU_DIR_UNCHECKED") == "1":
        return True  # deliberately altered builds: the C mutation runner (bench/c_mutants.py)
    for model_dir in model_dirs():
        for version, sub in (("2.0", path), ("3.0", path / "fmi3")):
            md = read_model_description(str(sub / f"{_spec_name(model_dir)}.fmu"))
            if md.guid != expected_guid(model_dir, version):
                return False
    return True


def _spec_name(model_dir: Path) -> str:
    from fmus.spec import load_spec

    return load_spec(model_dir / "variables.toml").name


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """FMUs built from the current sources (reuses `make`'s build when it is up to date)."""
    prebuilt = os.environ.get("MTAPS_FMU_DIR")
    if prebuilt:
        path = (REPO / prebuilt).resolve() if not Path(prebuilt).is_absolute() else Path(prebuilt)
        if _current(path):
            return path
    from fmus.crane.build import build_crane_fmu

    out = tmp_path_factory.mktemp("fmus")
    build_all(out)
    build_crane_fmu(out)
    return out


@pytest.fixture(scope="session")
def fmu3_dir(fmu_dir: Path) -> Path:
    """The FMI 3.0 builds that build_all writes beside the FMI 2.0 ones."""
    return fmu_dir / "fmi3"


@pytest.fixture(scope="session")
def crane_fmu(fmu_dir: Path) -> Path:
    return fmu_dir / "Crane.fmu"


@pytest.fixture(scope="session")
def controller_fmu(fmu_dir: Path) -> Path:
    return fmu_dir / "MtapsController.fmu"


@pytest.fixture(scope="session")
def ship_fmu(fmu_dir: Path) -> Path:
    return fmu_dir / "ShipMotion.fmu"


class Fmu:
    """An FMU2Slave addressed by variable name, with its log messages captured."""

    def __init__(self, path: Path, instance: str = "test", guid: str | None = None) -> None:
        self.md = read_model_description(str(path))
        self.unzip = extract(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.log: list[tuple[int, str]] = []
        self.closed = False
        self.slave = FMU2Slave(
            guid=guid or self.md.guid,
            unzipDirectory=self.unzip,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=instance,
        )
        if not hasattr(self.slave, "component"):
            self.slave.component = None
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._logger)
        self.allocations = 0
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(self._allocate)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(self._callbacks))  # formats the printf-style message

    def _allocate(self, n, size):
        self.allocations += 1
        return calloc(n, size)

    def _logger(self, env, name, status, category, message) -> None:
        self.log.append((status, message.decode()))

    def instantiate(self) -> Fmu:
        self.slave.instantiate(callbacks=self._callbacks)
        return self

    def initialize(self, params: Mapping[str, float] | None = None, t0: float = 0.0) -> Fmu:
        self.instantiate()
        self.slave.setupExperiment(startTime=t0)
        if params:
            self.set(**params)
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()
        return self

    def set(self, **values: float) -> None:
        reals = [(self.vr[k], float(v)) for k, v in values.items() if self.types[k] == "Real"]
        ints = [(self.vr[k], int(v)) for k, v in values.items() if self.types[k] == "Integer"]
        if reals:
            self.slave.setReal([r for r, _ in reals], [v for _, v in reals])
        if ints:
            self.slave.setInteger([r for r, _ in ints], [v for _, v in ints])

    def get(self, *names: str) -> list[float]:
        out = []
        for n in names:
            if self.types[n] == "Integer":
                out.append(self.slave.getInteger([self.vr[n]])[0])
            else:
                out.append(self.slave.getReal([self.vr[n]])[0])
        return out

    def messages(self) -> str:
        return "\n".join(m for _, m in self.log)

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        self.slave.freeInstance()  # also frees the library; NULL components are ignored
        shutil.rmtree(self.unzip, ignore_errors=True)


@pytest.fixture
def open_fmu() -> Iterator:
    """Factory: open_fmu(path, instance=...) -> Fmu; every handle is freed after the test."""
    handles: list[Fmu] = []

    def factory(path: Path, instance: str = "test", guid: str | None = None) -> Fmu:
        h = Fmu(path, instance, guid)
        handles.append(h)
        return h

    yield factory
    for h in handles:
        h.close()
