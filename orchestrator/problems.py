"""The one problem-collecting reader of the project's TOML files (scenarios, rig files, register
maps): typed reads out of a table that record a problem, naming the key, instead of raising,
so a file's problems are all found at once.

`Fields` wraps one table (its dict is `data`): `keys` reports unknown keys (with a
did-you-mean or a list of the known ones), `table` reads a sub-table, `number`, `integer`,
`string`, `choice` and `items` read values with their checks. Every problem is
"<where the key is>: <what is wrong>"; the caller names the file when it raises
(ScenarioError, ValidationInputError, MapError).

The three file kinds word their problems differently (their messages are part of their
behaviour and asserted by the tests), so the wording is a `Style`: `SCENARIO`, `RIG_FILE`,
`REGISTER_MAP`. A new file kind should use `SCENARIO`, the default.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass
from typing import Any

Hint = Callable[[str, Collection[str]], str]

#: A hint's bounds, whatever a file holds: the names compared and shown are cut to
#: MAX_NAME_CHARS, a "known:" list stops at MAX_LISTED_NAMES names or MAX_LIST_CHARS
#: characters ("... (N in all)"; MtapsController's 38 parameters, 420 characters, are listed
#: whole), and a table reports at most MAX_UNKNOWN_KEYS unknown keys ("... and K more").
MAX_NAME_CHARS = 100
MAX_LISTED_NAMES = 40
MAX_LIST_CHARS = 500
MAX_UNKNOWN_KEYS = 20


def shown_name(name: str) -> str:
    """A key as a message shows it: its repr if it is not printable, cut to MAX_NAME_CHARS."""
    text = name if name.isprintable() else repr(name)
    return text if len(text) <= MAX_NAME_CHARS else text[:MAX_NAME_CHARS] + "..."


def name_list(names: Collection[str]) -> str:
    """ "a, b, c" of the sorted names, bounded: at most MAX_LISTED_NAMES names and
    MAX_LIST_CHARS characters, then ", ... (N in all)"."""
    ordered = sorted(names)
    shown: list[str] = []
    length = 0
    for name in ordered[:MAX_LISTED_NAMES]:
        text = shown_name(name)
        if length + len(text) + 2 > MAX_LIST_CHARS:
            break
        shown.append(text)
        length += len(text) + 2
    if len(shown) == len(ordered):
        return ", ".join(shown)
    return ", ".join([*shown, f"... ({len(ordered)} in all)"])


def did_you_mean(key: str, allowed: Collection[str]) -> str:
    """ " (did you mean 'x'?)" for the closest allowed name, else " (known: a, b, ...)";
    bounded whatever `key` and `allowed` hold (one suggestion; name_list's bounds)."""
    names = sorted(allowed)
    match = difflib.get_close_matches(key[:MAX_NAME_CHARS], names, n=1)
    if match:
        return f" (did you mean '{shown_name(match[0])}'?)"
    return f" (known: {name_list(names)})"


def listing(label: str) -> Hint:
    """A hint listing the allowed names: " (<label> a, b, ...)", bounded (name_list)."""
    return lambda key, allowed: f" ({label} {name_list(allowed)})"


def no_hint(key: str, allowed: Collection[str]) -> str:
    return ""


def is_number(value: Any) -> bool:
    """An int or float from TOML (a bool is not a number)."""
    return not isinstance(value, bool) and isinstance(value, int | float)


def is_finite(value: Any) -> bool:
    return is_number(value) and math.isfinite(value)


def is_integer(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, int)


@dataclass(frozen=True)
class Style:
    """How one file kind words its problems, and what a bad value reads as.

    Templates are str.format'ed with `value` (the value as written), `type` (its type name),
    `options` (the list of choices), `one_of` (" (one of a, b)" or ""), `minimum`, `maximum`,
    `bound` ("> 0" or ">= <minimum>"), `n` (a list's length, "" if any), `kind` (its item type).

    lenient=False (the scenario's and register map's reading): a bad or out-of-range value
    reads as the default, and a range problem shows the value as a float. lenient=True (the
    rig file's): a bad number reads as nan and a bad integer or string as the minimum or "",
    an out-of-range number is still returned (later cross-checks run on it) and shown as
    written.
    """

    unknown: Hint = did_you_mean
    sort_unknown: bool = False  # report unknown keys sorted (else in the file's order)
    not_a_table: str = "must be a table, got {type}"
    missing_table: str = "missing table [{key}]"
    required: str = "required"
    not_a_number: str = "must be a number, got {value!r}"
    not_finite: str = "must be finite, got {value!r}"
    out_of_range: str = "must be {bound}, got {value}"
    not_an_integer: str = "must be an integer >= {minimum}"
    not_a_string: str = "must be a string, got {value!r}"
    not_a_choice: str = "must be one of {options}, got {value!r}"
    not_a_list: str = "must be a list of {n}{kind}"
    lenient: bool = False


SCENARIO = Style()
RIG_FILE = Style(
    unknown=listing("known:"),
    not_a_table="must be a table",
    not_a_number="must be a finite number, got {value!r}",
    not_finite="must be a finite number, got {value!r}",
    not_a_string="bad value {value!r}{one_of}",
    not_a_choice="bad value {value!r}{one_of}",
    lenient=True,
)
REGISTER_MAP = Style(
    unknown=listing("expected"),
    sort_unknown=True,
    required="missing",
    not_a_number="must be a finite number, got {value!r}",
    not_finite="must be a finite number, got {value!r}",
    not_an_integer="must be an integer {minimum}..{maximum}, got {value!r}",
)


class Fields:
    """Typed reads from one table; problems are appended to `problems`, never raised.

    `prefix` is put before a key to say where it is ("[time]." gives "[time].stop"); `name`
    names the table itself (default: the prefix without its trailing dot). A value that is
    not a table is reported at `name` and read as an empty table. With `allowed`, unknown
    keys are reported at once (see `keys`)."""

    def __init__(
        self,
        table: Any,
        problems: list[str],
        prefix: str = "",
        name: str | None = None,
        allowed: Collection[str] | None = None,
        style: Style = SCENARIO,
    ) -> None:
        self.problems = problems
        self.prefix = prefix
        self.name = prefix.removesuffix(".") if name is None else name
        self.style = style
        if not isinstance(table, dict):
            self.add(None, style.not_a_table.format(type=type(table).__name__))
            table = {}
        self.data: dict = table
        if allowed is not None:
            self.keys(allowed)

    # ---- where, and recording ------------------------------------------------------------

    def at(self, key: str | None) -> str:
        """Where `key` is ("[time].stop"); the table's own name for None."""
        return self.name if key is None else f"{self.prefix}{key}"

    def add(self, key: str | None, message: str) -> None:
        """Record a problem at `key` (None: the table itself)."""
        self.problems.append(f"{self.at(key)}: {message}")

    def __contains__(self, key: str) -> bool:
        return key in self.data

    def get(self, key: str, default: Any = None) -> Any:
        return self.data.get(key, default)

    def _missing(self, key: str, default: Any) -> bool:
        """True if `key` is absent (a problem if it has no default)."""
        if key in self.data:
            return False
        if default is None:
            self.add(key, self.style.required)
        return True

    # ---- reads ---------------------------------------------------------------------------

    def keys(self, allowed: Collection[str], hint: Hint | None = None) -> None:
        """Report the keys not in `allowed`: "<key>: unknown key<hint>", the first
        MAX_UNKNOWN_KEYS of them, then "... and K more unknown keys" (bounded output for a
        file of any number of keys)."""
        hint = self.style.unknown if hint is None else hint
        unknown = [k for k in self.data if k not in allowed]
        ordered = sorted(unknown) if self.style.sort_unknown else unknown
        for key in ordered[:MAX_UNKNOWN_KEYS]:
            self.add(shown_name(key), f"unknown key{hint(key, allowed)}")
        if len(ordered) > MAX_UNKNOWN_KEYS:
            more = f"... and {len(ordered) - MAX_UNKNOWN_KEYS} more unknown keys"
            self.problems.append(f"{self.name}: {more}" if self.name else more)

    def table(
        self,
        key: str,
        prefix: str | None = None,
        name: str | None = None,
        allowed: Collection[str] | None = None,
        required: bool = False,
    ) -> Fields:
        """The sub-table at `key` (an empty one if absent or not a table: reported at this
        table's `key`); its keys are prefixed with `prefix` (default "<key>.")."""
        value = self.data.get(key)
        sub_prefix = f"{self.at(key)}." if prefix is None else prefix
        if value is None:
            if required:
                self.add(key, self.style.missing_table.format(key=self.at(key)))
            value = {}
        elif not isinstance(value, dict):
            self.add(key, self.style.not_a_table.format(type=type(value).__name__))
            value = {}
        return Fields(value, self.problems, sub_prefix, name, allowed, self.style)

    def number(
        self,
        key: str,
        default: float | None = None,
        *,
        positive: bool = False,
        minimum: float | None = None,
    ) -> Any:
        """A finite number (int or float, read as float), > 0 if `positive`, >= `minimum`.
        Absent: the default (not checked), or a "required" problem if there is none."""
        s = self.style
        bad = math.nan if s.lenient else default
        if self._missing(key, default):
            return bad if default is None else default
        value = self.data[key]
        if not is_number(value):
            self.add(key, s.not_a_number.format(value=value))
            return bad
        if not math.isfinite(value):
            self.add(key, s.not_finite.format(value=float(value)))
            return bad
        shown = value if s.lenient else float(value)
        if positive and not value > 0:
            self.add(key, s.out_of_range.format(bound="> 0", value=shown))
            return float(value) if s.lenient else default
        if minimum is not None and value < minimum:
            self.add(key, s.out_of_range.format(bound=f">= {minimum}", value=shown))
            return float(value) if s.lenient else default
        return float(value)

    def integer(
        self,
        key: str,
        default: int | None = None,
        minimum: int = 0,
        maximum: int | None = None,
    ) -> Any:
        """An integer in [minimum, maximum]. Bad: the default (lenient: the minimum)."""
        bad = minimum if self.style.lenient else default
        if self._missing(key, default):
            return bad if default is None else default
        value = self.data[key]
        if not is_integer(value) or value < minimum or (maximum is not None and value > maximum):
            self.add(
                key,
                self.style.not_an_integer.format(value=value, minimum=minimum, maximum=maximum),
            )
            return bad
        return value

    def string(self, key: str, default: str | None = None, choices: Sequence[str] = ()) -> Any:
        """A string (one of `choices` if given). Bad: the default (lenient: "")."""
        return self._text(key, default, choices, self.style.not_a_string)

    def choice(self, key: str, options: Sequence[str], default: str | None = None) -> Any:
        """One of `options`. Bad: the default (lenient: "")."""
        return self._text(key, default, options, self.style.not_a_choice)

    def _text(self, key: str, default: str | None, choices: Sequence[str], template: str) -> Any:
        bad = "" if self.style.lenient else default
        if self._missing(key, default):
            return bad if default is None else default
        value = self.data[key]
        if not isinstance(value, str) or (choices and value not in choices):
            one_of = f" (one of {', '.join(choices)})" if choices else ""
            self.add(key, template.format(value=value, options=list(choices), one_of=one_of))
            return bad
        return value

    def items(self, key: str, kind: type, n: int | None = None) -> tuple:
        """A non-empty list of `kind` (float: finite ints or floats, read as float), of `n`
        items if given; required. Bad: ()."""
        if self._missing(key, None):
            return ()
        value = self.data[key]
        ok = isinstance(value, list) and bool(value)
        if ok and kind is float:
            ok = all(is_finite(v) for v in value)
        elif ok:
            ok = all(isinstance(v, kind) and not isinstance(v, bool) for v in value)
        if not ok or (n is not None and len(value) != n):
            size = f"{n} " if n else ""
            self.add(key, self.style.not_a_list.format(n=size, kind=kind.__name__))
            return ()
        return tuple(float(v) if kind is float else v for v in value)
