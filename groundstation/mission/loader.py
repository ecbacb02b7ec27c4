"""Read a mission YAML file into a :class:`Mission`, or fail with one line a person can act on.

Every failure — unreadable file, YAML syntax, duplicate key, wrong type, missing or unknown key,
impossible geometry — becomes a :class:`MissionError` carrying the file, the 1-based line and
the dotted path of the offending field, printed as ``FILE:LINE: field.path: what is wrong``.
Line numbers come from the YAML node tree, which is kept alongside the data.

Any file is answered quickly: only regular files of at most ``MAX_FILE_BYTES`` are read, and
the YAML is composed and read within ``MAX_VALUES`` values (every use of an alias counted)
and ``MAX_DEPTH`` levels, so alias bombs, deep nesting, pipes and devices are located errors.
"""

from __future__ import annotations

import difflib
import json
import math
import os
import re
import stat
from pathlib import Path

import yaml
from pydantic import ValidationError

from groundstation.mission.schema import Mission, known_keys
from groundstation.mission.semantics import check_geometry
from groundstation.mission.source import LoadedMission, MissionError, Path_, nearest_line

# Limits that keep a hostile file from hanging the checker or exhausting memory. A shipped
# mission is 2-4 KiB and about 150 values; the pure-Python YAML parser composes about 20,000
# values a second, so 10,000 values answer in about half a second.
MAX_FILE_BYTES = 256 * 1024
MAX_VALUES = 10_000  # every key, item and scalar, counting each use of an alias
MAX_DEPTH = 64  # mappings and lists inside each other


def load_mission(file: str | Path) -> LoadedMission:
    """Parse and validate a mission file (structure and cross-section geometry).

    Raises:
        MissionError: for anything that makes the file unflyable.
    """
    return parse_mission(read_mission_text(file), str(file))


def read_mission_text(file: str | Path) -> str:
    """The text of a mission file: a regular file of UTF-8 text of at most ``MAX_FILE_BYTES``.

    FIFOs, devices and sockets are refused before anything is read from them (opened without
    blocking), so neither a pipe without a writer nor ``/dev/zero`` can stall the checker.

    Raises:
        MissionError: the file is missing, not a regular file, too large or not UTF-8.
    """
    name = str(file)
    try:
        descriptor = os.open(file, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise MissionError(name, None, (), "no such file") from None
    except IsADirectoryError:
        raise MissionError(name, None, (), "is a directory, not a mission file") from None
    except OSError as exc:
        raise MissionError(name, None, (), f"cannot be read ({exc.strerror})") from None
    try:
        kind = os.fstat(descriptor).st_mode
        if stat.S_ISDIR(kind):
            raise MissionError(name, None, (), "is a directory, not a mission file")
        if not stat.S_ISREG(kind):
            raise MissionError(name, None, (), "is not a regular file (a pipe, device or socket)")
        with os.fdopen(descriptor, "rb", closefd=False) as stream:
            data = stream.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise MissionError(name, None, (), f"cannot be read ({exc.strerror})") from None
    finally:
        os.close(descriptor)
    if len(data) > MAX_FILE_BYTES:
        raise MissionError(name, None, (), f"is larger than {MAX_FILE_BYTES // 1024} KiB")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise MissionError(name, None, (), "is not UTF-8 text") from None
    return text.replace("\r\n", "\n").replace("\r", "\n")  # universal newlines


class _TooLargeError(Exception):
    """The file exceeds a limit of its shape (values, nesting) at a YAML mark."""

    def __init__(self, mark: yaml.Mark, message: str) -> None:
        super().__init__(message)
        self.mark = mark
        self.message = message


class _MissionLoader(yaml.SafeLoader):
    """Safe YAML with YAML 1.2 numbers (``5e-4`` is a float, as people write it), composed
    within ``MAX_VALUES`` written values and ``MAX_DEPTH`` levels of nesting."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._values = 0
        self._depth = 0

    def compose_node(self, parent: yaml.Node | None, index: object) -> yaml.Node:
        if self.check_event(yaml.AliasEvent):
            return super().compose_node(parent, index)  # a node composed before
        mark = self.peek_event().start_mark
        self._values += 1
        if self._values > MAX_VALUES:
            raise _TooLargeError(mark, f"more than {MAX_VALUES} values")
        if self._depth >= MAX_DEPTH:
            raise _TooLargeError(mark, f"nested deeper than {MAX_DEPTH} levels")
        self._depth += 1
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


_MissionLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)

# Syntax errors whose cause is where something opened, not where the parser gave up.
_OPENED_AT = ("while parsing a flow", "while scanning a quoted", "while scanning a block scalar")

_YAML_TAG = "tag:yaml.org,2002:"
# What plain YAML resolves to by itself; an explicit !!binary, !!set, !!omap ... is refused.
_SCALAR_TAGS = {_YAML_TAG + kind for kind in ("str", "int", "float", "bool", "null", "timestamp")}
_MERGE_TAG = _YAML_TAG + "merge"


def parse_mission(text: str, file: str = "<mission>") -> LoadedMission:
    """Validate mission YAML given as text; ``file`` names it in errors."""
    data, lines = read_located(text, file)
    try:
        mission = Mission.model_validate_json(json.dumps(data), strict=True)
    except ValidationError as exc:
        raise _first_error(exc, data, lines, file) from None
    loaded = LoadedMission(mission, file, lines)
    check_geometry(loaded)
    return loaded


def read_located(text: str, file: str) -> tuple[dict[str, object], dict[Path_, int]]:
    """Plain data of a one-document YAML mapping read as mission files are (the same limits,
    tags and numbers), with the 1-based line of every key and item by its path.

    Raises:
        MissionError: the text is not such a mapping; located in ``file``.
    """
    lines: dict[Path_, int] = {}
    data = _NodeReader(file, lines).read(_compose(text, file), ())
    assert isinstance(data, dict)  # _compose returns a mapping node
    return data, lines


def _compose(text: str, file: str) -> yaml.MappingNode:
    """The YAML node tree of a one-document mission, or a located error."""
    last_line = text.count("\n") + 1
    try:
        root = _MissionLoader(text).get_single_node()
    except yaml.reader.ReaderError as exc:
        line = text.count("\n", 0, exc.position) + 1
        raise MissionError(
            file, line, (), f"YAML syntax error: character #x{exc.character:04x} is not allowed"
        ) from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        if exc.context_mark is not None and (exc.context or "").startswith(_OPENED_AT):
            mark = exc.context_mark
        line = min(mark.line + 1, last_line) if mark is not None else None
        problem = exc.problem or exc.context or "invalid YAML"
        raise MissionError(file, line, (), f"YAML syntax error: {problem}") from None
    except yaml.YAMLError as exc:
        raise MissionError(file, None, (), f"YAML error: {exc}".splitlines()[0]) from None
    except _TooLargeError as exc:
        raise MissionError(file, exc.mark.line + 1, (), f"too large: {exc.message}") from None
    if root is None or (isinstance(root, yaml.ScalarNode) and root.tag.endswith(":null")):
        raise MissionError(file, None, (), "the file is empty")
    if not isinstance(root, yaml.MappingNode):
        raise MissionError(file, root.start_mark.line + 1, (), "a mission must be a mapping")
    return root


class _NodeReader:
    """Plain data from a YAML node tree, recording the line of every key and item.

    An alias is read again at every use, so the values are counted as read: an alias bomb
    stops at ``MAX_VALUES``, and a chain of aliases at ``MAX_DEPTH`` levels.
    """

    def __init__(self, file: str, lines: dict[Path_, int]) -> None:
        self._file = file
        self._lines = lines
        self._constructor = _MissionLoader("")
        self._open: set[int] = set()  # nodes being read: an alias back to one is a loop
        self._values = 0

    def _error(self, node: yaml.Node, path: Path_, message: str) -> MissionError:
        return MissionError(self._file, node.start_mark.line + 1, path, message)

    def _count(self, node: yaml.Node, path: Path_) -> None:
        self._values += 1
        if self._values > MAX_VALUES:
            message = f"too large: more than {MAX_VALUES} values once aliases are expanded"
            raise self._error(node, path, message)
        if len(path) >= MAX_DEPTH:
            raise self._error(node, path, f"too large: nested deeper than {MAX_DEPTH} levels")

    def read(self, node: yaml.Node, path: Path_) -> object:
        self._lines.setdefault(path, node.start_mark.line + 1)
        self._count(node, path)
        if id(node) in self._open:
            raise self._error(node, path, "an alias refers to itself")
        self._open.add(id(node))
        try:
            if isinstance(node, yaml.MappingNode):
                return self._mapping(node, path)
            if isinstance(node, yaml.SequenceNode):
                self._expect_tag(node, path, "seq")
                return [self.read(item, (*path, i)) for i, item in enumerate(node.value)]
            return self._scalar(node, path)
        finally:
            self._open.discard(id(node))

    def _expect_tag(self, node: yaml.Node, path: Path_, kind: str) -> None:
        if node.tag != _YAML_TAG + kind:
            raise self._error(node, path, f"YAML tag {_short_tag(node.tag)} is not allowed")

    def _mapping(self, node: yaml.MappingNode, path: Path_) -> dict[str, object]:
        result: dict[str, object] = {}
        for key_node, value_node in self._pairs(node, path):
            key = self._scalar(key_node, path)
            if not isinstance(key, str):
                raise self._error(key_node, path, f"key {key!r} must be a string")
            if key in result:
                raise self._error(key_node, (*path, key), "duplicate key")
            self._lines[(*path, key)] = key_node.start_mark.line + 1
            result[key] = self.read(value_node, (*path, key))
        return result

    def _pairs(self, node: yaml.MappingNode, path: Path_) -> list[tuple[yaml.Node, yaml.Node]]:
        """A mapping's key-value pairs with "<<" merge keys resolved: its own keys come first,
        then the merged mappings' keys it lacks (an earlier merged mapping wins)."""
        self._expect_tag(node, path, "map")
        own = [(key, value) for key, value in node.value if key.tag != _MERGE_TAG]
        seen = {key.value for key, _ in own if isinstance(key, yaml.ScalarNode)}
        pairs = list(own)
        for key_node, value_node in node.value:
            if key_node.tag != _MERGE_TAG:
                continue
            many = isinstance(value_node, yaml.SequenceNode)
            sources = value_node.value if many else [value_node]
            for source in sources:
                self._count(source, path)
                if not isinstance(source, yaml.MappingNode):
                    message = "a merge key (<<) takes a mapping or a list of mappings"
                    raise self._error(source, path, message)
                if id(source) in self._open:
                    raise self._error(source, path, "an alias refers to itself")
                self._open.add(id(source))
                try:
                    merged = self._pairs(source, path)
                finally:
                    self._open.discard(id(source))
                for key, value in merged:
                    if not (isinstance(key, yaml.ScalarNode) and key.value in seen):
                        seen.add(key.value)
                        pairs.append((key, value))
        return pairs

    def _scalar(self, node: yaml.Node, path: Path_) -> object:
        if not isinstance(node, yaml.ScalarNode):
            raise self._error(node, path, "a key must be a plain value")
        if node.tag not in _SCALAR_TAGS:
            raise self._error(node, path, f"YAML tag {_short_tag(node.tag)} is not allowed")
        try:
            value = self._constructor.construct_object(node)
        except (yaml.YAMLError, ValueError, TypeError) as exc:
            problem = getattr(exc, "problem", None) or str(exc)
            raise self._error(node, path, f"cannot read {node.value!r}: {problem}") from None
        if isinstance(value, str) and not _encodable(value):
            raise self._error(node, path, "text holds a lone surrogate (not a character)")
        if not isinstance(value, (str, int, float, bool, type(None))):
            return str(value)  # dates and the like: the schema calls them the wrong type
        return value


def _short_tag(tag: str) -> str:
    """'tag:yaml.org,2002:binary' → '!!binary'; local tags as written."""
    return "!!" + tag[len(_YAML_TAG) :] if tag.startswith(_YAML_TAG) else tag


def _encodable(text: str) -> bool:
    """Whether ``text`` is made of characters (YAML escapes can produce lone surrogates)."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def _first_error(
    exc: ValidationError, data: object, lines: dict[Path_, int], file: str
) -> MissionError:
    """The pydantic error that comes first in the file, rephrased for people."""
    located = []
    errors = exc.errors(include_url=False)
    for error in errors:
        path = _data_path(error["loc"], data)
        if error["type"] in ("union_tag_invalid", "union_tag_not_found"):
            path = (*path, error["ctx"]["discriminator"].strip("'"))
        elif error["type"] == "missing" and path and isinstance(path[-1], int):
            path = path[:-1]  # a short list: say so at the list
            error = {**error, "type": "too_short_list", "needs": _needed_items(errors, error)}
        located.append((nearest_line(lines, path), path, error))
    # Errors at a key the file has come before missing keys, then in file order.
    line, path, error = min(
        located, key=lambda item: (item[2]["type"] == "missing", item[0] or 0, len(item[1]))
    )
    return MissionError(file, line, path, _describe(error, path))


def _needed_items(errors: list, short: dict) -> int:
    """How many items a list must have, from the missing-item errors pydantic reports."""
    parent = short["loc"][:-1]
    return 1 + max(
        e["loc"][-1] for e in errors
        if e["type"] == "missing" and e["loc"][:-1] == parent and isinstance(e["loc"][-1], int)
    )  # fmt: skip


def _data_path(loc: tuple[str | int, ...], data: object) -> Path_:
    """Drop the union tags pydantic inserts into locations (e.g. 'drag' in plan.2.drag.path)."""
    path: list[str | int] = []
    node = data
    for part in loc:
        if isinstance(node, list) and isinstance(part, int):
            path.append(part)
            node = node[part] if part < len(node) else None
        elif isinstance(node, dict) and part in node:
            path.append(part)
            node = node[part]
        elif isinstance(node, dict) and part in (node.get("action"), node.get("type")):
            continue  # discriminator tag: the value of "action" or "type"
        else:
            path.append(part)
            node = None
    return tuple(path)


def _describe(error: dict, path: Path_) -> str:
    """A short message in the vocabulary of mission files."""
    kind = error["type"]
    ctx = error.get("ctx", {})
    if kind == "missing":
        return "missing required key"
    if kind == "too_short_list":
        count = len(error["input"]) if isinstance(error.get("input"), list) else "fewer"
        return f"needs {error['needs']} items, got {count}"
    if kind == "extra_forbidden":
        close = difflib.get_close_matches(str(path[-1]), known_keys(), n=1, cutoff=0.75)
        return f"unknown key (did you mean '{close[0]}'?)" if close else "unknown key"
    if kind == "union_tag_invalid":
        return f"unknown {path[-1]} {ctx['tag']!r} (expected one of {ctx['expected_tags']})"
    if kind == "union_tag_not_found":
        return "missing required key"
    if kind == "literal_error":
        return f"must be one of {ctx['expected']}, got {error['input']!r}"
    if kind in _BOUNDS:
        return f"must be {_BOUNDS[kind]} {_number(next(iter(ctx.values())))}"
    if kind in ("too_short", "too_long") and isinstance(error.get("input"), list):
        return error["msg"].replace("Tuple", "list").replace("List", "list")
    message = error["msg"]
    if message.startswith("Value error, "):
        message = message[len("Value error, ") :]
    return message[0].lower() + message[1:]


_BOUNDS = {
    "greater_than": "greater than",
    "greater_than_equal": "at least",
    "less_than": "less than",
    "less_than_equal": "at most",
}


def _number(value: object) -> str:
    """A bound in words: multiples of π as such (π/2, not 1.5707963267948966)."""
    if isinstance(value, float) and value != 0.0:
        for denominator in (1, 2, 3, 4, 6, 12):
            numerator = value * denominator / math.pi
            if abs(numerator - round(numerator)) < 1e-12:
                top = {1: "", -1: "-"}.get(round(numerator), f"{round(numerator)}")
                return f"{top}π" + (f"/{denominator}" if denominator > 1 else "")
    return f"{value:g}" if isinstance(value, float) else str(value)
