"""`mtaps run` end to end: results, reproducibility, algorithms, failures, bad input."""

from __future__ import annotations

import hashlib
import json
import math
import platform
import re
import subprocess
from importlib import metadata
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from orchestrator.scenario.reader import load_scenario
from tests.conftest import run_mtaps

REPO = Path(__file__).resolve().parents[2]

SCENARIO = """
name = "{name}"
[time]
stop = {stop}
step = {step}
[evaluation]
window_s = {window}
[master]
algorithm = "{algorithm}"
[plant]
config = "rig"
payload = "regular"
suspension = "hook"
[ship]
preset = "rig_condition_1"
[controller]
mode = "{mode}"
[sensors]
seed = 3
[sensors.theta1]
noise_std_deg = 0.05
quantization_deg = 0.01
{extra}
"""


@pytest.fixture(scope="module")
def fmus(fmu_dir):
    return fmu_dir


def write(
    tmp_path: Path,
    name: str = "short",
    stop: float = 10.0,
    window: float = 5.0,
    algorithm: str = "jacobi",
    mode: str = "tension_law",
    extra: str = "",
    step: float = 0.01,
) -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(
        SCENARIO.format(
            name=name,
            stop=stop,
            step=step,
            window=window,
            algorithm=algorithm,
            mode=mode,
            extra=extra,
        )
    )
    return path


#: The rig's tension bands [F_s - delta, F_s + delta] per tagline, N: the paper's calibrated
#: F_s 30/25/25/30 N and delta 15/12/12/15 N (section 5), written out here rather than read
#: from the code under test.
RIG_BANDS = {
    "controller.tension_cmd_1": (15.0, 45.0),
    "controller.tension_cmd_2": (13.0, 37.0),
    "controller.tension_cmd_3": (13.0, 37.0),
    "controller.tension_cmd_4": (15.0, 45.0),
}


def check_commands_in_bands(ts: pd.DataFrame) -> None:
    """Every tagline's command, by name, stays in its band, and the law acts on each one (a
    command stuck at its pretension would pass the band trivially). The run swings about
    8 deg, far beyond the 0.5 deg at which the gain rule saturates the band, so the clamp
    binds: some command sits exactly on its upper edge, none beyond."""
    on_edge = []
    for name, (lo, hi) in RIG_BANDS.items():
        cmd = ts[name]
        assert cmd.between(lo, hi).all(), (name, cmd.min(), cmd.max(), (lo, hi))
        assert cmd.std() > 1.0, (name, cmd.std())  # measured 4.0-5.3 N
        on_edge.append(cmd.max() == hi)
    assert any(on_edge), {n: ts[n].max() for n in RIG_BANDS}


def check_manifest(
    out: Path, scenario: Path, fmus: Path, steps: int, time_s: float, completed: bool
) -> dict:
    """manifest.json's values, each against an independent source: the scenario's digest as
    load_scenario computes it (canonical JSON of the tables, not the file's bytes), the FMU
    files' sha256, the versions installed in this interpreter, an existing git commit (HEAD
    itself may move while other work commits), and the step count the run must have reached."""
    manifest = json.loads((out / "manifest.json").read_text())
    sc = load_scenario(scenario, fmus)
    assert re.fullmatch(r"[0-9a-f]{64}", manifest["scenario_sha256"])
    assert manifest["scenario_sha256"] == sc.digest()
    assert manifest["scenario"] == str(scenario) and manifest["scenario_name"] == sc.name
    assert manifest["fmus"] == {
        name: hashlib.sha256((fmus / name).read_bytes()).hexdigest()
        for name in ("ShipMotion.fmu", "MtapsController.fmu")
    }
    assert manifest["packages"] == {
        pkg: metadata.version(pkg)
        for pkg in ("mtaps", "fmpy", "exudyn", "numpy", "pandas", "matplotlib")
    }
    assert manifest["python"] == platform.python_version()
    commit = manifest["git_commit"]
    assert re.fullmatch(r"[0-9a-f]{40}", commit)
    exists = subprocess.run(["git", "cat-file", "-e", f"{commit}^{{commit}}"], cwd=REPO)
    assert exists.returncode == 0
    assert manifest["step_s"] == 0.01
    assert manifest["steps_done"] == steps
    assert manifest["time_reached_s"] == pytest.approx(time_s, abs=1e-9)
    assert manifest["completed"] is completed and manifest["partial"] is not completed
    assert (manifest["error"] is None) is completed
    return manifest


def test_closed_loop_run_writes_results(tmp_path, fmus):
    out = tmp_path / "out"
    proc = run_mtaps("run", write(tmp_path), "--out", out, "--fmus", fmus, "--plot", "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert "short: amplitude/deg theta1=" in proc.stdout
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics) == {
        "angles_deg", "angles_inertial_deg", "projected_area_m2", "tension_N", "stability_time_s"
    }  # fmt: skip
    assert set(metrics["angles_deg"]) == {"theta1", "psi1", "theta2", "psi2"}
    for frame in ("angles_deg", "angles_inertial_deg"):
        assert set(metrics[frame]["theta1"]) == {"amplitude", "mean", "max_abs", "rms"}
    assert set(metrics["projected_area_m2"]) == {"hook", "beam"}
    assert len(metrics["tension_N"]["min"]) == len(metrics["tension_N"]["max"]) == 4
    check_manifest(out, write(tmp_path), fmus, steps=1000, time_s=10.0, completed=True)
    ts = pd.read_csv(out / "timeseries.csv")
    assert len(ts) == 1001 and ts["time"].iloc[-1] == 10.0
    # the values are the recorded run's: each statistic worked out here from timeseries.csv
    # over the last window_s = 5 s (crane-frame angles in deg), the tensions over the run
    last = ts[ts["time"] >= 10.0 - 5.0 - 1e-12]
    assert len(last) == 501
    for a in ("theta1", "psi1"):
        x = np.degrees(last[f"crane.{a}"].to_numpy())
        m = metrics["angles_deg"][a]
        assert m["amplitude"] == pytest.approx(0.5 * (x.max() - x.min()), rel=1e-9, abs=1e-12)
        assert m["mean"] == pytest.approx(x.mean(), rel=1e-9, abs=1e-12)
        assert m["max_abs"] == pytest.approx(np.abs(x).max(), rel=1e-9)
        assert m["rms"] == pytest.approx(math.sqrt(np.mean(x**2)), rel=1e-9)
        assert m["amplitude"] > 1.0  # the hook swings (a regular payload on the hook)
    for b in ("theta2", "psi2"):  # a regular payload has no beam: its angles stay 0
        assert metrics["angles_deg"][b] == dict.fromkeys(
            ("amplitude", "mean", "max_abs", "rms"), 0.0
        )
    for j in range(4):
        tension = ts[f"crane.tension_meas_{j + 1}"]
        assert metrics["tension_N"]["min"][j] == pytest.approx(tension.min(), rel=1e-9)
        assert metrics["tension_N"]["max"][j] == pytest.approx(tension.max(), rel=1e-9)
        assert 0.0 < metrics["tension_N"]["min"][j] < metrics["tension_N"]["max"][j]
    assert {"crane.theta1", "controller.tension_cmd_1", "ship.roll"} <= set(ts.columns)
    for png in ("angles.png", "trajectories.png"):
        assert (out / png).stat().st_size > 10_000
    check_commands_in_bands(ts)


def test_controlled_swings_less_than_uncontrolled(tmp_path, fmus):
    amp = {}
    for mode in ("off", "tension_law"):
        out = tmp_path / mode
        proc = run_mtaps(
            "run",
            write(tmp_path, mode, stop=40.0, window=20.0, mode=mode),
            "--out",
            out,
            "--fmus",
            fmus,
            "--quiet",
        )
        assert proc.returncode == 0, proc.stderr
        amp[mode] = json.loads((out / "metrics.json").read_text())["angles_deg"]
    off, law = amp["off"], amp["tension_law"]
    # measured (last 20 s of 40 s): half p-p theta1 3.98 -> 1.73 deg, psi1 7.00 -> 4.11 deg
    assert law["theta1"]["amplitude"] < 0.55 * off["theta1"]["amplitude"]
    assert law["psi1"]["amplitude"] < 0.7 * off["psi1"]["amplitude"]
    assert law["psi1"]["max_abs"] < 0.7 * off["psi1"]["max_abs"]  # 7.06 -> 4.11 deg
    # what the swing reduction costs, stated rather than hidden: the pretension differences
    # hold the hook about 5.7 deg toward F (uncontrolled: centred), so theta1's peak |angle|
    # grows (4.0 -> 7.4 deg); centring it is the positioning controller's job (design.md 7)
    assert abs(off["theta1"]["mean"]) < 0.1
    assert 4.5 < law["theta1"]["mean"] < 7.0
    assert law["theta1"]["max_abs"] > off["theta1"]["max_abs"]


def test_two_runs_are_bit_identical(tmp_path, fmus):
    path = write(tmp_path)
    for run in ("a", "b"):
        assert (
            run_mtaps("run", path, "--out", tmp_path / run, "--fmus", fmus, "--quiet").returncode
            == 0
        )
    assert (tmp_path / "a/timeseries.csv").read_bytes() == (
        tmp_path / "b/timeseries.csv"
    ).read_bytes()


def test_jacobi_and_gauss_seidel_differ_by_one_step_of_delay(tmp_path, fmus):
    """Jacobi steps every FMU from the values of the last communication point; Gauss-Seidel
    passes the crane's fresh outputs on within the step. The two differ by one step h of
    delay in the loop, a perturbation of order h, so the largest angle difference over the
    run is first order in h: halving h halves it. A scheme that adds more delay than one
    step, none, or a delay that does not scale with h fails."""
    diff: dict[float, dict[str, float]] = {}
    for step in (0.01, 0.005):
        series = {}
        for algorithm in ("jacobi", "gauss-seidel"):
            name = f"{algorithm}_{step:g}"
            out = tmp_path / name
            path = write(tmp_path, name, algorithm=algorithm, step=step)
            proc = run_mtaps("run", path, "--out", out, "--fmus", fmus, "--quiet")
            assert proc.returncode == 0, proc.stderr
            series[algorithm] = pd.read_csv(out / "timeseries.csv")
        diff[step] = {
            a: math.degrees(
                (series["jacobi"][f"crane.{a}"] - series["gauss-seidel"][f"crane.{a}"]).abs().max()
            )
            for a in ("theta1", "psi1")
        }
    # First order: the ratio is 1/2 up to O(h) terms (measured 0.486 theta1, 0.499 psi1).
    for a in ("theta1", "psi1"):
        assert 0.42 < diff[0.005][a] / diff[0.01][a] < 0.58, diff
    # The size at h = 10 ms, from a reference run of this scenario: theta1 0.069 deg, psi1
    # 0.101 deg (5 ms: 0.034, 0.050), i.e. about 1 % of the 8 deg swing. +-25 % leaves room for
    # plant or noise changes that keep the scheme; a second step of delay (x2) does not fit.
    assert 0.052 < diff[0.01]["theta1"] < 0.087, diff
    assert 0.075 < diff[0.01]["psi1"] < 0.126, diff


def test_step_failure_leaves_partial_results_and_exits_nonzero(tmp_path, fmus):
    extra = """
[[events]]
time = 1.0
target = "crane.roll_ddot"
kind = "input"
value = 1e9
"""
    out = tmp_path / "out"
    proc = run_mtaps("run", write(tmp_path, extra=extra), "--out", out, "--fmus", fmus, "--quiet")
    assert proc.returncode == 1
    assert "crane: step at t = 1 s failed" in proc.stderr and "Traceback" not in proc.stderr
    ts = pd.read_csv(out / "timeseries.csv")
    assert ts["time"].iloc[-1] == pytest.approx(1.0)
    assert ts.notna().all().all()
    manifest = check_manifest(
        out, write(tmp_path, extra=extra), fmus, steps=100, time_s=1.0, completed=False
    )
    assert "diverged" in manifest["error"]


def test_sensor_fault_event_makes_the_controller_fault_then_recover(tmp_path, fmus):
    extra = """
[[events]]
time = 2.0
target = "controller.theta1"
kind = "input"
value = nan
until = 2.5
[[events]]
time = 3.0
target = "controller.B"
value = 40.0
"""
    out = tmp_path / "out"
    assert (
        run_mtaps(
            "run", write(tmp_path, extra=extra), "--out", out, "--fmus", fmus, "--quiet"
        ).returncode
        == 0
    )
    ts = pd.read_csv(out / "timeseries.csv")
    fault = ts.set_index(ts["time"].round(6))["controller.fault"]
    assert fault.loc[1.9] == 0 and fault.loc[2.2] == 1 and fault.loc[2.7] == 0
    # The FMU ramps into its safe state (transfer_s, 2 s): linearly from its last command
    # towards F_s_1 = 30 N, so 0.5 s of fault moves it a quarter of the way, no step.
    during = ts[(ts["time"] > 2.05) & (ts["time"] < 2.45)]["controller.tension_cmd_1"]
    first, last = during.iloc[0], during.iloc[-1]
    assert first != 30.0 and abs(last - 30.0) < abs(first - 30.0), (first, last)
    steps = np.diff(during.to_numpy())
    assert np.allclose(steps, steps[0], rtol=1e-6, atol=1e-9), steps  # linear
    assert np.all(np.sign(steps) == np.sign(30.0 - first))  # towards the safe value


def test_failed_check_exits_1(tmp_path, fmus):
    extra = """
[[checks]]
metric = "angles_deg.psi1.amplitude"
max = 0.001
"""
    proc = run_mtaps(
        "run",
        write(tmp_path, extra=extra),
        "--out",
        tmp_path / "o",
        "--fmus",
        fmus,
        "--quiet",
        "--stop",
        "2",
    )
    assert proc.returncode == 1
    assert "check failed: angles_deg.psi1.amplitude" in proc.stdout


# The bad scenario files (tests/data/bad_scenarios) are checked by test_bad_scenarios.py.


POS_MODE = 'mode = "positioning"'


def test_positioning_mode_runs_end_to_end(tmp_path, fmus):
    """mode = "positioning" runs MtapsPositioner with a params_file: its commands follow the
    design (here a 1-state law on theta1) inside the bands, and the manifest names both."""
    # a partial design on purpose (entries left out are 0): u0 = F_s, one state on theta1
    (tmp_path / "design.toml").write_text(
        "partial = true\n"
        '"nx" = 1\n"Ac[1,1]" = 0.5\n"Bc[1,1]" = 1.0\n"Cc[1,1]" = 200.0\n"Cc[2,1]" = 1.0\n'
        '"u0[1]" = 30.0\n"u0[2]" = 25.0\n"u0[3]" = 25.0\n"u0[4]" = 30.0\n'
    )
    extra = '[controller.params]\n"Cc[2,1]" = -200.0\n'  # explicit params win over the file
    path = write(tmp_path, name="pos", stop=3.0, window=2.0, mode="positioning", extra=extra)
    path.write_text(path.read_text().replace(POS_MODE, POS_MODE + '\nparams_file = "design.toml"'))
    out = tmp_path / "out"
    proc = run_mtaps("run", path, "--out", out, "--fmus", fmus, "--quiet")
    assert proc.returncode == 0, proc.stderr
    manifest = json.loads((out / "manifest.json").read_text())
    assert "MtapsPositioner.fmu" in manifest["fmus"] and manifest["completed"]
    assert manifest["controller_params_file"]["path"].endswith("design.toml")
    data = pd.read_csv(out / "timeseries.csv")
    cmd1, cmd2 = data["controller.tension_cmd_1"], data["controller.tension_cmd_2"]
    assert (data["controller.fault"] == 0).all()
    assert cmd1.between(15.0, 45.0).all() and cmd1.std() > 0.1  # the law acts, inside the band
    assert cmd2.between(13.0, 37.0).all() and cmd2.std() > 0.1
    # u2 - u0_2 = -200 x = -(u1 - u0_1): the [controller.params] value, not the file's 1.0
    inside = (cmd1 - 30.0).abs() < 11.9
    assert ((cmd2 - 25.0)[inside] + (cmd1 - 30.0)[inside]).abs().max() < 1e-9
    for name, (lo, hi) in RIG_BANDS.items():
        assert data[name].between(lo, hi).all(), name
    # untouched rows stay at u0 = F_s
    assert data["controller.tension_cmd_3"].eq(25.0).all()
    assert data["controller.tension_cmd_4"].eq(30.0).all()


def test_positioning_with_missing_params_file_is_exit_2(tmp_path, fmus):
    text = SCENARIO.format(
        name="p", stop=1.0, step=0.01, window=1.0, algorithm="jacobi", mode="positioning", extra=""
    )
    path = tmp_path / "p.toml"
    path.write_text(text.replace(POS_MODE, POS_MODE + '\nparams_file = "d.toml"'))
    proc = run_mtaps("run", path, "--out", tmp_path / "out", "--fmus", fmus)
    assert proc.returncode == 2
    assert f"[controller].params_file: {tmp_path / 'd.toml'} not found" in proc.stderr


def test_fmu_that_cannot_be_set_up_is_exit_2_without_traceback(tmp_path, fmus):
    """An FMU whose modelDescription GUID does not match its binary fails at instantiation:
    one line naming the component and the cause, exit 2 (an input error), no traceback."""
    import zipfile

    src = fmus / "MtapsController.fmu"
    bad = tmp_path / "MtapsController.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(bad, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                start = text.index('guid="') + len('guid="')
                end = text.index('"', start)
                zero = "{00000000-0000-0000-0000-000000000000}"
                data = (text[:start] + zero + text[end:]).encode()
            zout.writestr(item, data)
    path = write(tmp_path)
    path.write_text(path.read_text().replace("[controller]\n", f'[controller]\nfmu = "{bad}"\n'))
    out = tmp_path / "out"
    proc = run_mtaps("run", path, "--out", out, "--fmus", fmus, "--quiet")
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert f"{path}: controller: " in proc.stderr and "GUID" in proc.stderr
    assert (out / "manifest.json").is_file()
