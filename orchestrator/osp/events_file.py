"""The events.yml of an export folder (a libcosim scenario file), read strictly before
libcosim's YAML reader sees it.

Only the form orchestrator/osp/export_osp.py writes is taken, line by line: comment and
blank lines, `end: NUMBER`, `events:` and a list of events whose keys are time, model,
variable, action (override or reset) and, for an override, value; a scalar is a plain word,
a double-quoted string (with \\\\ and \\" escapes) or a number. No YAML anchors, aliases, tags,
flow collections or other keys: libcosim's reader (yaml-cpp) then reads exactly what was
checked. libcosim dereferences a variable it cannot find and converts an unchecked time to
nanoseconds, so every event names a simulator of the system file, a time in [0, end] and
(checked by the caller against the FMU) a variable that exists.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

from orchestrator.errors import UsageError
from orchestrator.fmu_archive import one_line

_ITEM = re.compile(r"  - ([a-z]+): (.*)")
_FIELD = re.compile(r"    ([a-z]+): (.*)")
_TOP = re.compile(r"([a-z]+):(?: (.*))?")
_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_.\[\]]*")
_NUMBER = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?")
_QUOTED = re.compile(r'"((?:[^"\\]|\\[\\"])*)"')
KEYS = ("time", "model", "variable", "action", "value")
ACTIONS = ("override", "reset")
#: the most events a file may hold (an export writes one or two per scenario event)
MAX_EVENTS = 100_000


@dataclass(frozen=True)
class FileEvent:
    """One event as read: time (s), model, variable, action, value (None for a reset),
    its line."""

    time: float
    model: str
    variable: str
    action: str
    value: float | int | str | None
    line: int


def read_events(data: bytes, path: Path) -> tuple[float | None, list[FileEvent]]:
    """(end, events) of an events.yml; UsageError of one line naming the line if refused."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise UsageError(f"{path}: not UTF-8 ({exc.reason})") from None
    end: float | None = None
    seen_events = False
    items: list[tuple[int, dict[str, str]]] = []
    for n, raw in enumerate(text.splitlines(), start=1):
        line = raw.rstrip()
        if not line or line.lstrip().startswith("#"):
            continue
        item, field, top = _ITEM.fullmatch(line), _FIELD.fullmatch(line), _TOP.fullmatch(line)
        if item and seen_events:
            if len(items) >= MAX_EVENTS:
                raise _refuse(path, n, f"more than {MAX_EVENTS} events")
            items.append((n, {}))
            _add(items[-1][1], item.group(1), item.group(2), path, n)
        elif field and items:
            _add(items[-1][1], field.group(1), field.group(2), path, n)
        elif top and top.group(1) == "end" and end is None and top.group(2):
            end = _number(top.group(2), path, n, "end")
        elif top and top.group(1) == "events" and not seen_events and not top.group(2):
            seen_events = True
        else:
            raise _refuse(
                path, n, f"{one_line(line, 60)!r} is not part of the events file `mtaps "
                "export-osp` writes (end:, events:, then '- time:', model, variable, action, "
                "value)"
            )  # fmt: skip
    if end is not None and not end > 0:
        raise UsageError(f"{path}: end = {end}: must be > 0")
    return end, [_event(fields, path, n) for n, fields in items]


def _refuse(path: Path, line: int, cause: str) -> UsageError:
    return UsageError(f"{path}: line {line}: {cause}")


def _add(fields: dict[str, str], key: str, value: str, path: Path, n: int) -> None:
    if key not in KEYS:
        raise _refuse(path, n, f"unknown key {key!r} (allowed: {', '.join(KEYS)})")
    if key in fields:
        raise _refuse(path, n, f"{key} given twice in one event")
    fields[key] = value


def _event(fields: dict[str, str], path: Path, n: int) -> FileEvent:
    missing = [k for k in KEYS[:4] if k not in fields]
    if missing:
        raise _refuse(path, n, f"the event lacks {missing[0]!r}")
    action = _scalar(fields["action"], path, n, "action")
    if action not in ACTIONS:
        raise _refuse(path, n, f"action {action!r}: must be override or reset")
    if (action == "override") != ("value" in fields):
        raise _refuse(path, n, "an override needs a value, a reset has none")
    time = _number(fields["time"], path, n, "time")
    if time < 0:
        raise _refuse(path, n, f"time = {time}: must be >= 0")
    value = _scalar(fields["value"], path, n, "value") if "value" in fields else None
    model = _scalar(fields["model"], path, n, "model")
    variable = _scalar(fields["variable"], path, n, "variable")
    for what, name in (("model", model), ("variable", variable)):
        if not isinstance(name, str) or not name:
            raise _refuse(path, n, f"{what} {name!r}: must be a name")
    return FileEvent(time, str(model), str(variable), str(action), value, n)


def _number(text: str, path: Path, n: int, what: str) -> float:
    value = _scalar(text, path, n, what)
    if not isinstance(value, float | int) or not math.isfinite(value):
        raise _refuse(path, n, f"{what} = {text[:40]!r}: must be a finite number")
    return float(value)


def _scalar(text: str, path: Path, n: int, what: str) -> float | int | str:
    """A plain word, a double-quoted string, a number, or .nan (a NaN input override)."""
    text = text.strip()
    if text == ".nan":
        return math.nan
    if _NUMBER.fullmatch(text):
        number = float(text)
        if not math.isfinite(number):
            raise _refuse(path, n, f"{what} = {text[:40]}: out of the range of a double")
        return int(text) if re.fullmatch(r"[+-]?\d+", text) else number
    quoted = _QUOTED.fullmatch(text)
    if quoted:
        return re.sub(r"\\([\\\"])", r"\1", quoted.group(1))
    if _WORD.fullmatch(text):
        return text
    raise _refuse(path, n, f"{what} = {one_line(text, 40)!r}: not a word, quoted string or number")
