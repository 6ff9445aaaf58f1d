"""`mtaps run-osp`: an exported folder run in libcosim writes what `mtaps run` writes for the
same scenario (timeseries.csv angles to 1e-8 deg, metrics.json to 1e-8, the same summary and
check lines) plus a manifest saying it ran in libcosim; bad folders, a missing libcosimpy and
a failing libcosim run end in one line with exit 2 or 1, a failed run's rows so far written.
Hostile folders: tests/integration/test_hostile_osp.py.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import shutil
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pandas as pd
import pytest

from tests.conftest import REPO, run_mtaps

pytest.importorskip("libcosimpy")

ANGLES = ("theta1", "psi1", "theta2", "psi2")
TOLERANCE = 1e-8  # deg for the angles; the unit of each metric for metrics.json
SOURCE = REPO / "scenarios" / "paper" / "table4_condition_1_with.toml"
#: a window shorter than the run, a band the run settles into (at about 4.4 s) and two checks,
#: one failing: run-osp must carry all of them from the scenario through the export
EXTRA = """
[[checks]]
metric = "angles_deg.theta1.max_abs"
max = 20.0
[[checks]]
metric = "angles_deg.psi1.amplitude"
max = 0.1
"""


def short_scenario(folder: Path) -> Path:
    """Table 4 condition 1 with control, 5 s, evaluated over the last 2 s, band 8 deg,
    stability dwell 0.5 s."""
    text = SOURCE.read_text()
    text = re.sub(r"(?m)^stop = .*$", "stop = 5.0", text)
    text = re.sub(
        r"(?m)^window_s = .*$", "window_s = 2.0\nband_deg = 8.0\nstability_dwell_s = 0.5", text
    )
    path = folder / SOURCE.name
    path.write_text(text + EXTRA)
    return path


def flat(tree: object, prefix: str = "") -> dict[str, float]:
    """metrics.json as {dotted path: number} (lists by index)."""
    if isinstance(tree, dict):
        items = tree.items()
    elif isinstance(tree, list):
        items = ((str(i), v) for i, v in enumerate(tree))
    else:
        return {prefix: float(tree)}
    out: dict[str, float] = {}
    for key, value in items:
        out.update(flat(value, f"{prefix}.{key}" if prefix else key))
    return out


@pytest.fixture(scope="module")
def runs(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> dict:
    """The scenario exported (`mtaps export-osp`), run by `mtaps run` and by `mtaps run-osp`."""
    tmp = tmp_path_factory.mktemp("run_osp")
    scenario = short_scenario(tmp)
    export = run_mtaps("export-osp", scenario, tmp / "osp", "--fmus", fmu_dir)
    assert export.returncode == 0, export.stderr
    ours = run_mtaps("run", scenario, "--out", tmp / "run", "--fmus", fmu_dir, "--quiet")
    osp = run_mtaps("run-osp", tmp / "osp", "--out", tmp / "libcosim", "--quiet")
    return {"tmp": tmp, "fmus": fmu_dir, "run": ours, "osp": osp}


def test_run_osp_writes_the_timeseries_mtaps_run_writes(runs):
    from exudyn_model.ports import CRANE_OUTPUTS

    tmp = runs["tmp"]
    ours = pd.read_csv(tmp / "run" / "timeseries.csv")
    osp = pd.read_csv(tmp / "libcosim" / "timeseries.csv")
    # mtaps run also records the ExudynCrane's outputs Crane.fmu does not declare
    extra = {c for c in ours.columns if c.startswith("crane.") and c[6:] not in CRANE_OUTPUTS}
    assert list(osp.columns) == [c for c in ours.columns if c not in extra]
    assert len(osp) == len(ours) == 501
    assert osp["time"].equals(ours["time"])  # the same text in both files
    assert osp.notna().all().all()
    assert math.degrees(ours["crane.theta1"].abs().max()) > 1.0  # it swings
    diff = {a: math.degrees((osp[f"crane.{a}"] - ours[f"crane.{a}"]).abs().max()) for a in ANGLES}
    print(f"max angle difference run-osp - run, deg: {diff}")
    assert max(diff.values()) <= TOLERANCE, diff


def assert_same_metrics(ours_dir: Path, osp_dir: Path) -> dict[str, float]:
    """metrics.json of both runs: the same keys, every value within TOLERANCE (NaN = NaN)."""
    ours = flat(json.loads((ours_dir / "metrics.json").read_text()))
    osp = flat(json.loads((osp_dir / "metrics.json").read_text()))
    assert osp.keys() == ours.keys()
    differ = {
        k: (osp[k], ours[k])
        for k in ours
        if not (abs(osp[k] - ours[k]) <= TOLERANCE or (math.isnan(osp[k]) and math.isnan(ours[k])))
    }
    assert not differ, differ
    return ours


def test_run_osp_writes_the_metrics_and_lines_mtaps_run_writes(runs):
    tmp = runs["tmp"]
    ours = assert_same_metrics(tmp / "run", tmp / "libcosim")
    # the export carried the window (2 s of 5), the band (8 deg: settles at about 4.4 s) and
    # the dwell (0.5 s; the default 5 s would give never)
    assert 3.0 < ours["stability_time_s"] < 5.0
    # the same summary line and the same failed check, and both exit 1 for it
    assert runs["run"].returncode == runs["osp"].returncode == 1, runs["osp"].stderr
    assert runs["osp"].stderr == ""
    lines = runs["osp"].stdout.splitlines()
    assert lines[:-1] == runs["run"].stdout.splitlines()[:-1]
    assert lines[0].startswith("table4_condition_1_with: amplitude/deg theta1=")
    assert re.fullmatch(r"  check failed: angles_deg\.psi1\.amplitude = \S+ > max 0\.1", lines[1])
    assert lines[-1] == f"results in {(tmp / 'libcosim').resolve()}"


def test_full_scale_metrics_use_the_slew_of_the_export(fmu_dir, tmp_path):
    """The full-scale crane is slewed 90 deg: the inertial angles of metrics.json need it."""
    src = REPO / "scenarios" / "paper" / "table2_sea_state_4_mtaps.toml"
    text = re.sub(r"(?m)^stop = .*$", "stop = 2.0", src.read_text())
    scenario = tmp_path / src.name
    scenario.write_text(re.sub(r"(?m)^window_s = .*$", "window_s = 2.0", text))
    export = run_mtaps("export-osp", scenario, tmp_path / "osp", "--fmus", fmu_dir)
    assert export.returncode == 0, export.stderr
    info = json.loads((tmp_path / "osp" / "mtaps-export.json").read_text())
    assert info["slew_rad"] == pytest.approx(math.pi / 2)
    ours = run_mtaps("run", scenario, "--out", tmp_path / "run", "--fmus", fmu_dir, "--quiet")
    osp = run_mtaps("run-osp", tmp_path / "osp", "--out", tmp_path / "libcosim", "--quiet")
    assert ours.returncode == 0 and osp.returncode == 0, osp.stderr
    metrics = assert_same_metrics(tmp_path / "run", tmp_path / "libcosim")
    # the ship rolls in the jib plane: crane-frame and inertial theta1 differ
    crane, inertial = (metrics[f"{k}.theta1.mean"] for k in ("angles_deg", "angles_inertial_deg"))
    assert abs(crane - inertial) > 0.01
    assert osp.stdout.splitlines()[0] == ours.stdout.splitlines()[0]


def test_manifest_says_libcosim_ran_the_folder(runs):
    tmp = runs["tmp"]
    manifest = json.loads((tmp / "libcosim" / "manifest.json").read_text())
    theirs = json.loads((tmp / "run" / "manifest.json").read_text())
    assert manifest["ran_in"] == "libcosim"
    assert manifest["libcosimpy"] == metadata.version("libcosimpy")
    assert manifest["loaded_from"] == "OspSystemStructure.xml"
    folder = tmp / "osp"
    assert manifest["files"] == {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.iterdir()
    }
    assert {"Crane.fmu", "ShipMotion.fmu", "mtaps-export.json"} <= manifest["files"].keys()
    assert manifest["scenario_sha256"] == theirs["scenario_sha256"]
    assert manifest["paper_ref"] == theirs["paper_ref"]
    assert manifest["completed"] and not manifest["partial"] and manifest["steps_done"] == 500


def test_ssp_stop_and_plot(runs, tmp_path):
    out = tmp_path / "ssp"
    proc = run_mtaps(
        "run-osp", runs["tmp"] / "osp", "--out", out, "--ssp", "--stop", "2", "--plot", "--quiet"
    )
    assert proc.returncode == 1, proc.stderr  # the failing check
    full = pd.read_csv(runs["tmp"] / "libcosim" / "timeseries.csv")
    short = pd.read_csv(out / "timeseries.csv")
    assert len(short) == 201
    pd.testing.assert_frame_equal(short, full.iloc[:201], check_exact=True, check_dtype=False)
    assert json.loads((out / "manifest.json").read_text())["loaded_from"] == "SystemStructure.ssd"
    assert (out / "angles.png").stat().st_size > 0 and (out / "trajectories.png").is_file()


# ---- what is refused, and a run that fails ----------------------------------------------------


def one_line(proc: subprocess.CompletedProcess, status: int, *words: str) -> str:
    assert proc.returncode == status, (proc.returncode, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert lines[0].startswith("mtaps run-osp: "), lines[0]
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


def copy_export(runs: dict, tmp_path: Path) -> Path:
    folder = tmp_path / "osp"
    shutil.copytree(runs["tmp"] / "osp", folder)
    return folder


def test_folders_that_are_not_an_export_are_refused(runs, tmp_path):
    out = tmp_path / "out"
    one_line(run_mtaps("run-osp", tmp_path / "none", "--out", out), 2, "no such folder")
    (tmp_path / "empty").mkdir()
    one_line(run_mtaps("run-osp", tmp_path / "empty", "--out", out), 2, "OspSystemStructure.xml")
    folder = copy_export(runs, tmp_path)
    (folder / "mtaps-export.json").write_text("{")
    one_line(run_mtaps("run-osp", folder, "--out", out), 2, "mtaps-export.json", "JSON")
    (folder / "mtaps-export.json").unlink()
    one_line(run_mtaps("run-osp", folder, "--out", out), 2, "mtaps-export.json", "export-osp")
    one_line(run_mtaps("run-osp", runs["tmp"] / "osp", "--out", out, "--stop", "-1"), 2, "--stop")
    assert not out.exists()  # nothing written


def test_a_folder_libcosim_cannot_load_is_refused(runs, tmp_path):
    """A Crane.fmu swapped on purpose whose library is not one: it passes the archive's
    vetting, libcosim cannot load it."""
    import zipfile

    folder = copy_export(runs, tmp_path)
    with (
        zipfile.ZipFile(runs["tmp"] / "osp" / "Crane.fmu") as src,
        zipfile.ZipFile(folder / "Crane.fmu", "w", zipfile.ZIP_DEFLATED) as dst,
    ):
        for info in src.infolist():
            library = info.filename.endswith(".so")
            dst.writestr(info, b"not a library" if library else src.read(info))
    proc = run_mtaps("run-osp", folder, "--out", tmp_path / "out", "--allow-swapped-fmus")
    line = one_line(proc, 2, "libcosim", str(folder / "OspSystemStructure.xml"))
    assert "mtaps-run-osp-" not in line  # the user's folder, not the private copy
    assert not (tmp_path / "out").exists()


def test_a_failing_step_writes_the_rows_so_far(runs, tmp_path):
    """A crane input overridden with NaN at 2.5 s (a hand-edited libcosim scenario file):
    Crane.fmu's step fails, libcosim stops, the 251 rows before are written."""
    folder = copy_export(runs, tmp_path)
    (folder / "events.yml").write_text(
        "end: 5.0\nevents:\n  - time: 2.5\n    model: crane\n    variable: tension_cmd_1\n"
        "    action: override\n    value: .nan\n"
    )
    out = tmp_path / "out"
    out.mkdir()
    (out / "metrics.json").write_text("{}")  # an earlier run's: must not pass for this one's
    line = one_line(run_mtaps("run-osp", folder, "--out", out), 1, "t = 2.5 s", "tension_cmd_1")
    assert "partial results (250 steps)" in line
    rows = pd.read_csv(out / "timeseries.csv")
    full = pd.read_csv(runs["tmp"] / "libcosim" / "timeseries.csv")
    pd.testing.assert_frame_equal(rows, full.iloc[:251], check_exact=True, check_dtype=False)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["partial"] and not manifest["completed"] and manifest["steps_done"] == 250
    assert manifest["error_kind"] == "run" and "tension_cmd_1" in manifest["error"]
    assert not (out / "metrics.json").exists()


def test_a_crane_that_refuses_its_configuration_fails_in_one_line(runs, tmp_path):
    """Refused before the first step is done: bad input (exit 2), nothing written."""
    folder = copy_export(runs, tmp_path)
    xml = folder / "OspSystemStructure.xml"
    text = xml.read_text()
    assert '<InitialValue variable="config"><Integer value="0"/>' in text
    xml.write_text(text.replace('variable="config"><Integer value="0"/>',
                                'variable="config"><Integer value="7"/>'))  # fmt: skip
    out = tmp_path / "out"
    one_line(run_mtaps("run-osp", folder, "--out", out), 2, "config = 7")
    assert not out.exists()


def test_without_libcosimpy_the_line_says_what_to_install(runs, tmp_path):
    code = (
        "import sys; sys.modules['libcosimpy'] = None; from orchestrator.cli import main; "
        "sys.exit(main(sys.argv[1:]))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code, "run-osp", str(runs["tmp"] / "osp"), "--out",
         str(tmp_path / "out")],
        capture_output=True, text=True, cwd=REPO, timeout=300,
    )  # fmt: skip
    one_line(proc, 2, "pip install 'mtaps[osp]'")
    assert not (tmp_path / "out").exists()
