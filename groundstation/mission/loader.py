"""Read a mission YAML file into a :class:`Mission`, or fail with one line a person can act on.

Every failure — unreadable file, YAML syntax, duplicate key, wrong type, missing or unknown key,
impossible geometry — becomes a :class:`MissionError` carrying the file, the 1-based line and
the dotted path of the offending field, printed as ``FILE:LINE: field.path: what is wrong``.
Line numbers come from the YAML node tree, which is kept alongside the data.
"""

from __future__ import annotations

import difflib
import json
from pathlib import Path

import yaml
from pydantic import ValidationError

from groundstation.mission.schema import Mission, known_keys
from groundstation.mission.semantics import check_geometry
from groundstation.mission.source import LoadedMission, MissionError, Path_, nearest_line


def load_mission(file: str | Path) -> LoadedMission:
    """Parse and validate a mission file (structure and cross-section geometry).

    Raises:
        MissionError: for anything that makes the file unflyable.
    """
    name = str(file)
    try:
        text = Path(file).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise MissionError(name, None, (), "no such file") from None
    except IsADirectoryError:
        raise MissionError(name, None, (), "is a directory, not a mission file") from None
    except UnicodeDecodeError:
        raise MissionError(name, None, (), "is not UTF-8 text") from None
    except OSError as exc:
        raise MissionError(name, None, (), f"cannot be read ({exc.strerror})") from None
    return parse_mission(text, name)


def parse_mission(text: str, file: str = "<mission>") -> LoadedMission:
    """Validate mission YAML given as text; ``file`` names it in errors."""
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else None
        problem = exc.problem or exc.context or "invalid YAML"
        raise MissionError(file, line, (), f"YAML syntax error: {problem}") from None
    except yaml.YAMLError as exc:
        raise MissionError(file, None, (), f"YAML error: {exc}") from None
    if root is None:
        raise MissionError(file, None, (), "the file is empty")
    if not isinstance(root, yaml.MappingNode):
        raise MissionError(file, root.start_mark.line + 1, (), "a mission must be a mapping")

    lines: dict[Path_, int] = {}
    data = _to_data(root, (), lines, file)
    try:
        mission = Mission.model_validate_json(json.dumps(data), strict=True)
    except ValidationError as exc:
        raise _first_error(exc, data, lines, file) from None
    loaded = LoadedMission(mission, file, lines)
    check_geometry(loaded)
    return loaded


def _to_data(node: yaml.Node, path: Path_, lines: dict[Path_, int], file: str) -> object:
    """Build plain data from a YAML node, recording the line of every key and item."""
    lines.setdefault(path, node.start_mark.line + 1)
    if isinstance(node, yaml.MappingNode):
        result: dict[str, object] = {}
        for key_node, value_node in node.value:
            key = yaml.SafeLoader(" ").construct_object(key_node)
            if not isinstance(key, str):
                raise MissionError(
                    file, key_node.start_mark.line + 1, path, f"key {key!r} must be a string"
                )
            if key in result:
                raise MissionError(
                    file, key_node.start_mark.line + 1, (*path, key), "duplicate key"
                )
            lines[(*path, key)] = key_node.start_mark.line + 1
            result[key] = _to_data(value_node, (*path, key), lines, file)
        return result
    if isinstance(node, yaml.SequenceNode):
        return [_to_data(item, (*path, i), lines, file) for i, item in enumerate(node.value)]
    value = yaml.SafeLoader(" ").construct_object(node)
    if not isinstance(value, (str, int, float, bool, type(None))):
        return str(value)  # dates and the like: let the schema call them the wrong type
    return value


def _first_error(
    exc: ValidationError, data: object, lines: dict[Path_, int], file: str
) -> MissionError:
    """The pydantic error that comes first in the file, rephrased for people."""
    located = []
    for error in exc.errors(include_url=False):
        path = _data_path(error["loc"], data)
        located.append((nearest_line(lines, path), path, error))
    line, path, error = min(located, key=lambda item: (item[0] or 0, len(item[1])))
    return MissionError(file, line, path, _describe(error, path, data))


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


def _describe(error: dict, path: Path_, data: object) -> str:
    """A short message in the vocabulary of mission files."""
    kind = error["type"]
    if kind == "missing":
        return "missing required key"
    if kind == "extra_forbidden":
        close = difflib.get_close_matches(str(path[-1]), known_keys(), n=1, cutoff=0.75)
        return f"unknown key (did you mean '{close[0]}'?)" if close else "unknown key"
    if kind == "union_tag_invalid":
        tag = error["ctx"]["discriminator"].strip("'")
        expected = error["ctx"]["expected_tags"]
        return f"unknown {tag} {error['ctx']['tag']!r} (expected one of {expected})"
    if kind == "union_tag_not_found":
        tag = error["ctx"]["discriminator"].strip("'")
        return f"missing required key '{tag}'"
    if kind == "literal_error":
        return f"must be one of {error['ctx']['expected']}, got {error['input']!r}"
    if kind in ("too_short", "too_long") and isinstance(error.get("input"), list):
        return error["msg"].replace("Tuple", "list").replace("List", "list")
    message = error["msg"]
    if message.startswith("Value error, "):
        message = message[len("Value error, ") :]
    return message[0].lower() + message[1:]
