"""A native C host (tests/native_host/host.c, no Python in the process) runs our FMUs.

(1) ShipMotion -> MtapsController in the C host agrees with our Master stepping the same pair,
and the host process loads no libpython. (2) The exported system of a short scenario
(ShipMotion + Crane.fmu + MtapsController) runs in the C host with libpython preloaded and the
packages on PYTHONPATH, and its angles agree with `mtaps run` of the same scenario; without
them it stops cleanly. (3) An FMU that fails (fmi2ExitInitializationMode, a bad Crane.fmu
configuration) gives a clean non-zero exit naming the FMU and the function, never a signal.
"""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from orchestrator.fmu import FmuComponent
from orchestrator.master import Connection, Master
from tests.fmus.pair import CTRL_PARAMS, LINKS, N_STEPS, SHIP_PARAMS, STEP
from tests.native_host.harness import (
    bare_env,
    compile_host,
    python_host_env,
    read_csv,
    run_host,
    write_osp,
)

CTRL_F_S_4 = 30.0  # MtapsController's default pretension of tagline 4, N


@pytest.fixture(scope="module")
def host(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return compile_host(tmp_path_factory.mktemp("native_host"))


def pair_osp(path: Path, ship_fmu: Path, controller_fmu: Path, ctrl_params: dict) -> Path:
    return write_osp(
        path,
        [("ship", ship_fmu, SHIP_PARAMS), ("controller", controller_fmu, ctrl_params)],
        [(f"ship.{out}", f"controller.{inp}") for out, inp in LINKS],
        STEP,
    )


class Rows:
    """Observer: every signal after set-up and after each step."""

    def __init__(self) -> None:
        self.rows: list[dict[str, float]] = []

    def observe(self, k: int, t: float, signals: dict[str, float]) -> None:
        self.rows.append(dict(signals))


def run_master_pair(ship_fmu: Path, controller_fmu: Path) -> list[dict[str, float]]:
    rows = Rows()
    ship = FmuComponent(ship_fmu, "ship")
    ctrl = FmuComponent(controller_fmu, "controller")
    conns = [Connection(f"ship.{out}", f"controller.{inp}") for out, inp in LINKS]
    master = Master([ship, ctrl], conns, STEP, observers=[rows])
    try:
        master.initialize({"ship": SHIP_PARAMS, "controller": CTRL_PARAMS})
        master.run(N_STEPS)
    finally:
        master.terminate()
    return rows.rows


def test_pair_agrees_with_master_and_loads_no_python(host, ship_fmu, controller_fmu, tmp_path):
    osp = pair_osp(tmp_path / "OspSystemStructure.xml", ship_fmu, controller_fmu, CTRL_PARAMS)
    # LD_DEBUG=files: the dynamic loader names every library the process loads, dlopen too.
    env = {**bare_env(), "LD_DEBUG": "files"}
    run = run_host(host, osp, tmp_path / "run", N_STEPS, env=env)
    assert run.proc.returncode == 0, run.proc.stderr[-3000:]
    loaded = run.proc.stderr
    assert "ShipMotion.so" in loaded and "MtapsController.so" in loaded  # the check has teeth
    assert "libpython" not in loaded
    ldd = subprocess.run(["ldd", str(host)], capture_output=True, text=True, check=True)
    assert "libc.so" in ldd.stdout and "libpython" not in ldd.stdout

    rows = run_master_pair(ship_fmu, controller_fmu)
    cols = run.columns
    assert len(rows) == N_STEPS + 1 == len(cols["time"])
    # t_k on libcosim's clock, the Master's too: whole nanoseconds, (k * h_ns) / 1e9
    step_ns = round(STEP * 1e9)
    assert np.array_equal(cols["time"], np.arange(N_STEPS + 1) * step_ns / 1e9)
    compared = [c for c in cols if c != "time"]
    assert {"ship.roll", "controller.tension_cmd_1", "controller.fault"} <= set(compared)
    # After every step the host and the Master agree bit for bit (both Jacobi, same lag, the
    # same clock).
    worst = max(abs(cols[c][k] - rows[k][c]) for c in compared for k in range(1, N_STEPS + 1))
    assert worst == 0.0, worst
    # After initialisation they differ by design where an output feeds through from an input:
    # the host sets the connected inputs in initialisation mode (libcosim's passes), the
    # Master applies them at the first step. So the host's controller already answers the
    # ship's t0 outputs, which its first step (inputs at t0, Jacobi) answers again.
    assert all(abs(cols[c][0] - rows[0][c]) <= 1e-12 for c in compared if c.startswith("ship."))
    cmd = [c for c in compared if c.startswith("controller.")]
    assert all(abs(cols[c][0] - cols[c][1]) <= 1e-12 for c in cmd)
    assert rows[0]["controller.tension_cmd_4"] == CTRL_F_S_4  # the Master: inputs at start
    assert abs(cols["controller.tension_cmd_4"][0] - CTRL_F_S_4) > 1.0
    # The controller reacted to the ship (not stuck at its pretensions).
    assert len(np.unique(np.round(cols["controller.tension_cmd_4"], 9))) > 50


def test_failing_exit_initialization_is_a_clean_error(host, ship_fmu, controller_fmu, tmp_path):
    # delta_1 >= F_s_1: each value is in range (fmi2SetReal accepts it), the pair is refused
    # by fmi2ExitInitializationMode.
    bad = {**CTRL_PARAMS, "F_s_1": 30.0, "delta_1": 40.0}
    osp = pair_osp(tmp_path / "OspSystemStructure.xml", ship_fmu, controller_fmu, bad)
    run = run_host(host, osp, tmp_path / "run", N_STEPS)
    assert run.proc.returncode == 1, (run.proc.returncode, run.proc.stderr)  # not a signal
    err = run.proc.stderr
    assert "host: controller: fmi2ExitInitializationMode failed at t = 0 s (fmi2Error)" in err
    assert "delta_1 >= F_s_1" in err  # the FMU's own log line, through the logger callback
    assert len(run.columns["time"]) == 0  # header only: no step was taken


def test_bad_system_file_is_refused(host, tmp_path):
    bad = tmp_path / "system.txt"
    bad.write_text("mtaps-host-system 1\nstart 0.0\nstep 0.01\nsteps 3\nfmu a\n")
    proc = subprocess.run(
        [str(host), str(bad), str(tmp_path / "out.csv")], capture_output=True, text=True
    )
    assert proc.returncode == 2
    assert "system.txt:5: malformed line" in proc.stderr


# ---- Crane.fmu: the exported system of a short scenario --------------------------------------

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios/paper"
#: the hook (Table 4) and the ASPD (Table 5) case of the rig, with the tension law
CASES = ["table4_condition_1_with", "table5_condition_1_with"]
STOP = 3.0
ANGLES = ["theta1", "psi1", "theta2", "psi2"]


@pytest.fixture(scope="module")
def crane_dir(tmp_path_factory: pytest.TempPathFactory, fmu_dir: Path) -> Path:
    """A folder with Crane.fmu built from the current sources beside the two C FMUs."""
    pytest.importorskip("pythonfmu", reason="pythonfmu is not installed: Crane.fmu cannot be built")
    from fmus.crane.build import build_crane_fmu

    out = tmp_path_factory.mktemp("crane_fmus")
    build_crane_fmu(out)
    for name in ("ShipMotion.fmu", "MtapsController.fmu"):
        shutil.copyfile(fmu_dir / name, out / name)
    assert (out / "Crane.fmu").is_file()
    return out


def load(name: str, fmu_dir: Path):
    """The scenario `name`, `STOP` s long, with the FMUs of this test run."""
    from orchestrator.scenario.reader import load_scenario

    sc = load_scenario(SCENARIOS / f"{name}.toml", fmu_dir=fmu_dir)
    return dataclasses.replace(sc, stop=STOP)


def export_system(sc, crane_dir: Path, out_dir: Path) -> Path:
    """`mtaps export-osp` of the scenario into `out_dir`: its OspSystemStructure.xml."""
    from orchestrator.osp.export_osp import OSP_FILE, export_scenario

    export_scenario(sc, crane_dir, out_dir)
    return out_dir / OSP_FILE


@pytest.mark.parametrize("name", CASES)
def test_exported_system_agrees_with_mtaps_run(host, crane_dir, fmu_dir, name, tmp_path):
    from orchestrator.run import run_scenario

    scenario = load(name, fmu_dir)
    osp = export_system(scenario, crane_dir, tmp_path / "export")
    n = round(STOP / scenario.step)
    record = [f"crane.{a}" for a in ANGLES]
    # PATH without the venv: the interpreter comes from LD_PRELOAD and PYTHONHOME alone.
    env = {**python_host_env(), "PATH": "/usr/bin:/bin"}
    run = run_host(host, osp, tmp_path / "host", n, record=record, env=env)
    assert run.proc.returncode == 0, run.proc.stderr[-3000:]
    ref = run_scenario(scenario, tmp_path / "mtaps", progress=False)
    assert ref.error is None, ref.error
    series = read_csv(tmp_path / "mtaps" / "timeseries.csv")
    assert len(series["time"]) == n + 1 == len(run.columns["time"])
    worst = max(
        float(np.max(np.abs(np.degrees(run.columns[f"crane.{a}"] - series[f"crane.{a}"]))))
        for a in ANGLES
    )
    print(f"{name}: C host vs mtaps run over {STOP} s: worst angle difference {worst:.3g} deg")
    assert worst <= 1e-8, worst
    assert np.max(np.abs(run.columns["crane.theta1"])) > 1e-4  # the crane swung
    if scenario.suspension == "aspd":
        assert np.max(np.abs(run.columns["crane.theta2"])) > 1e-5  # and so did the beam


def test_crane_without_libpython_is_a_clean_error(host, crane_dir, fmu_dir, tmp_path):
    osp = export_system(load(CASES[0], fmu_dir), crane_dir, tmp_path / "export")
    run = run_host(host, osp, tmp_path / "host", 10, record=["crane.theta1"], env=bare_env())
    # Crane.fmu's own binary loads (a C layer with no Python symbols); it opens pythonfmu's
    # library at fmi2Instantiate, which fails with a log line saying what the host lacks.
    assert run.proc.returncode == 1, (run.proc.returncode, run.proc.stderr)
    err = run.proc.stderr
    assert "host: crane: fmi2Instantiate failed at t = 0 s" in err
    assert "[crane] fmi2Error" in err and "undefined symbol" in err and "LD_PRELOAD" in err
    assert len(run.columns["time"]) == 0


def test_bad_crane_configuration_is_fmi2error(host, crane_dir, tmp_path):
    osp = write_osp(
        tmp_path / "OspSystemStructure.xml",
        [
            ("ship", crane_dir / "ShipMotion.fmu", SHIP_PARAMS),
            ("crane", crane_dir / "Crane.fmu", {"config": 7}),
        ],
        [("ship.roll", "crane.roll"), ("ship.pitch", "crane.pitch")],
        STEP,
    )
    run = run_host(host, osp, tmp_path / "run", 10, env=python_host_env())
    assert run.proc.returncode == 1, (run.proc.returncode, run.proc.stderr)
    err = run.proc.stderr
    # Crane.fmu builds its plant lazily, at the first read in initialisation mode: that call
    # fails, with the FMU's log line naming the parameter.
    assert "host: crane: fmi2" in err and "failed at t = 0 s (fmi2Error)" in err
    assert "[crane] fmi2Error" in err and "config" in err
    assert len(run.columns["time"]) == 0
