"""tests/paper: slow paper-reproduction runs. Everything here is marked `slow`, so `make test`
runs it in its own step after the fast suite.

`paper_tables` runs `mtaps tables` once per session (about 4 min on 2 cores) and every test
that judges a claim of Tables 2-5 reads that one run. To iterate on the claims without the
runs, set MTAPS_PAPER_TABLES_DIR to the folder of a finished `mtaps tables --format json --out
DIR` (it must hold tables.json and runs/): that output is judged instead. CI leaves it unset,
so the tests always judge a run of the current code there.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from tests.conftest import run_mtaps


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if "tests/paper/" in str(item.fspath):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="session")
def paper_tables(tmp_path_factory: pytest.TempPathFactory, fmu_dir: Path) -> tuple[Path, dict]:
    """(output folder, tables.json) of `mtaps tables` on every scenario under scenarios/paper."""
    given = os.environ.get("MTAPS_PAPER_TABLES_DIR")
    if given:
        out = Path(given)
        return out, json.loads((out / "tables.json").read_text())
    out = tmp_path_factory.mktemp("tables")
    proc = run_mtaps(
        "tables", "--format", "json", "--out", out, "--workers", "2", "--fmus", fmu_dir,
        timeout=1500,
    )  # fmt: skip
    assert proc.returncode in (0, 1), proc.stderr
    return out, json.loads((out / "tables.json").read_text())
