"""The periodic tools refuse an irregular sea in one line naming the field (exit 2): the bound
is a periodic steady state, and the positioner's feedforward is designed for a regular sea."""

from __future__ import annotations

import pytest

from tests.conftest import run_mtaps

IRREGULAR = "scenarios/irregular/rig_jonswap_default_rao.toml"


@pytest.mark.parametrize(
    ("command", "words"),
    [
        (["bound", IRREGULAR], "the bound is for a regular (periodic) sea"),
        (
            ["design-controller", IRREGULAR, "--out", "{tmp}"],
            "feedforward is designed for a regular sea",
        ),
    ],
)
def test_periodic_tools_refuse_an_irregular_sea(command, words, fmu_dir, tmp_path):
    args = [a.replace("{tmp}", str(tmp_path / "out")) for a in command]
    proc = run_mtaps(*args, "--fmus", fmu_dir)
    assert proc.returncode == 2, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert "[ship] spectrum" in lines[0] and words in lines[0]
    assert "Traceback" not in proc.stderr
