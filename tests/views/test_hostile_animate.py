"""`mtaps animate` on hostile results folders and options: non-finite or absurd coordinates,
times that do not increase, a manifest that is not what `mtaps run` writes, absurd --fps,
--dpi, --speed and frame counts, an --out it cannot write: each one line naming the file,
key or option and its range, exit 2, and no file written (no 0-byte GIF, no partial file)."""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

from orchestrator.cli import main
from orchestrator.run import run_scenario
from orchestrator.scenario.reader import load_scenario
from orchestrator.views.animate import RenderOptions, render
from orchestrator.views.geometry import GeometryError
from tests.conftest import REPO, run_mtaps

WITH = REPO / "scenarios/paper/table5_condition_1_with.toml"


@pytest.fixture(scope="module")
def recorded(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 0.3 s run of the rig's beam in the ASPD, with its geometry."""
    out = tmp_path_factory.mktemp("hostile_animate") / "run"
    sc = load_scenario(WITH, fmu_dir)
    assert run_scenario(sc, out, stop=0.3, progress=False, record_geometry=True).error is None
    return out


def clone(recorded: Path, tmp_path: Path, edit_csv: Callable | None = None, **meta) -> Path:
    """A copy of the run, its geometry.csv edited (lines -> lines) and its manifest's
    "geometry" entry updated with `meta` (a `manifest` keyword replaces the whole file)."""
    folder = tmp_path / "run"
    shutil.copytree(recorded, folder)
    if edit_csv is not None:
        lines = (folder / "geometry.csv").read_text().splitlines()
        (folder / "geometry.csv").write_text("\n".join(edit_csv(lines)) + "\n")
    manifest = json.loads((folder / "manifest.json").read_text())
    if "manifest" in meta:
        (folder / "manifest.json").write_text(meta.pop("manifest"))
    elif meta:
        manifest["geometry"].update(meta)
        (folder / "manifest.json").write_text(json.dumps(manifest))
    return folder


def cell(column: str, value: str, row: int = 1) -> Callable[[list[str]], list[str]]:
    def edit(lines: list[str]) -> list[str]:
        i = lines[0].split(",").index(column)
        cells = lines[row].split(",")
        cells[i] = value
        lines[row] = ",".join(cells)
        return lines

    return edit


def refused(capsys, *argv: object) -> str:
    """`mtaps animate ARGV` in this process: exit 2 and one line on stderr (returned)."""
    code = main(["animate", *map(str, argv), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mtaps animate: error: "), err
    return lines[0].removeprefix("mtaps animate: error: ")


def no_files(folder: Path) -> bool:
    return not any(folder.glob("*.gif")) and not any(folder.glob(".*partial*"))


@pytest.mark.parametrize(
    "edit,message",
    [
        (cell("D_x", "inf"), "row 2: D_x: must be a finite number within +-10000 m, got inf"),
        # a point the axis limits do not read: drawn with exit 0 before
        (
            cell("attach_1_y", "-inf", 3),
            "row 4: attach_1_y: must be a finite number within +-10000 m, got -inf",
        ),
        (
            cell("hoist_end_z", "nan"),
            "row 2: hoist_end_z: must be a finite number within +-10000 m, got nan",
        ),
        (
            cell("O1_x", "1e300"),
            "row 2: O1_x: must be a finite number within +-10000 m, got 1e+300",
        ),
        (
            cell("beam_top_x", "inf"),
            "row 2: beam_top_x: must be a finite number within +-10000 m, got inf",
        ),
        (cell("tension_2", "nan"), "row 2: tension_2: must be a finite number, got nan"),
        (cell("time", "nan"), "row 2: time must be finite and increase row by row, got nan"),
        (
            lambda lines: [lines[0], *lines[1:][::-1]],
            "row 3: time must be finite and increase row by row, got 0.29",
        ),
        (
            lambda lines: [lines[0], lines[1], lines[1]],
            "row 3: time must be finite and increase row by row, got 0.0",
        ),
        (lambda lines: [lines[0]], "no rows; record it with"),
    ],
)
def test_a_geometry_file_with_bad_numbers_is_one_line(recorded, tmp_path, capsys, edit, message):
    folder = clone(recorded, tmp_path, edit)
    line = refused(capsys, folder, "--out", tmp_path / "x.gif", "--dpi", 20)
    assert line == f"{folder / 'geometry.csv'}: {message}" or (
        message.startswith("no rows") and message in line
    ), line
    assert no_files(tmp_path)


@pytest.mark.parametrize(
    "meta,message",
    [
        ({"manifest": "[1, 2]"}, "manifest.json: not a JSON object"),
        ({"manifest": "{"}, "manifest.json: not valid JSON: "),
        ({"manifest": "[" * 100_000}, "manifest.json: not valid JSON: "),
        (
            {"manifest": '{"geometry": [1, 2]}'},
            "manifest.json: geometry: must be a JSON object, got [1, 2]",
        ),
        (
            {"tension_bands_N": "abc"},
            "manifest.json: geometry.tension_bands_N: must be 4 "
            "bands [low, high] N (low < high) or null, got 'abc'",
        ),
        (
            {"tension_bands_N": [[1, "x"], None, None, None]},
            "geometry.tension_bands_N: must be 4 bands",
        ),
        ({"tension_bands_N": [[15.0, 45.0]]}, "geometry.tension_bands_N: must be 4 bands"),
        ({"tension_bands_N": [[45.0, 15.0], None, None, None]}, "(low < high)"),
        (
            {"aspd_half_width_m": "wide"},
            "geometry.aspd_half_width_m: must be a number in [0, 100] m, got 'wide'",
        ),
        (
            {"aspd_half_width_m": 1e308},
            "geometry.aspd_half_width_m: must be a number in [0, 100] m, got 1e+308",
        ),
        ({"suspension": "rope"}, "geometry.suspension: must be one of hook, aspd, got 'rope'"),
        ({"payload": None}, "geometry.payload: must be one of sbp, regular, none, got None"),
        ({"taglines_attached": "yes"}, "geometry.taglines_attached: must be true or false"),
    ],
)
def test_a_manifest_that_is_not_what_run_writes_is_one_line(
    recorded, tmp_path, capsys, meta, message
):
    folder = clone(recorded, tmp_path, **meta)
    line = refused(capsys, folder, "--out", tmp_path / "x.gif", "--dpi", 20)
    assert line.startswith(str(folder / "manifest.json")) and message in line, line
    assert len(line) < 400 and no_files(tmp_path)


def test_a_scenario_name_that_is_not_a_name_is_one_line(recorded, tmp_path, capsys):
    folder = clone(recorded, tmp_path)
    manifest = json.loads((folder / "manifest.json").read_text())
    for name in ([1], "x" * 100_000, "a\nb"):
        (folder / "manifest.json").write_text(json.dumps({**manifest, "scenario_name": name}))
        line = refused(capsys, folder, "--out", tmp_path / "x.gif", "--dpi", 20)
        assert "manifest.json: scenario_name: must be a name of 1 to 100 printable" in line
        assert len(line) < 500 and no_files(tmp_path)


def test_files_that_are_not_regular_files_are_refused_without_waiting(recorded, tmp_path):
    """A FIFO as manifest.json blocked `mtaps animate` for ever; a FIFO or /dev/zero as
    geometry.csv is refused too (a subprocess: a hang fails at the timeout)."""
    folder = clone(recorded, tmp_path)
    (folder / "manifest.json").unlink()
    os.mkfifo(folder / "manifest.json")
    proc = run_mtaps("animate", folder, "--out", tmp_path / "x.gif", timeout=120)
    assert proc.returncode == 2 and proc.stderr.strip() == (
        f"mtaps animate: error: {folder / 'manifest.json'}: not a regular file"
    ), proc.stderr
    other = clone(recorded, tmp_path / "b")
    (other / "geometry.csv").unlink()
    (other / "geometry.csv").symlink_to("/dev/zero")
    with pytest.raises(GeometryError, match=r"geometry\.csv: not a regular file"):
        render([other], tmp_path / "x.gif", RenderOptions(dpi=20))
    assert no_files(tmp_path)


@pytest.mark.parametrize(
    "options,message",
    [
        (("--fps", "1e9"), "--fps must be a number in (0, 100], got 1000000000.0"),
        (("--fps", "nan"), "--fps must be a number in (0, 100], got nan"),
        (("--dpi", "1e6"), "--dpi must be a number in [10, 600], got 1000000.0"),
        (("--dpi", "0.001"), "--dpi must be a number in [10, 600], got 0.001"),
        (
            ("--speed", "1e-300"),
            "--fps 10 / --speed 1e-300: 3e+300 frames, more than the 36000 a render may have",
        ),
        (("--fps", "100", "--speed", "1e-6"), "--fps 100 / --speed 1e-06: 3e+07 frames"),
        (("--start", "nan"), "--start must be a finite number of seconds, got nan"),
        (("--end", "inf"), "--end must be a finite number of seconds, got inf"),
    ],
)
def test_absurd_options_are_one_line_before_anything_is_drawn(
    recorded, tmp_path, capsys, options, message
):
    line = refused(capsys, recorded, "--out", tmp_path / "x.gif", *options)
    assert line.startswith(message), line
    assert no_files(tmp_path)


def test_too_many_panels_or_pixels_are_refused(recorded, tmp_path, capsys):
    line = refused(capsys, *([recorded] * 13), "--out", tmp_path / "x.gif", "--dpi", 10)
    assert line == "13 results folders: at most 12 panels side by side are drawn"
    line = refused(capsys, *([recorded] * 6), "--out", tmp_path / "x.gif", "--dpi", 600)
    assert line == (
        "--dpi 600: 6 panel(s) would be 17760x2400 px, more than the 40 Mpx a frame may have "
        "(lower --dpi)"
    )
    assert no_files(tmp_path)


def test_an_out_it_cannot_write_is_one_line_and_no_file(recorded, tmp_path, capsys):
    """Under a regular file, where nothing can be created, onto a folder: before any frame
    is drawn; nothing is left beside it."""
    (tmp_path / "file").write_text("")
    (tmp_path / "dir.gif").mkdir()
    cases = {
        tmp_path / "file" / "x.gif": f"--out {tmp_path / 'file' / 'x.gif'}: {tmp_path / 'file'} "
        "is not a folder",
        Path("/proc/x.gif"): "--out /proc/x.gif: cannot write there: ",
        tmp_path / "dir.gif": f"--out {tmp_path / 'dir.gif'}: is a folder; name a .gif file",
    }
    for out, message in cases.items():
        line = refused(capsys, recorded, "--out", out, "--dpi", 20)
        assert line.startswith(message), line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dir.gif", "file"]
    assert not any((tmp_path / "dir.gif").iterdir())


def test_a_render_writes_its_file_whole_and_nothing_beside_it(recorded, tmp_path):
    info = render([recorded], tmp_path / "x.gif", RenderOptions(fps=10, dpi=20))
    assert info.frames == 4 and sorted(p.name for p in tmp_path.iterdir()) == ["x.gif"]
    mode = (tmp_path / "x.gif").stat().st_mode & 0o777
    umask = os.umask(0)
    os.umask(umask)
    assert mode == 0o666 & ~umask  # as a file opened for writing would be
