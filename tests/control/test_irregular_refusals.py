"""The periodic tools refuse an irregular sea in one line naming the field (exit 2): the
positioner's feedforward is designed for a regular sea. (`mtaps bound` takes an irregular sea:
the clairvoyant bound, tests/control/test_clairvoyant_cb.py; its periodic bound's own refusal
is below.)"""

from __future__ import annotations

import pytest

from tests.conftest import run_mtaps

IRREGULAR = "scenarios/irregular/rig_jonswap_default_rao.toml"


@pytest.mark.parametrize(
    ("command", "words"),
    [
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


def test_the_periodic_bound_itself_refuses_an_irregular_sea(fmu_dir):
    from orchestrator.control.bound import BoundError, compute_bound

    with pytest.raises(BoundError, match=r"\[ship\] spectrum: the periodic bound is for a regular"):
        compute_bound(IRREGULAR, fmu_dir=fmu_dir)
