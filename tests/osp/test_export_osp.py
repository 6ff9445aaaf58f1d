"""`mtaps export-osp`: the exported folder runs in libcosim (libcosimpy, outside our Master)
and gives `mtaps run`'s angles to 1e-8 deg; the SSP .ssd gives what the OSP XML gives; the
files validate against the OSP and SSP 1.0 schemas; what an OSP master cannot express is
refused with one line and exit 2. Short runs of the paper scenarios here; the full 120 s runs
are in tests/paper/test_export_osp.py.
"""

from __future__ import annotations

import math
import re
import shutil
import subprocess
from pathlib import Path

import pandas as pd
import pytest

from tests.conftest import REPO, run_mtaps

pytest.importorskip("libcosimpy")

ANGLES = ("theta1", "psi1", "theta2", "psi2")
TOLERANCE_DEG = 1e-8
XSD = REPO / "tests" / "data" / "xsd"
PAPER = REPO / "scenarios" / "paper"


@pytest.fixture(scope="session")
def osp_fmus(fmu_dir: Path) -> Path:
    """The built FMUs, Crane.fmu among them (tests/conftest.py's fmu_dir)."""
    assert (fmu_dir / "Crane.fmu").is_file()
    return fmu_dir


def short_copy(src: Path, folder: Path, stop: float, extra: str = "", **replace: str) -> Path:
    """`src` with [time].stop = `stop` (and the evaluation window within it), its params_file
    made absolute, `replace` substituted (key -> whole line) and `extra` appended."""
    text = src.read_text()
    text = re.sub(r"(?m)^stop = .*$", f"stop = {stop!r}", text)
    text = re.sub(r"(?m)^window_s = .*$", f"window_s = {stop!r}", text)

    def absolute(m: re.Match) -> str:
        return f'params_file = "{(src.parent / m.group(1)).resolve()}"'

    text = re.sub(r'(?m)^params_file = "(.*)"$', absolute, text)
    for key, line in replace.items():
        text = re.sub(rf"(?m)^{key} = .*$", line, text)
    folder.mkdir(parents=True, exist_ok=True)
    out = folder / src.name
    out.write_text(text + extra)
    return out


def mtaps_run(scenario: Path, fmus: Path, out: Path) -> pd.DataFrame:
    """`mtaps run` of the scenario (orchestrator.run.run_scenario): its timeseries.csv."""
    from orchestrator.run import run_scenario
    from orchestrator.scenario.reader import load_scenario

    res = run_scenario(load_scenario(scenario, fmus), out, progress=False)
    assert res.error is None, res.error
    return pd.read_csv(out / "timeseries.csv")


def export(scenario: Path, fmus: Path, out: Path) -> Path:
    from orchestrator.osp.export_osp import export_scenario
    from orchestrator.scenario.reader import load_scenario

    export_scenario(load_scenario(scenario, fmus), fmus, out)
    return out


def angle_differences_deg(ours: pd.DataFrame, osp: pd.DataFrame) -> dict[str, float]:
    """Max |difference| per crane angle over the whole run, deg (same rows and times)."""
    from exudyn_model.ports import CRANE_OUTPUTS

    # mtaps run records the ExudynCrane's undeclared extra outputs (gripper_slip) too; the
    # FMUs' outputs are the declared ports
    extra = {c for c in ours.columns if c.startswith("crane.") and c[6:] not in CRANE_OUTPUTS}
    assert list(osp.columns) == [c for c in ours.columns if c not in extra]
    assert len(ours) == len(osp)
    assert (ours["time"] - osp["time"]).abs().max() < 1e-9
    return {a: math.degrees((ours[f"crane.{a}"] - osp[f"crane.{a}"]).abs().max()) for a in ANGLES}


def check_agreement(scenario: Path, fmus: Path, tmp: Path) -> dict[str, float]:
    """Export + libcosim run against `mtaps run`: every angle within TOLERANCE_DEG."""
    from orchestrator.osp.run import run_exported

    ours = mtaps_run(scenario, fmus, tmp / "run")
    osp = run_exported(export(scenario, fmus, tmp / "osp"))
    assert ours.notna().all().all() and osp.notna().all().all()
    # the run swings: an export that dropped the ship motion or the crane could not pass
    assert math.degrees(ours["crane.theta1"].abs().max()) > 0.05
    diff = angle_differences_deg(ours, osp)
    print(f"{scenario.name}: max angle difference libcosim - mtaps run, deg: {diff}")
    assert max(diff.values()) <= TOLERANCE_DEG, diff
    return diff


@pytest.mark.parametrize(
    "name",
    [
        "table4_condition_1_with",  # rig, hook, regular payload, tension law
        "table5_condition_1_with",  # rig, ASPD + beam, tension law
        "table5_condition_1_positioning",  # rig, ASPD + beam, MtapsPositioner
    ],
)
def test_exported_system_in_libcosim_matches_mtaps_run(name, osp_fmus, tmp_path):
    scenario = short_copy(PAPER / f"{name}.toml", tmp_path, 10.0)
    check_agreement(scenario, osp_fmus, tmp_path)


def test_full_scale_export_matches_mtaps_run(osp_fmus, tmp_path):
    src = REPO / "scenarios" / "paper" / "table2_sea_state_4_mtaps.toml"
    check_agreement(short_copy(src, tmp_path, 3.0), osp_fmus, tmp_path)


EVENTS = """
[[events]]
time = 1.0
target = "controller.theta1"
kind = "input"
value = nan
until = 1.5
[[events]]
time = 2.005
target = "controller.B"
value = 40.0
[[events]]
time = 2.5
target = "crane.tension_cmd_1"
kind = "input"
value = 38.0
until = 3.5
"""


def test_events_become_a_libcosim_scenario_with_the_same_result(osp_fmus, tmp_path):
    scenario = short_copy(PAPER / "table4_condition_1_with.toml", tmp_path, 5.0, extra=EVENTS)
    check_agreement(scenario, osp_fmus, tmp_path)
    text = (tmp_path / "osp" / "events.yml").read_text()
    # 2.005 s is applied before the step at 2.01 s, as the master does
    assert "time: 2.01" in text and "action: reset" in text and "value: .nan" in text


def test_ssd_in_libcosim_gives_what_the_osp_xml_gives(osp_fmus, tmp_path):
    from orchestrator.osp.run import run_exported

    scenario = short_copy(PAPER / "table5_condition_1_with.toml", tmp_path, 3.0)
    folder = export(scenario, osp_fmus, tmp_path / "osp")
    from_xml = run_exported(folder)
    from_ssd = run_exported(folder, ssp=True)
    pd.testing.assert_frame_equal(from_xml, from_ssd, check_exact=True)
    assert from_xml["ship.roll"].abs().max() > 0.01  # the ship parameters reached the FMU


def test_files_validate_against_the_osp_and_ssp_schemas(osp_fmus, tmp_path):
    xmlschema = pytest.importorskip("xmlschema")
    scenario = short_copy(PAPER / "table5_condition_1_positioning.toml", tmp_path, 1.0)
    folder = export(scenario, osp_fmus, tmp_path / "osp")
    osp = xmlschema.XMLSchema(str(XSD / "osp" / "OspSystemStructure.xsd"))
    ssp = xmlschema.XMLSchema(str(XSD / "ssp1" / "SystemStructureDescription.xsd"), build=False)
    ssp.import_schema(
        "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
        str(XSD / "ssp1" / "SystemStructureParameterValues.xsd"),
    )
    ssp.build()
    xml = (folder / "OspSystemStructure.xml").read_text()
    ssd = (folder / "SystemStructure.ssd").read_text()
    osp.validate(xml)
    ssp.validate(ssd)
    # the schemas do check what we write: a misspelt element or attribute is refused
    assert not osp.is_valid(xml.replace("<BaseStepSize>", "<BaseStep>").replace(
        "</BaseStepSize>", "</BaseStep>"))  # fmt: skip
    assert not ssp.is_valid(ssd.replace('<ssv:Real value="', '<ssv:Real valu="', 1))
    assert not ssp.is_valid(ssd.replace('kind="output"', 'kind="out"', 1))
    # every parameter the master sets is an initial value, with its FMI type
    assert '<InitialValue variable="mode"><Integer value="1"/>' not in xml  # positioner
    assert '<InitialValue variable="config"><Integer value="0"/>' in xml  # the rig
    assert '<InitialValue variable="suspension"><Integer value="1"/>' in xml  # ASPD
    assert '<InitialValue variable="nx">' in xml


# ---- refusals through the command line -------------------------------------------------------


def export_osp(*args: object) -> subprocess.CompletedProcess:
    return run_mtaps("export-osp", *args)


def assert_refused(proc: subprocess.CompletedProcess, *words: str) -> None:
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert lines[0].startswith("mtaps export-osp: error: ")
    for word in words:
        assert word in lines[0], lines[0]


@pytest.mark.parametrize(
    ("extra", "replace", "words"),
    [
        ('\n[master]\nalgorithm = "gauss-seidel"\n', {}, ("[master].algorithm", "Jacobi")),
        ("\n[sensors.theta1]\nnoise_std_deg = 0.1\n", {}, ("[sensors.theta1]", "sensor stage")),
        ("\n[sensors.theta1]\ndelay_s = 0.02\n", {}, ("[sensors.theta1]", "delay")),
    ],
)  # fmt: skip
def test_features_an_osp_master_cannot_express_are_refused(
    extra, replace, words, osp_fmus, tmp_path
):
    scenario = short_copy(PAPER / "table4_condition_1_with.toml", tmp_path, 1.0, extra, **replace)
    out = tmp_path / "out"
    assert_refused(export_osp(scenario, out, "--fmus", osp_fmus), str(scenario), *words)
    assert not out.exists()  # nothing written


def test_ideal_sensor_is_exported_as_a_plain_connection(osp_fmus, tmp_path):
    extra = "\n[sensors.theta1]\nnoise_std_deg = 0.0\n"
    scenario = short_copy(PAPER / "table4_condition_1_with.toml", tmp_path, 1.0, extra)
    proc = export_osp(scenario, tmp_path / "out", "--fmus", osp_fmus)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "out" / "OspSystemStructure.xml").is_file()


def test_bad_folders_are_refused_in_one_line(osp_fmus, tmp_path):
    scenario = short_copy(PAPER / "table4_condition_1_with.toml", tmp_path, 1.0)
    assert_refused(export_osp(scenario, tmp_path / "o", "--fmus", tmp_path / "none"), "no such")
    no_crane = tmp_path / "no_crane"
    no_crane.mkdir()
    for f in osp_fmus.glob("*.fmu"):
        if f.name != "Crane.fmu":
            shutil.copyfile(f, no_crane / f.name)
    assert_refused(export_osp(scenario, tmp_path / "o", "--fmus", no_crane), "Crane.fmu")
    used = tmp_path / "used"
    used.mkdir()
    (used / "notes.txt").write_text("mine")
    assert_refused(export_osp(scenario, used, "--fmus", osp_fmus), "--force")
    assert (used / "notes.txt").read_text() == "mine"
    proc = export_osp(scenario, used, "--fmus", osp_fmus, "--force")
    assert proc.returncode == 0, proc.stderr
    assert (used / "notes.txt").read_text() == "mine"  # only an export's own files are replaced
    assert {p.name for p in used.iterdir()} == {
        "notes.txt", "OspSystemStructure.xml", "SystemStructure.ssd",
        "ShipMotion.fmu", "Crane.fmu", "MtapsController.fmu", "mtaps-export.json",
    }  # fmt: skip
    assert_refused(export_osp(scenario, osp_fmus, "--fmus", osp_fmus, "--force"), "FMU folder")
