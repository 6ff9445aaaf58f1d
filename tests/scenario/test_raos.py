"""raos.csv: read into SI, every bad file refused naming file, line and column, and the RAO at
a heading interpolated around the circle on the complex amplitude."""

from __future__ import annotations

import cmath
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from orchestrator.scenario.raos import DOFS, MAX_FREQUENCIES, RaoError, parse_raos, read_raos

DEG = math.pi / 180.0
REPO = Path(__file__).resolve().parents[2]
HEADER = "frequency_rad_s,dof,heading_deg,amplitude,phase_deg"


def table(rows: list[tuple], header: str = HEADER) -> str:
    return "\n".join([header, *(",".join(str(x) for x in r) for r in rows)]) + "\n"


def grid(headings=(90, 180), omegas=(0.3, 0.6, 1.2), amp=lambda h, d, w: 0.01, phase=None):
    phase = phase or (lambda h, d, w: 0.0)
    return [(w, d, h, amp(h, d, w), phase(h, d, w)) for h in headings for d in DOFS for w in omegas]


def refused(text: str, tmp_path: Path) -> list[str]:
    path = tmp_path / "raos.csv"
    path.write_text(text)
    with pytest.raises(RaoError) as err:
        read_raos(path)
    assert all(str(path) in p for p in err.value.problems), err.value.problems
    return err.value.problems


def test_a_table_reads_into_si_with_its_sha256(tmp_path):
    text = (
        "# a comment, then the header\n"
        "period_s, dof, heading_deg, amplitude_deg_per_m, phase_rad\n"
        + "\n".join(
            f"{t},{d},90,{a},{p}"
            for t in (10.0, 5.0)
            for d, a, p in (("Roll", 2.0, 0.5), ("pitch", 0.5, -1.0), ("HEAVE", 0.9, 0.1))
        )
        + "\n"
    )
    path = tmp_path / "raos.csv"
    path.write_bytes(text.encode())
    t = read_raos(path)
    assert t.omega.tolist() == pytest.approx([2 * math.pi / 10, 2 * math.pi / 5])
    assert t.headings.tolist() == pytest.approx([90 * DEG])
    # roll and pitch from deg/m to rad/m; heave stays m/m
    assert t.amp[0, :, 0].tolist() == pytest.approx([2.0 * DEG, 0.5 * DEG, 0.9])
    assert t.phase[0, :, 1].tolist() == pytest.approx([0.5, -1.0, 0.1])
    import hashlib

    assert t.sha256 == hashlib.sha256(text.encode()).hexdigest()


def test_hz_and_rad_per_s_give_the_same_table():
    rows = grid()
    hz = [(r[0] / (2 * math.pi), *r[1:]) for r in rows]
    a = parse_raos(table(rows), "a.csv")
    b = parse_raos(table(hz, HEADER.replace("frequency_rad_s", "frequency_hz")), "b.csv")
    assert np.allclose(a.omega, b.omega) and np.array_equal(a.amp, b.amp)


@pytest.mark.parametrize(
    "text,expect",
    [
        (table([(0.3, "roll", 90, "abc", 0)]), ":2: amplitude: must be a number, got 'abc'"),
        (table([(0.3, "roll", 90, "nan", 0)]), ":2: amplitude: must be finite, got 'nan'"),
        (table([(0.3, "roll", 90, 0.1, "inf")]), ":2: phase_deg: must be finite"),
        (table([(0.3, "roll", 90, -0.1, 0)]), ":2: amplitude: must be >= 0"),
        (table([(0.3, "sway", 90, 0.1, 0)]), ":2: dof: must be one of roll, pitch, heave"),
        (table([(0.0, "roll", 90, 0.1, 0)]), ":2: frequency_rad_s: must be > 0"),
        (table([(0.3, "roll", 360, 0.1, 0)]), ":2: heading_deg: must be in [0, 360)"),
        (table([(0.3, "roll", 90, 0.1)]), ":2: 4 values, but the header (line 1) has 5"),
        ("", "empty"),
        (HEADER + "\n", "no RAO rows under the header"),
        (table([], HEADER.replace("amplitude", "amplitud")), "unknown column 'amplitud'"),
        (table([], HEADER + ",period_s"), "needs exactly one of frequency_rad_s"),
        (table([], "dof,heading_deg,amplitude,phase_deg"), "(has none)"),
    ],
    ids=["text", "nan", "inf", "negative", "dof", "zero-freq", "heading-360", "short-row",
         "empty", "no-rows", "unknown-column", "two-frequency-columns", "no-frequency-column"],
)  # fmt: skip
def test_a_bad_cell_or_header_is_named_by_file_line_and_column(tmp_path, text, expect):
    problems = refused(text, tmp_path)
    assert any(expect in p for p in problems), problems


def test_every_problem_is_listed_at_once(tmp_path):
    rows = grid()
    rows[1] = (0.6, "roll", 90, "x", 0)
    rows[4] = (0.6, "pitch", 90, 0.1, "y")
    problems = refused(table(rows), tmp_path)
    assert len(problems) == 2
    assert ":3: amplitude:" in problems[0] and ":6: phase_deg:" in problems[1]


def test_a_duplicate_row_names_both_lines(tmp_path):
    rows = grid()
    rows.append(rows[0])
    [problem] = refused(table(rows), tmp_path)
    assert f":{len(rows) + 1}: repeats line 2 (roll at frequency_rad_s 0.3, heading 90 deg)" in (
        problem
    )


def test_a_missing_dof_or_frequency_at_a_heading_is_named(tmp_path):
    rows = [r for r in grid() if not (r[2] == 180 and r[1] == "heave")]
    [problem] = refused(table(rows), tmp_path)
    assert "heading 180 deg has no heave rows" in problem
    rows = [r for r in grid() if not (r[2] == 90 and r[1] == "pitch" and r[0] == 0.6)]
    [problem] = refused(table(rows), tmp_path)
    assert "heading 90 deg, pitch: no row at frequency_rad_s 0.6" in problem


def test_more_frequencies_than_the_fmu_takes_is_refused(tmp_path):
    omegas = [0.1 + 0.01 * k for k in range(MAX_FREQUENCIES + 1)]
    problems = refused(table(grid(headings=(90,), omegas=omegas)), tmp_path)
    assert any(
        f"{MAX_FREQUENCIES + 1} frequencies; ShipMotion takes at most 64" in p for p in problems
    )
    parse_raos(table(grid(headings=(90,), omegas=omegas[:-1])), "ok.csv")  # 64 is fine


def test_one_frequency_is_refused(tmp_path):
    problems = refused(table(grid(omegas=(0.5,))), tmp_path)
    assert any("at least 2" in p for p in problems)


def test_a_file_that_is_not_there_or_not_text(tmp_path):
    with pytest.raises(RaoError, match="file not found"):
        read_raos(tmp_path / "nope.csv")
    (tmp_path / "bin.csv").write_bytes(b"\xff\xfe\x00bad")
    with pytest.raises(RaoError, match="not UTF-8"):
        read_raos(tmp_path / "bin.csv")


def test_many_problems_are_capped(tmp_path):
    rows = [(0.3 + k, "roll", 90, "x", 0) for k in range(30)]
    problems = refused(table(rows), tmp_path)
    assert len(problems) == 21 and problems[-1].endswith("and 10 more problems")


# ---- interpolation in heading ---------------------------------------------------------------


def _complex(amp: float, phase_deg: float) -> complex:
    return amp * cmath.exp(1j * phase_deg * DEG)


def test_between_headings_the_complex_amplitude_is_linear():
    # roll: 0.02 rad/m at 170 deg phase at 90 deg, 0.01 at -170 deg at 120 deg (phases 20 deg
    # apart across the branch cut: the angle interpolated as a number would pass through 0)
    amps = {90: 0.02, 120: 0.01}
    phases = {90: 170.0, 120: -170.0}
    rows = grid(
        headings=(90, 120),
        amp=lambda h, d, w: amps[h],
        phase=lambda h, d, w: phases[h],
    )
    t = parse_raos(table(rows), "t.csv")
    amp, phase = t.at_heading(100 * DEG)
    z = (2 / 3) * _complex(0.02, 170) + (1 / 3) * _complex(0.01, -170)
    assert amp[0, 0] == pytest.approx(abs(z), rel=1e-12)
    assert phase[0, 0] == pytest.approx(cmath.phase(z), rel=1e-12)
    assert abs(phase[0, 0]) > 170 * DEG  # near 180, never near 0
    # at a table heading: the table's values exactly
    amp, phase = t.at_heading(120 * DEG)
    assert amp[0, 0] == 0.01 and phase[0, 0] == pytest.approx(-170 * DEG)


def test_interpolation_wraps_around_360():
    rows = grid(headings=(0, 60, 300), amp=lambda h, d, w: {0: 0.0, 60: 0.01, 300: 0.03}[h])
    t = parse_raos(table(rows), "t.csv")
    assert t.heading_problem(330 * DEG) is None
    amp, _ = t.at_heading(330 * DEG)  # halfway from 300 to 360 (= 0)
    assert amp[0, 0] == pytest.approx(0.015)
    amp, _ = t.at_heading(15 * DEG)  # a quarter of the way from 0 to 60
    assert amp[0, 0] == pytest.approx(0.0025)
    assert t.heading_problem(180 * DEG) is not None  # 60 -> 300 is 240 deg apart


def test_a_wide_heading_gap_or_a_single_heading_is_refused():
    t = parse_raos(table(grid(headings=(0, 90, 180))), "t.csv")
    why = t.heading_problem(270 * DEG)
    assert "between the table's headings 180 and 0 deg, 180 deg apart" in why
    assert t.heading_problem(135 * DEG) is None
    one = parse_raos(table(grid(headings=(90,))), "one.csv")
    assert one.heading_problem(90 * DEG) is None
    assert "only at heading 90 deg" in one.heading_problem(100 * DEG)


def test_fmu_parameters_are_the_structured_names():
    rows = grid(amp=lambda h, d, w: 0.01 * (DOFS.index(d) + 1) + w)
    t = parse_raos(table(rows), "t.csv")
    p = t.fmu_parameters(90 * DEG)
    assert p["rao_n"] == 3
    assert [p[f"rao_omega[{k}]"] for k in (1, 2, 3)] == [0.3, 0.6, 1.2]
    assert p["rao_amp[3,2]"] == pytest.approx(0.03 + 0.6)  # heave at 0.6 rad/s
    assert set(p) == {
        "rao_n",
        *(f"rao_omega[{k}]" for k in (1, 2, 3)),
        *(f"rao_{a}[{d},{k}]" for a in ("amp", "phase") for d in (1, 2, 3) for k in (1, 2, 3)),
    }


def test_coverage():
    t = parse_raos(table(grid()), "t.csv")
    assert t.coverage_problem(0.3, 1.2, "the band") is None
    why = t.coverage_problem(0.2, 1.5, "the band")
    assert "do not cover the band 0.2-1.5 rad/s (add rows down to 0.2 and up to 1.5" in why
    assert "down to" not in t.coverage_problem(0.3, 1.5, "the band")


@settings(max_examples=200, deadline=None)
@given(
    headings=st.lists(st.integers(0, 359), min_size=1, max_size=6, unique=True),
    heading=st.floats(0, 359.999),
    amps=st.lists(st.floats(0, 1), min_size=6, max_size=6),
    phases=st.lists(st.floats(-720, 720), min_size=6, max_size=6),
)
def test_the_interpolated_rao_is_bounded_and_exact_at_the_table(headings, heading, amps, phases):
    """|RAO| between two headings never exceeds the larger of the two (a convex combination
    of complex numbers), the phase is an angle in [-pi, pi], and the table is met exactly."""
    amp_of = {h: amps[i] for i, h in enumerate(headings)}
    phase_of = {h: phases[i] for i, h in enumerate(headings)}
    rows = grid(headings=headings, amp=lambda h, d, w: amp_of[h], phase=lambda h, d, w: phase_of[h])
    t = parse_raos(table(rows), "t.csv")
    for h in headings:
        a, p = t.at_heading(h * DEG)
        assert a[0, 0] == amp_of[h]
        assert cmath.isclose(_complex(a[0, 0], p[0, 0] / DEG), _complex(amp_of[h], phase_of[h]),
                             abs_tol=1e-12)  # fmt: skip
    if t.heading_problem(heading * DEG) is None:
        a, p = t.at_heading(heading * DEG)
        assert np.all(a <= max(amps) + 1e-12) and np.all(np.abs(p) <= math.pi + 1e-12)


def test_the_example_file_reads():
    t = read_raos(REPO / "scenarios" / "raos" / "example_crane_vessel.csv")
    assert t.n_frequencies <= MAX_FREQUENCIES and len(t.headings) >= 4
    for h in range(0, 360, 5):
        assert t.heading_problem(h * DEG) is None, h


def test_the_example_file_is_the_current_default_rao():
    """example_crane_vessel.csv is make_example.py's output for ShipMotion's current default
    RAO constants (rerun the script after changing them in fmus/ship_motion/variables.toml)."""
    import importlib.util

    script = REPO / "scenarios" / "raos" / "make_example.py"
    spec = importlib.util.spec_from_file_location("make_example", script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    committed = (REPO / "scenarios" / "raos" / "example_crane_vessel.csv").read_text()
    assert committed == module.table_text(), "run python scenarios/raos/make_example.py"


# ---- hostile files: bounded time, regular files only -------------------------------------------


def _read_in_child(path: Path, timeout: float = 60.0) -> list[str]:
    """read_raos(path) in a fresh interpreter (a FIFO would block this one): its problems, or
    [] if it read the file. A hang fails the test at `timeout` instead of hanging the suite."""
    import json
    import subprocess
    import sys

    code = (
        "import json, sys\n"
        "from orchestrator.scenario.raos import RaoError, read_raos\n"
        "try:\n    read_raos(sys.argv[1]); print('[]')\n"
        "except RaoError as e:\n    print(json.dumps(e.problems))\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code, str(path)],
        capture_output=True, text=True, cwd=REPO, timeout=timeout,
        env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"},
    )  # fmt: skip
    assert proc.returncode == 0 and not proc.stderr, proc.stderr[-2000:]
    return json.loads(proc.stdout)


def test_a_fifo_or_a_device_is_refused_at_once(tmp_path):
    """A FIFO (which blocked the reader forever) and /dev/zero (read until memory ran out):
    one problem each, "not a regular file"; a folder says it is one."""
    import os

    fifo = tmp_path / "raos.csv"
    os.mkfifo(fifo)
    assert _read_in_child(fifo) == [
        f"{fifo}: not a regular file (a FIFO, socket or device is not read)"
    ]
    zero = tmp_path / "zero.csv"
    zero.symlink_to("/dev/zero")
    [problem] = _read_in_child(zero)
    assert problem == f"{zero}: not a regular file (a FIFO, socket or device is not read)"
    with pytest.raises(RaoError) as err:
        read_raos(tmp_path)
    assert err.value.problems == [f"{tmp_path}: is a folder, not a file"]


def test_a_file_over_the_size_limit_is_refused_unread(tmp_path):
    from orchestrator.scenario.raos import MAX_FILE_BYTES

    path = tmp_path / "raos.csv"
    body = table(grid())
    path.write_text(body + "#" * (MAX_FILE_BYTES - len(body)) + "\n")  # one byte too many
    with pytest.raises(RaoError) as err:
        read_raos(path)
    assert err.value.problems == [f"{path}: larger than the 4 MiB allowed"]
    path.write_text(body + "#" * (MAX_FILE_BYTES - len(body) - 1) + "\n")  # at the limit
    assert read_raos(path).n_frequencies == 3


def test_distinct_rows_are_refused_without_the_grid_search(tmp_path):
    """13 600 rows, each a frequency and a heading of its own (400 KB: 35-63 s to refuse
    before, the grid's look-ups growing as rows squared; 1e6 rows would have taken days):
    refused on the counts alone, two problems, in well under the hang guard."""
    import time

    path = tmp_path / "raos.csv"
    rows = [f"{0.1 + i * 1e-5:.6f},roll,{(i * 0.0137) % 360:.5f},0.1,0" for i in range(1, 13601)]
    path.write_text(HEADER + "\n" + "\n".join(rows) + "\n")
    began = time.perf_counter()
    with pytest.raises(RaoError) as err:
        read_raos(path)
    assert time.perf_counter() - began < 30.0  # hang guard (about 0.3 s here)
    assert err.value.problems == [
        f"{path}: 13600 frequencies; ShipMotion takes at most 64 (resample the table)",
        f"{path}: 13600 headings; a table may hold at most 360 (one per degree)",
    ]


def test_more_headings_than_one_per_degree_are_refused(tmp_path):
    headings = [k * 359.0 / 360 for k in range(361)]
    problems = refused(table(grid(headings=headings, omegas=(0.3, 0.6))), tmp_path)
    assert problems == [
        f"{tmp_path / 'raos.csv'}: 361 headings; a table may hold at most 360 (one per degree)"
    ]
    parse_raos(table(grid(headings=headings[:360], omegas=(0.3, 0.6))), "ok.csv")  # 360 is fine


def test_a_full_table_at_the_limits_reads(tmp_path):
    """360 headings x 3 DOFs x 64 frequencies (2.6 MB, under the 4 MiB limit) reads."""
    omegas = [0.1 + 0.05 * k for k in range(MAX_FREQUENCIES)]
    path = tmp_path / "raos.csv"
    path.write_text(table(grid(headings=range(360), omegas=omegas)))
    t = read_raos(path)
    assert t.amp.shape == (360, 3, MAX_FREQUENCIES)
