"""A strict reader for the XML files of an export folder (OspSystemStructure.xml, the SSP
.ssd), which a user, or anyone who could write to the folder, may have changed.

libcosim's reader of OspSystemStructure.xml (Xerces) fetches external DTDs and expands
external parameter entities (it sent a local file's content to a loopback server), and its
SSP reader (boost property_tree) matches names by their literal prefix (`ssd:Component`)
and reads `.ssv` files named by any path. So a file is taken only if it is what
`mtaps export-osp` writes, element by element:

- UTF-8 (a UTF-8 byte-order mark is allowed; a declared encoding must be UTF-8): no other
  parser may read other characters from the same bytes;
- no document type declaration or entity, element, attribute or notation declaration (even
  in a comment), no processing instruction: nothing to fetch, nothing to expand;
- only the elements of a `Grammar`, each under its parent, each with only its attributes,
  text only where the grammar has text, the namespace declarations of the root fixed; names
  are read with their prefixes, as libcosim's SSP reader reads them.

Python's expat reads the file (no namespace processing, parameter entities never parsed);
what is refused is a UsageError of one line naming the file, the line and the cause.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from xml.parsers import expat

from orchestrator.errors import UsageError
from orchestrator.fmu_archive import one_line

#: declarations that may fetch or expand something, wherever they appear (comments included)
_DECLARATION = re.compile(rb"<!\s*(DOCTYPE|ENTITY|ELEMENT|ATTLIST|NOTATION)", re.IGNORECASE)
_XML_DECLARATION = re.compile(rb"^<\?xml\s[^>]*?\?>")
_ENCODING = re.compile(rb"""encoding\s*=\s*["']([^"']*)["']""")
_BOM = b"\xef\xbb\xbf"


@dataclass(frozen=True)
class Grammar:
    """What a file may hold: `children[parent]` maps each element allowed under `parent`
    (None: the root) to its allowed attributes; `text` names the elements with text;
    `root_attributes` are attributes the root must have with exactly these values (the
    namespace declarations)."""

    children: Mapping[str | None, Mapping[str, frozenset[str]]]
    text: frozenset[str] = frozenset()
    root_attributes: Mapping[str, str] = field(default_factory=dict)


#: the most text one element may hold (our texts are numbers and "fixedStep")
MAX_TEXT = 1000
#: the most elements a file may hold (our largest .ssd has 7 515, its OSP XML 3 774)
MAX_ELEMENTS = 100_000


@dataclass
class Node:
    """One element as read: its name (with prefix), attributes, children, text, line."""

    name: str
    attributes: dict[str, str]
    line: int
    children: list[Node] = field(default_factory=list)
    text: str = ""

    def all(self, name: str) -> list[Node]:
        """The children called `name`."""
        return [c for c in self.children if c.name == name]

    def one(self, name: str) -> Node | None:
        """The child called `name` (None if there is none; refused if there are several)."""
        found = self.all(name)
        if len(found) > 1:
            raise _RefusedError(found[1].line, f"<{name}> appears more than once in <{self.name}>")
        return found[0] if found else None


class _RefusedError(Exception):
    """A refusal during the parse: the line and the cause."""

    def __init__(self, line: int, cause: str) -> None:
        super().__init__(cause)
        self.line = line
        self.cause = cause


def refuse(path: Path, line: int, cause: str) -> UsageError:
    """The one-line UsageError for `path` at `line`."""
    return UsageError(f"{one_line(path)}: line {line}: {one_line(cause, 300)}")


def parse(data: bytes, path: Path, grammar: Grammar) -> Node:
    """The root element of `data` (the bytes of `path`), if it passes every rule of the module
    docstring; UsageError (one line) if not."""
    _check_bytes(data, path)
    reader = _Reader(grammar)
    try:
        return reader.read(data)
    except _RefusedError as exc:
        raise refuse(path, exc.line, exc.cause) from None
    except expat.ExpatError as exc:
        cause = expat.ErrorString(exc.code) if exc.code else str(exc)
        raise refuse(path, exc.lineno, f"not well-formed XML ({cause})") from None
    except RecursionError:
        raise refuse(path, reader.line, "elements nested too deeply") from None


def _check_bytes(data: bytes, path: Path) -> None:
    """UTF-8, a UTF-8 declaration if any, no declaration that could fetch or expand."""
    body = data.removeprefix(_BOM)
    try:
        body.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = body[: exc.start].count(b"\n") + 1
        raise refuse(path, line, f"not UTF-8 ({exc.reason})") from None
    found = _DECLARATION.search(body)
    if found:
        line = body[: found.start()].count(b"\n") + 1
        raise refuse(
            path,
            line,
            f"a <!{found.group(1).decode().upper()} declaration: an export has no DTD or "
            "entities (they could make a reader fetch or expand other files)",
        )
    declaration = _XML_DECLARATION.match(body)
    if declaration:
        encoding = _ENCODING.search(declaration.group(0))
        if encoding and encoding.group(1).decode(errors="replace").lower() not in ("utf-8",):
            raise refuse(
                path, 1, f"declared encoding {encoding.group(1).decode(errors='replace')!r}: "
                "an export is UTF-8"
            )  # fmt: skip


class _Reader:
    """expat with every declaration, entity and processing instruction refused, building the
    Node tree while checking it against the grammar."""

    def __init__(self, grammar: Grammar) -> None:
        self.grammar = grammar
        self.stack: list[Node] = []
        self.root: Node | None = None
        self.line = 1
        self.count = 0
        p = expat.ParserCreate(encoding="UTF-8")
        p.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
        p.StartDoctypeDeclHandler = self._declaration
        p.EntityDeclHandler = self._declaration
        p.UnparsedEntityDeclHandler = self._declaration
        p.NotationDeclHandler = self._declaration
        p.ElementDeclHandler = self._declaration
        p.AttlistDeclHandler = self._declaration
        p.ExternalEntityRefHandler = self._declaration
        p.SkippedEntityHandler = self._declaration
        p.ProcessingInstructionHandler = self._instruction
        p.StartElementHandler = self._start
        p.EndElementHandler = self._end
        p.CharacterDataHandler = self._text
        self.parser = p

    def read(self, data: bytes) -> Node:
        self.parser.Parse(data, True)
        if self.root is None:  # expat reports an empty document; a guard
            raise _RefusedError(1, "no root element")
        return self.root

    def _here(self) -> int:
        self.line = self.parser.CurrentLineNumber
        return self.line

    def _declaration(self, *args: object) -> None:
        raise _RefusedError(self._here(), "a DTD, entity or notation: an export has none")

    def _instruction(self, target: str, data: str) -> None:
        raise _RefusedError(self._here(), f"processing instruction <?{target}: an export has none")

    def _start(self, name: str, attributes: dict[str, str]) -> None:
        line = self._here()
        self.count += 1
        if self.count > MAX_ELEMENTS:
            raise _RefusedError(line, f"more than {MAX_ELEMENTS} elements")
        parent = self.stack[-1].name if self.stack else None
        allowed = self.grammar.children.get(parent, {})
        if name not in allowed:
            where = f"in <{parent}>" if parent else "as the root"
            expected = ", ".join(f"<{n}>" for n in allowed) or "no element"
            raise _RefusedError(line, f"<{name}> is not allowed {where} (allowed: {expected})")
        fixed = self.grammar.root_attributes if parent is None else {}
        for key, value in attributes.items():
            if key in fixed:
                if value != fixed[key]:
                    raise _RefusedError(line, f"<{name}> {key}={value!r}: must be {fixed[key]!r}")
            elif key not in allowed[name]:
                known = ", ".join(sorted(allowed[name] | set(fixed))) or "none"
                raise _RefusedError(line, f"<{name}> has attribute {key!r} (allowed: {known})")
        missing = [k for k in fixed if k not in attributes]
        if missing:
            raise _RefusedError(line, f"<{name}> lacks {missing[0]}={fixed[missing[0]]!r}")
        node = Node(name, dict(attributes), line)
        if self.stack:
            self.stack[-1].children.append(node)
        else:
            self.root = node
        self.stack.append(node)

    def _end(self, name: str) -> None:
        node = self.stack.pop()
        node.text = node.text.strip()

    def _text(self, data: str) -> None:
        """Text: whitespace only, except in the grammar's text elements (bounded there)."""
        node = self.stack[-1] if self.stack else None
        if node is None or node.name not in self.grammar.text:
            if data.strip():
                where = f"<{node.name}>" if node else "outside the root"
                raise _RefusedError(self._here(), f"{where} has text {data.strip()[:40]!r}")
            return
        if len(node.text) + len(data) > MAX_TEXT:
            raise _RefusedError(self._here(), f"<{node.name}> has more than {MAX_TEXT} characters")
        node.text += data
