"""What a validation finds: every check's name in report order, how a check's problems
become a CheckResult, and the Validation that gathers the checks, the record and the files.

Shared by the checks, the report and the entry point, so it sits below all of them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gateway.record import REQUIRED_CHECKS, CheckResult, Record
from gateway.validation.rigfile import Rig

#: every check, in the order it is reported
CHECKS = REQUIRED_CHECKS  # the order validate runs them in


def check_result(
    name: str, problems: Sequence[str], ok_detail: str, **measured: Any
) -> CheckResult:
    """A check that passes when it found no problem; the detail names the first problems."""
    if problems:
        more = f" (+{len(problems) - 3} more)" if len(problems) > 3 else ""
        detail = "; ".join(problems[:3]) + more
    else:
        detail = ok_detail
    return CheckResult(name, not problems, detail, {"problems": list(problems), **measured})


@dataclass
class Validation:
    """Everything one `mtaps validate` found: the checks, the record, where the report is."""

    fmu: Path
    rig: Rig
    checks: list[CheckResult]
    record: Record
    out_dir: Path
    files: list[Path] = field(default_factory=list)
    wall_s: float = 0.0

    @property
    def passed(self) -> bool:
        return self.record.passed
