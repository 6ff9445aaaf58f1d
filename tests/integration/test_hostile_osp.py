"""`mtaps run-osp` against export folders an attacker with write access (or a user with a
typo) changed, and `mtaps export-osp` into folders it cannot make: the real CLI in a fresh
interpreter on a real export (`mtaps export-osp` of the rig's positioning scenario, made
once per session and copied per test).

Every refused case: exit 2, one line on stderr naming the file (or key) and the rule, no
traceback, no results folder, and the run's TMPDIR (a fresh folder per test) empty
afterwards. The XML cases point their DTDs, entities, includes and schemas at an HTTP
server on loopback that counts the requests it gets: it must get none (libcosim's reader
fetched such a DTD and sent a file's content back).

The classes: XML that could fetch or expand something; FMU sources outside the folder and
FMUs other than the exported ones (sha256 in mtaps-export.json, `--allow-swapped-fmus`);
bad times, initial values and mtaps-export.json numbers; values an FMU refuses at set-up
(libcosim ends its process there: the run is isolated in a child process); events.yml;
huge and special files; export-osp into a folder it cannot create.
"""

from __future__ import annotations

import http.server
import json
import os
import shutil
import subprocess
import sys
import threading
import zipfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import ClassVar

import pytest

from tests.conftest import REPO

pytest.importorskip("libcosimpy")

SCENARIO = REPO / "scenarios" / "rig" / "condition_1_sbp_positioning.toml"
OSP = "OspSystemStructure.xml"
SSD = "SystemStructure.ssd"
INFO = "mtaps-export.json"
#: the run of every accepted case: 0.2 s (20 steps) instead of the scenario's 120 s
STOP = "0.2"


# ---- fixtures and helpers ---------------------------------------------------------------------


@pytest.fixture(scope="session")
def export(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """`mtaps export-osp` of the rig's positioning scenario, cut to 0.2 s."""
    out = tmp_path_factory.mktemp("hostile_osp") / "export"
    proc = mtaps(out.parent, "export-osp", SCENARIO, out, "--fmus", fmu_dir)
    assert proc.returncode == 0, proc.stderr
    edit(out / OSP, "<EndTime>120.0</EndTime>", f"<EndTime>{STOP}</EndTime>")
    edit(out / SSD, 'stopTime="120.0"', f'stopTime="{STOP}"')
    return out


@pytest.fixture
def folder(export: Path, tmp_path: Path) -> Path:
    """A fresh copy of the export for one test."""
    return Path(shutil.copytree(export, tmp_path / "osp"))


class Requests(http.server.BaseHTTPRequestHandler):
    """Records every request; answers a DTD that would send /etc/hostname back."""

    seen: ClassVar[list[str]] = []

    def do_GET(self) -> None:
        Requests.seen.append(self.path)
        body = (
            f'<!ENTITY % f SYSTEM "file:///etc/hostname"><!ENTITY % a "<!ENTITY &#37; s SYSTEM '
            f"'http://127.0.0.1:{self.server.server_port}/leak?%f;'>\">%a;%s;"
        ).encode()
        self.send_response(200)
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args: object) -> None:
        pass


@pytest.fixture(scope="session")
def server() -> Iterator[str]:
    """An HTTP server on loopback: its base URL."""
    srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Requests)
    thread = threading.Thread(target=srv.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{srv.server_port}"
    srv.shutdown()


def mtaps(tmp: Path, *args: object, timeout: float = 300) -> subprocess.CompletedProcess:
    """The `mtaps` CLI in a fresh interpreter with TMPDIR = tmp/tmp (made empty here)."""
    tmpdir = tmp / "tmp"
    tmpdir.mkdir(exist_ok=True)
    env = {**os.environ, "PYTHONPATH": str(REPO), "TMPDIR": str(tmpdir)}
    return subprocess.run(
        [sys.executable, "-m", "orchestrator.cli", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=REPO,
        env=env,
        timeout=timeout,
    )


def run_osp(folder: Path, tmp: Path, *extra: object) -> subprocess.CompletedProcess:
    return mtaps(tmp, "run-osp", folder, "--out", tmp / "out", "--quiet", *extra)


def edit(path: Path, old: str, new: str, count: int = 1) -> None:
    """Replace `old` (which must be there) by `new` in a file."""
    text = path.read_text()
    assert old in text, (path, old)
    path.write_text(text.replace(old, new, count))


def refused(proc: subprocess.CompletedProcess, tmp: Path, *words: str, command: str = "run-osp"):
    """Exit 2, one line naming the problem, nothing written, nothing left in TMPDIR."""
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    assert lines[0].startswith(f"mtaps {command}: error: "), lines[0]
    for word in words:
        assert word in lines[0], (word, lines[0])
    assert len(lines[0]) < 1000
    assert not (tmp / "out").exists()
    assert list((tmp / "tmp").iterdir()) == []
    return lines[0]


def ran(proc: subprocess.CompletedProcess, tmp: Path) -> dict:
    """A run that completed: exit 0, nothing left in TMPDIR; its manifest."""
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert list((tmp / "tmp").iterdir()) == []
    return json.loads((tmp / "out" / "manifest.json").read_text())


def test_the_unchanged_export_runs(folder, tmp_path):
    manifest = ran(run_osp(folder, tmp_path), tmp_path)
    assert manifest["steps_done"] == 20 and manifest["fmus_swapped"] == []
    assert manifest["loaded_files"] == sorted([OSP, "Crane.fmu", "ShipMotion.fmu",
                                                "MtapsPositioner.fmu"])  # fmt: skip
    info = json.loads((folder / INFO).read_text())
    assert info["fmus"]["Crane.fmu"] == manifest["files"]["Crane.fmu"]


# ---- XML that could fetch or expand something ------------------------------------------------

DECL = '<?xml version="1.0" encoding="utf-8"?>'
SSD_DECL = '<?xml version="1.0" encoding="UTF-8"?>'
OSP_ROOT = '<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure"'

XML_CASES: dict[str, tuple[str, str, str, tuple[str, ...]]] = {
    # name: (file, old, new with {url}, words of the refusal)
    "parameter entity": (
        OSP, DECL, DECL + '\n<!DOCTYPE OspSystemStructure [<!ENTITY % r SYSTEM "{url}/p.dtd">%r;]>',
        (OSP, "DOCTYPE"),
    ),
    "external DTD": (
        OSP, DECL, DECL + '\n<!DOCTYPE OspSystemStructure SYSTEM "{url}/s.dtd">', (OSP, "DOCTYPE"),
    ),
    "external entity": (
        OSP, DECL,
        DECL + '\n<!DOCTYPE OspSystemStructure [<!ENTITY e SYSTEM "{url}/e.txt">]>',
        (OSP, "DOCTYPE"),
    ),
    "schema location": (
        OSP, OSP_ROOT,
        OSP_ROOT + ' xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" '
        'xsi:schemaLocation="http://opensimulationplatform.com/MSMI/OSPSystemStructure '
        '{url}/osp.xsd"',
        (OSP, "attribute"),
    ),
    "XInclude": (
        OSP, "  <Simulators>",
        '  <Simulators><xi:include xmlns:xi="http://www.w3.org/2001/XInclude" href="{url}/x.xml"/>',
        (OSP, "xi:include", "not allowed"),
    ),
    "processing instruction": (
        OSP, DECL, DECL + '\n<?xml-stylesheet type="text/xsl" href="{url}/s.xsl"?>',
        (OSP, "processing instruction"),
    ),
    "unknown element": (
        OSP, "  <Connections>",
        '  <Functions><LinearTransformation name="f" factor="1" offset="0"/></Functions>\n'
        "  <Connections>",
        (OSP, "<Functions>"),
    ),
    "step size per simulator": (
        OSP, 'source="Crane.fmu"', 'source="Crane.fmu" stepSize="1e-12"', (OSP, "stepSize"),
    ),
}  # fmt: skip


@pytest.mark.parametrize("case", XML_CASES)
def test_xml_that_could_fetch_or_expand_is_refused(case, folder, tmp_path, server):
    name, old, new, words = XML_CASES[case]
    edit(folder / name, old, new.replace("{url}", server))
    Requests.seen.clear()
    refused(run_osp(folder, tmp_path), tmp_path, *words)
    assert Requests.seen == []


SSD_CASES: dict[str, tuple[str, str, tuple[str, ...]]] = {
    "parameter entity": (
        SSD_DECL,
        SSD_DECL + '\n<!DOCTYPE x [<!ENTITY % r SYSTEM "{url}/p.dtd">%r;]>',
        (SSD, "DOCTYPE"),
    ),
    "external parameter file": (
        "<ssd:ParameterBinding>", '<ssd:ParameterBinding source="/etc/hostname">',
        (SSD, "source"),
    ),
    "relative parameter file": (
        "<ssd:ParameterBinding>", '<ssd:ParameterBinding source="../../x.ssv">', (SSD, "source"),
    ),
    "other prefix": (
        "<ssd:Elements>", '<ssd:Elements><s:Component xmlns:s="http://x" name="y" source="z"/>',
        (SSD, "s:Component"),
    ),
}  # fmt: skip


@pytest.mark.parametrize("case", SSD_CASES)
def test_ssd_that_could_fetch_or_read_elsewhere_is_refused(case, folder, tmp_path, server):
    old, new, words = SSD_CASES[case]
    edit(folder / SSD, old, new.replace("{url}", server))
    Requests.seen.clear()
    refused(run_osp(folder, tmp_path, "--ssp"), tmp_path, *words)
    assert Requests.seen == []


def test_an_osp_model_description_beside_the_fmus_is_refused(folder, tmp_path, server):
    """libcosim reads X_OspModelDescription.xml beside an FMU with a reader that fetches."""
    (folder / "Crane_OspModelDescription.xml").write_text(
        f'{DECL}\n<!DOCTYPE x SYSTEM "{server}/m.dtd">\n'
        '<OspModelDescription xmlns="https://open-simulation-platform.com/OspModelDescription/1.0.0">'
        "<UnitDefinitions/><VariableGroups/></OspModelDescription>\n"
    )
    Requests.seen.clear()
    refused(run_osp(folder, tmp_path), tmp_path, "Crane_OspModelDescription.xml")
    assert Requests.seen == []


def test_xml_in_another_encoding_is_refused(folder, tmp_path):
    text = (folder / OSP).read_text()
    (folder / OSP).write_bytes(text.replace("utf-8", "utf-16").encode("utf-16"))
    refused(run_osp(folder, tmp_path), tmp_path, OSP, "UTF-8")
    (folder / OSP).write_text(text.replace("utf-8", "ISO-8859-1"))
    refused(run_osp(folder, tmp_path), tmp_path, OSP, "encoding")


# ---- FMU sources and the FMUs' sha256 -----------------------------------------------------------


def elsewhere(tmp: Path, fmu_dir: Path) -> Path:
    """A real Crane.fmu outside the folder (the one a hostile source would load)."""
    other = tmp / "elsewhere"
    other.mkdir(exist_ok=True)
    return Path(shutil.copyfile(fmu_dir / "Crane.fmu", other / "Crane.fmu"))


@pytest.mark.parametrize(
    "source",
    [
        "{abs}",
        "../elsewhere/Crane.fmu",
        "file://{abs}",
        "file:Crane.fmu",
        "%2E%2E/elsewhere/Crane.fmu",
        "sub/Crane.fmu",
        "./Crane.fmu",
        "Crane.fmu/",
        "..\\elsewhere\\Crane.fmu",
    ],
)
def test_a_source_outside_the_folder_is_refused(source, folder, tmp_path, fmu_dir):
    target = elsewhere(tmp_path, fmu_dir)
    (folder / "sub").mkdir()
    shutil.copyfile(target, folder / "sub" / "Crane.fmu")
    value = source.replace("{abs}", str(target))
    edit(folder / OSP, 'source="Crane.fmu"', f'source="{value}"')
    refused(run_osp(folder, tmp_path), tmp_path, OSP, "source", "crane")


def test_an_ssd_source_outside_the_folder_is_refused(folder, tmp_path, fmu_dir):
    target = elsewhere(tmp_path, fmu_dir)
    edit(folder / SSD, 'source="Crane.fmu"', f'source="{target}"')
    refused(run_osp(folder, tmp_path, "--ssp"), tmp_path, SSD, "source")


def test_an_fmu_that_is_a_symlink_is_refused(folder, tmp_path, fmu_dir):
    (folder / "Crane.fmu").unlink()
    (folder / "Crane.fmu").symlink_to(elsewhere(tmp_path, fmu_dir))
    refused(run_osp(folder, tmp_path), tmp_path, "Crane.fmu", "symlink")


def test_a_source_the_export_did_not_write_is_refused(folder, tmp_path):
    shutil.copyfile(folder / "Crane.fmu", folder / "Other.fmu")
    edit(folder / OSP, 'source="Crane.fmu"', 'source="Other.fmu"')
    refused(run_osp(folder, tmp_path), tmp_path, "Other.fmu", "mtaps-export.json")


def test_a_missing_fmu_is_refused(folder, tmp_path):
    (folder / "Crane.fmu").unlink()
    refused(run_osp(folder, tmp_path), tmp_path, "Crane.fmu", "not found")


def swapped_crane(folder: Path) -> None:
    """Crane.fmu with one more documentation file: a valid FMU with another sha256."""
    with zipfile.ZipFile(folder / "Crane.fmu", "a") as zf:
        zf.writestr("documentation/swapped.txt", "a rebuilt crane")


def test_an_fmu_other_than_the_exported_one_is_refused(folder, tmp_path):
    swapped_crane(folder)
    refused(run_osp(folder, tmp_path), tmp_path, "Crane.fmu", "sha256", "--allow-swapped-fmus")


def test_an_fmu_swapped_on_purpose_runs_and_the_manifest_says_so(folder, tmp_path):
    swapped_crane(folder)
    manifest = ran(run_osp(folder, tmp_path, "--allow-swapped-fmus"), tmp_path)
    info = json.loads((folder / INFO).read_text())
    assert manifest["fmus_swapped"] == [
        {
            "fmu": "Crane.fmu",
            "exported_sha256": info["fmus"]["Crane.fmu"],
            "loaded_sha256": manifest["files"]["Crane.fmu"],
        }
    ]
    assert manifest["files"]["Crane.fmu"] != info["fmus"]["Crane.fmu"]


def test_a_swapped_fmu_is_still_vetted(folder, tmp_path):
    (folder / "Crane.fmu").write_bytes(b"PK\x05\x06" + b"\0" * 18)
    refused(run_osp(folder, tmp_path, "--allow-swapped-fmus"), tmp_path, "Crane.fmu", "refused")


def test_a_swapped_crane_without_the_outputs_the_metrics_need_is_refused(folder, tmp_path):
    shutil.copyfile(folder / "ShipMotion.fmu", folder / "Crane.fmu")
    refused(run_osp(folder, tmp_path, "--allow-swapped-fmus"), tmp_path, "crane", "theta1")


def test_an_export_without_fmu_hashes_is_refused(folder, tmp_path):
    info = json.loads((folder / INFO).read_text())
    del info["fmus"]
    info["format"] = 1
    (folder / INFO).write_text(json.dumps(info))
    refused(run_osp(folder, tmp_path), tmp_path, INFO, "format", "export the scenario again")


# ---- times, initial values, mtaps-export.json -------------------------------------------------


@pytest.mark.parametrize(
    ("old", "new", "words"),
    [
        ("<BaseStepSize>0.01<", "<BaseStepSize>1e-12<", ("BaseStepSize", "1e-12")),
        ("<BaseStepSize>0.01<", "<BaseStepSize>0<", ("BaseStepSize",)),
        ("<BaseStepSize>0.01<", "<BaseStepSize>-0.01<", ("BaseStepSize",)),
        ("<BaseStepSize>0.01<", "<BaseStepSize>NaN<", ("BaseStepSize", "finite")),
        ("<BaseStepSize>0.01<", "<BaseStepSize>INF<", ("BaseStepSize", "finite")),
        ("<BaseStepSize>0.01<", "<BaseStepSize>1e400<", ("BaseStepSize", "range")),
        ("<BaseStepSize>0.01<", "<BaseStepSize>0x1p-7<", ("BaseStepSize", "decimal")),
        ("<BaseStepSize>0.01<", "<BaseStepSize>0.01000000001<", ("BaseStepSize", "nanosec")),
        ("<BaseStepSize>0.01<", "<BaseStepSize>1e7<", ("BaseStepSize",)),
        (f"<EndTime>{STOP}<", "<EndTime>1e300<", ("EndTime",)),
        (f"<EndTime>{STOP}<", "<EndTime>NaN<", ("EndTime",)),
        (f"<EndTime>{STOP}<", "<EndTime>0<", ("EndTime",)),
        (f"<EndTime>{STOP}<", "<EndTime>0.205<", ("EndTime", "whole number")),
        (f"<EndTime>{STOP}<", "<EndTime>1000000<", ("steps",)),  # 1e8 steps
        ("<StartTime>0.0<", "<StartTime>5.0<", ("StartTime",)),
        ("<Algorithm>fixedStep<", "<Algorithm>ecco<", ("Algorithm",)),
    ],
)
def test_bad_times_are_refused(old, new, words, folder, tmp_path):
    edit(folder / OSP, old, new)
    refused(run_osp(folder, tmp_path), tmp_path, OSP, *words)


@pytest.mark.parametrize(
    ("old", "new", "words"),
    [
        ('baseStepSize="0.01"', 'baseStepSize="1e-12"', ("baseStepSize",)),
        (f'stopTime="{STOP}"', 'stopTime="NaN"', ("stopTime",)),
        ('startTime="0.0"', 'startTime="-3"', ("startTime",)),
    ],
)
def test_bad_ssd_times_are_refused(old, new, words, folder, tmp_path):
    edit(folder / SSD, old, new)
    refused(run_osp(folder, tmp_path, "--ssp"), tmp_path, SSD, *words)


def initial(variable: str, kind: str, value: str) -> str:
    return f'<InitialValue variable="{variable}"><{kind} value="{value}"/>'


@pytest.mark.parametrize(
    ("old", "new", "words"),
    [
        (("tension_0_1", "Real", "30.0"), "NaN", ("crane.tension_0_1", "finite")),
        (("F_s_1", "Real", "30.0"), "NaN", ("controller.F_s_1", "finite")),
        (("roll_period", "Real", "6.0"), "INF", ("ship.roll_period",)),
        (("roll_period", "Real", "6.0"), "-inf", ("ship.roll_period",)),
        (("roll_period", "Real", "6.0"), "1e400", ("ship.roll_period", "range")),
        (("roll_period", "Real", "6.0"), "0", ("ship.roll_period", "range [0.01, 1e+06]")),
        (("F_s_1", "Real", "30.0"), "-1", ("controller.F_s_1", "range [0, 1e+08]")),
        (("taglines", "Integer", "1"), "99999999999", ("crane.taglines", "integer")),
        (("taglines", "Integer", "1"), "1.5", ("crane.taglines", "integer")),
        (("plant_overrides", "String", ""), "x" * 70000, ("crane.plant_overrides", "String")),
    ],
)
def test_bad_initial_values_are_refused(old, new, words, folder, tmp_path):
    variable, kind, value = old
    edit(folder / OSP, initial(variable, kind, value), initial(variable, kind, new))
    refused(run_osp(folder, tmp_path), tmp_path, OSP, *words)


def test_an_initial_value_of_another_type_or_variable_is_refused(folder, tmp_path):
    edit(folder / OSP, initial("F_s_1", "Real", "30.0"), initial("F_s_1", "Integer", "30"))
    refused(run_osp(folder, tmp_path), tmp_path, OSP, "F_s_1", "Real")
    edit(folder / OSP, initial("F_s_1", "Integer", "30"), initial("F_s_x", "Real", "30"))
    refused(run_osp(folder, tmp_path), tmp_path, OSP, "F_s_x", "no parameter")


def test_a_value_an_fmu_refuses_at_set_up_is_one_line(folder, tmp_path):
    """The positioner refuses delta_1 >= F_s_1 when initialisation ends; libcosim then ends
    its process (std::terminate): the child's, not mtaps'; nothing is left in TMPDIR."""
    edit(folder / OSP, initial("delta_1", "Real", "15.0"), initial("delta_1", "Real", "40.0"))
    line = refused(run_osp(folder, tmp_path), tmp_path, OSP, "could not set the system up")
    assert "delta" in line


def test_a_crane_value_refused_at_the_first_step_is_one_line(folder, tmp_path):
    edit(folder / OSP, initial("config", "Integer", "0"), initial("config", "Integer", "7"))
    refused(run_osp(folder, tmp_path), tmp_path, OSP, "config = 7")


@pytest.mark.parametrize(
    ("old", "new", "words"),
    [
        ('"band_deg": 0.5', '"band_deg": NaN', ("NaN",)),
        ('"band_deg": 0.5', '"band_deg": Infinity', ("Infinity",)),
        ('"band_deg": 0.5', '"band_deg": 1e400', ("band_deg",)),
        ('"band_deg": 0.5', '"band_deg": -1', ("band_deg", "(0, 90]")),
        ('"band_deg": 0.5', '"band_deg": 1000', ("band_deg", "(0, 90]")),
        ('"band_deg": 0.5', '"band_deg": "0.5"', ("band_deg", "number")),
        ('"window_s": 60.0', '"window_s": 0', ("window_s",)),
        ('"window_s": 60.0', '"window_s": 1e308', ("window_s",)),
        ('"stability_dwell_s": 5.0', '"stability_dwell_s": -1', ("stability_dwell_s",)),
        ('"slew_rad": 0.0', '"slew_rad": 100', ("slew_rad",)),
        ('"checks": []', '"checks": [{"metric": "angles_deg.theta1.max_abs", "max": 1e400}]',
         ("checks", "finite")),
        ('"checks": []', '"checks": [{"metric": "no.such.metric", "max": 1}]', ("checks",)),
        ('"checks": []', '"checks": [], "checks": []', ("twice",)),
        ('"checks": []', '"checks": ' + "[" * 100000 + "]" * 100000, ("JSON",)),
        ('"scenario_name": "rig_', '"scenario_name": "../rig_', ("scenario_name",)),
        ('"crane": "Crane.fmu"', '"crane": "Other.fmu"', ("instances",)),
        ('"crane": "Crane.fmu"', '"crane": "Crane.fmu", "crane.x": "Crane.fmu"', ("instances",)),
    ],
)  # fmt: skip
def test_bad_export_info_is_refused(old, new, words, folder, tmp_path):
    edit(folder / INFO, old, new)
    refused(run_osp(folder, tmp_path), tmp_path, INFO, *words)


# ---- events.yml -----------------------------------------------------------------------------


def event(
    time: str = "0.1",
    model: str = "crane",
    variable: str = "tension_cmd_1",
    action: str = "override",
    value: str | None = "30.0",
    end: str = STOP,
) -> str:
    """An events.yml of one event (what export-osp writes), with one field changed."""
    lines = [f"end: {end}", "events:", f"  - time: {time}", f"    model: {model}",
             f"    variable: {variable}", f"    action: {action}"]  # fmt: skip
    return "\n".join(lines + ([f"    value: {value}"] if value is not None else [])) + "\n"


@pytest.mark.parametrize(
    ("text", "words"),
    [
        (event(time=".nan"), ("time", "finite")),
        (event(time="1e300"), ("time",)),
        (event(time="-1"), ("time",)),
        (event(end="1e300"), ("end",)),
        (event(model="nope"), ("nope",)),
        (event(variable="nope"), ("nope",)),  # libcosim dereferenced a missing variable
        (event(model="controller", variable="F_s_1", value="20.0"), ("F_s_1", "fixed")),
        (event(action="bias"), ("bias",)),
        (event(value="abc"), ("value",)),
        (event(value="1e400"), ("value",)),
        (event(value=None), ("value",)),
        (event(value="*a"), ("*a",)),
        ("a: &a [1, 1, 1]\nb: [*a, *a, *a]\n" + event(), ("a: &a",)),
        ("end: 0.2\nevents: [{time: 0.1, model: crane}]\n", ("events: [",)),
        (event().replace("value: 30.0", "value: !!binary AAAA"), ("!!binary",)),
        (event().replace("    action", "    defaults: x\n    action"), ("defaults",)),
    ],
)
def test_bad_events_are_refused(text, words, folder, tmp_path):
    (folder / "events.yml").write_text(text)
    refused(run_osp(folder, tmp_path), tmp_path, "events.yml", *words)


def test_a_nan_input_override_is_still_run(folder, tmp_path):
    """A NaN input override is a dropout the master's events allow: it runs (the crane's step
    then fails: exit 1, the rows so far written)."""
    (folder / "events.yml").write_text(event(time="0.1", value=".nan"))
    proc = run_osp(folder, tmp_path)
    assert proc.returncode == 1, proc.stderr
    assert "partial results (10 steps)" in proc.stderr and "Traceback" not in proc.stderr
    assert list((tmp_path / "tmp").iterdir()) == []


# ---- huge and special files -------------------------------------------------------------------


def sparse(path: Path, size: int) -> None:
    with open(path, "wb") as f:
        f.truncate(size)


@pytest.mark.parametrize(
    ("name", "size"),
    [
        ("big.bin", 3 << 30),  # MemoryError when every file was read whole
        (OSP, 5 << 20),
        (INFO, 2 << 20),
        ("events.yml", 2 << 20),
        ("Crane.fmu", 100 << 20),
    ],
)
def test_huge_files_are_refused(name, size, folder, tmp_path):
    sparse(folder / name, size)
    refused(run_osp(folder, tmp_path), tmp_path, name, "MiB")


def test_a_huge_padded_system_file_is_refused(folder, tmp_path):
    edit(folder / OSP, DECL, DECL + "<!--" + " " * (5 << 20) + "-->")
    refused(run_osp(folder, tmp_path), tmp_path, OSP, "MiB")


def test_too_many_elements_are_refused(folder, tmp_path):
    edit(folder / OSP, "  <Connections>", "  <Connections>" + "<VariableConnection/>" * 150000)
    refused(run_osp(folder, tmp_path), tmp_path, OSP, "elements")


SPECIAL: dict[str, Callable[[Path], None]] = {
    "FIFO": lambda p: os.mkfifo(p),
    "symlink": lambda p: p.symlink_to("/dev/zero"),
    "symlink to a file": lambda p: p.symlink_to("/etc/hostname"),
}


@pytest.mark.parametrize("kind", SPECIAL)
def test_special_files_in_the_folder_are_refused(kind, folder, tmp_path):
    SPECIAL[kind](folder / "notes.txt")
    refused(run_osp(folder, tmp_path), tmp_path, "notes.txt", kind.split()[0])


def test_a_folder_with_too_many_entries_is_refused(folder, tmp_path):
    for n in range(300):
        (folder / f"f{n}.txt").write_text("x")
    refused(run_osp(folder, tmp_path), tmp_path, "more than 256 entries")


def test_results_into_a_folder_that_cannot_be_made_are_refused(folder, tmp_path):
    (tmp_path / "file").write_text("x")
    proc = mtaps(tmp_path, "run-osp", folder, "--out", tmp_path / "file" / "out", "--quiet")
    refused(proc, tmp_path, "--out")


# ---- export-osp into a folder it cannot create -------------------------------------------------


@pytest.mark.parametrize("where", ["under a file", "/dev/null", "name too long"])
def test_export_into_a_folder_it_cannot_create_is_one_line(where, fmu_dir, tmp_path):
    (tmp_path / "file").write_text("x")
    out = {
        "under a file": tmp_path / "file" / "out",
        "/dev/null": Path("/dev/null/out"),
        "name too long": tmp_path / ("d" * 300) / "out",
    }[where]
    proc = mtaps(tmp_path, "export-osp", SCENARIO, out, "--fmus", fmu_dir)
    refused(proc, tmp_path, "cannot write the export", command="export-osp")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "tmp"]


# ---- the child process: a crash, a hang, Ctrl-C ---------------------------------------------


def start_long_run(folder: Path, tmp: Path) -> tuple[subprocess.Popen, Path]:
    """run-osp of a 600 s run (about a minute), started; returns once libcosim has unpacked
    the FMUs in the child's private TMPDIR and 3 s more (it is stepping then)."""
    import time

    edit(folder / OSP, f"<EndTime>{STOP}</EndTime>", "<EndTime>600.0</EndTime>")
    tmpdir = tmp / "tmp"
    tmpdir.mkdir()
    env = {**os.environ, "PYTHONPATH": str(REPO), "TMPDIR": str(tmpdir)}
    cmd = [sys.executable, "-m", "orchestrator.cli", "run-osp", str(folder), "--out",
           str(tmp / "out"), "--quiet"]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)  # fmt: skip
    deadline = time.monotonic() + 120
    while not list(tmpdir.glob("mtaps-run-osp-*/tmp/libcosim_*")):
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.1)
    time.sleep(3.0)
    assert proc.poll() is None
    return proc, tmpdir


def child_of(pid: int) -> int:
    children = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    assert len(children) == 1, children
    return int(children[0])


def test_a_child_that_dies_mid_run_is_one_line(folder, tmp_path):
    """An FMU that crashes the host mid-run (here: the child killed): one line, exit 1, the
    manifest says how far it got, TMPDIR empty."""
    import signal

    proc, tmpdir = start_long_run(folder, tmp_path)
    os.kill(child_of(proc.pid), signal.SIGKILL)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 1, stderr
    assert len(stderr.strip().splitlines()) == 1 and "SIGKILL" in stderr, stderr
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert manifest["partial"] and manifest["error_kind"] == "crash"
    assert 0 < manifest["steps_done"] < 60000
    assert list(tmpdir.iterdir()) == []


def test_ctrl_c_stops_the_child_and_keeps_the_rows(folder, tmp_path):
    import signal

    import pandas as pd

    proc, tmpdir = start_long_run(folder, tmp_path)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr and "Traceback" not in stderr, stderr
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    rows = pd.read_csv(tmp_path / "out" / "timeseries.csv")
    assert manifest["error_kind"] == "interrupted"
    assert len(rows) == manifest["steps_done"] + 1 > 1
    assert list(tmpdir.iterdir()) == []


def test_a_child_that_reports_nothing_is_stopped_in_one_line(folder, tmp_path, monkeypatch, capsys):
    """The watchdog through the whole command (in this process, so the child can be a real
    one that never reports: it sleeps for ever, as a hung libcosim would): `--stall-s 0.2`
    stops it, exit 2 with one line, no results, nothing left in the temp folder. Before, the
    watchdog could not be tested without waiting 300 s (its test was flaky and removed).
    Nothing is timed. And --stall-s itself: a finite number in (0, 86400]."""
    import tempfile

    from orchestrator.cli import main
    from orchestrator.osp import isolated

    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmpdir))
    silent = (sys.executable, "-c", "import time\nwhile True:\n    time.sleep(60)")
    monkeypatch.setattr(isolated, "CHILD_COMMAND", silent)
    argv = ["run-osp", str(folder), "--out", str(tmp_path / "out"), "--quiet"]
    for value, phrase in (
        ("0.2", "libcosim could not set the system up: no progress for 0.2 s: libcosim or an "
                "FMU hangs (the process was killed)"),
        ("nan", "--stall-s must be a number in (0, 86400] s, got nan"),
        ("0", "--stall-s must be a number in (0, 86400] s, got 0.0"),
    ):  # fmt: skip
        status = main([*argv, "--stall-s", value])
        out, err = capsys.readouterr()
        assert status == 2, out + err
        assert err.count("\n") == 1 and err.startswith("mtaps run-osp: error: "), err
        assert phrase in err and "Traceback" not in err, err
        assert not (tmp_path / "out").exists() and list(tmpdir.iterdir()) == []
