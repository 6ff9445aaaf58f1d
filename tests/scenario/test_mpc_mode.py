"""`[controller] mode = "mpc"`: MtapsMpc.fmu from the FMU folder, read like the positioner (a
designed state-space FMU: nx, sample_time = [time].step, a whole design file), its design's
left-out matrices zero, and the system it builds sets no MtapsController `mode`."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from orchestrator.scenario.reader import ScenarioError, load_scenario

REPO = Path(__file__).resolve().parents[2]
RIG = '[time]\nstop = 2.0\nstep = 0.01\n[plant]\nconfig = "rig"\n'
MPC = RIG + '[controller]\nmode = "mpc"\n'


def load(tmp_path: Path, fmu_dir: Path, text: str):
    path = tmp_path / "s.toml"
    path.write_text(text)
    return load_scenario(path, fmu_dir)


def refused(tmp_path: Path, fmu_dir: Path, text: str) -> list[str]:
    with pytest.raises(ScenarioError) as err:
        load(tmp_path, fmu_dir, text)
    return err.value.problems


def test_the_mode_picks_mtapsmpc_from_the_fmu_folder(tmp_path, fmu_dir):
    sc = load(tmp_path, fmu_dir, MPC)
    assert sc.controller_mode == "mpc"
    assert sc.controller_fmu == fmu_dir / "MtapsMpc.fmu"
    assert sc.controller_params == {}  # no design file: the deployed defaults


def test_the_paper_scenario_is_the_mpc_with_its_deployed_design(fmu_dir):
    sc = load_scenario(REPO / "scenarios/paper/table5_condition_1_mpc.toml", fmu_dir)
    assert (sc.controller_mode, sc.controller_fmu.name) == ("mpc", "MtapsMpc.fmu")
    assert sc.paper == {"table": 5, "case": "rig_condition_1_sbp", "column": "mpc"}


def test_a_controller_fmu_without_nx_is_refused_naming_the_mpc(tmp_path, fmu_dir):
    text = MPC + f'fmu = "{fmu_dir / "MtapsController.fmu"}"\n'
    [problem] = refused(tmp_path, fmu_dir, text)
    assert problem.startswith("[controller].mode: 'mpc' needs a controller FMU with a 'nx'")
    assert "MtapsMpc.fmu" in problem


def test_its_sample_time_must_be_the_step(tmp_path, fmu_dir):
    [problem] = refused(tmp_path, fmu_dir, MPC + "[controller.params]\nsample_time = 0.02\n")
    assert problem.startswith("[time].step: 0.01 s differs") and "sample_time 0.02 s" in problem


def test_a_cut_mpc_design_file_is_refused_naming_what_it_lacks(tmp_path, fmu_dir):
    (tmp_path / "d.toml").write_text('sample_time = 0.01\nnx = 1\n"H[1,1]" = 2.0\n')
    [problem] = refused(tmp_path, fmu_dir, MPC + 'params_file = "d.toml"\n')
    assert problem.startswith(f"[controller].params_file: {tmp_path / 'd.toml'}: an MPC design")
    assert "without F_s_1, " in problem and "partial = true" in problem
    (tmp_path / "d.toml").write_text(
        "sample_time = 0.01\nnx = 1\n"
        + "".join(f"F_s_{j} = 30.0\ndelta_{j} = 12.0\n" for j in range(1, 5))
        + "".join(f'"u0[{j}]" = 30.0\n' for j in range(1, 5))
        + "".join(f'"y0[{i}]" = 0.0\n' for i in range(1, 17))
    )
    [problem] = refused(tmp_path, fmu_dir, MPC + 'params_file = "d.toml"\n')
    assert "without nb, du_max, block_len[1]" in problem  # MtapsMpc's own entries count too


def test_an_mpc_design_files_left_out_matrices_are_zero(tmp_path, fmu_dir):
    """The Ae/Be/H/F/G/y0/u0 entries a design file leaves out are 0, not the deployed
    design's (whose H is positive definite, so a zero H would not be its H)."""
    (tmp_path / "d.toml").write_text('partial = true\nnx = 1\n"H[1,1]" = 2.0\n')
    params = load(tmp_path, fmu_dir, MPC + 'params_file = "d.toml"\n').controller_params
    prefixes = {k.split("[")[0] for k in params if "[" in k}
    assert prefixes == {"y0", "u0", "Ae", "Be", "H", "F", "G"}
    assert {k: v for k, v in params.items() if v != 0.0} == {"nx": 1.0, "H[1,1]": 2.0}
    deployed = tomllib.loads((REPO / "fmus/mpc/defaults.toml").read_text())
    assert any(k.startswith("H[") and v != 0.0 and k != "H[1,1]" for k, v in deployed.items())


def test_the_system_sets_no_controller_mode_parameter(tmp_path, fmu_dir):
    from orchestrator.system import build_system

    system = build_system(load(tmp_path, fmu_dir, MPC))
    assert "mode" not in system.params["controller"]
    assert {"F_s_1", "delta_4"} <= set(system.params["controller"])
