"""The exported Table 4 and Table 5 scenarios, whole 120 s runs, in libcosim (libcosimpy,
outside our Master) agree with `mtaps run` of the same scenario to 1e-8 deg on every angle
(slow: tests/paper; the 10 s versions are in tests/osp/test_export_osp.py)."""

from __future__ import annotations

import pytest

from tests.osp.test_export_osp import PAPER, check_agreement, osp_fmus  # noqa: F401

pytest.importorskip("libcosimpy")


@pytest.mark.slow
@pytest.mark.parametrize(
    "name",
    [
        "table4_condition_1_with",  # rig, hook, regular payload, tension law
        "table5_condition_1_with",  # rig, ASPD + beam, tension law
        "table5_condition_1_positioning",  # rig, ASPD + beam, MtapsPositioner
    ],
)
def test_exported_paper_scenario_in_libcosim_matches_mtaps_run(name, osp_fmus, tmp_path):  # noqa: F811
    check_agreement(PAPER / f"{name}.toml", osp_fmus, tmp_path)
