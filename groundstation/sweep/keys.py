"""Dotted mission keys (``surface.friction``, ``plan[1].contact.height_m``) and overrides.

A key names one value of a mission file by the path of mapping keys and list indices that
leads to it, written as errors print it (:func:`groundstation.mission.source.format_path`).
Overrides work on the mission's plain data (as read from YAML), never on the validated model:
the overridden data is validated again as a whole mission.

Pure functions; imports only the mission's path type.
"""

from __future__ import annotations

import copy
import re

from groundstation.mission.source import Path_, format_path

_PART = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)")
_INDEX = re.compile(r"\[(\d+)\]")


class KeyPathError(ValueError):
    """A key that is not written right or names nothing in the mission; one line."""


def parse_key(key: str) -> Path_:
    """``'plan[1].contact.height_m'`` → ``('plan', 1, 'contact', 'height_m')``.

    Raises:
        KeyPathError: ``key`` is not dotted names with optional ``[index]`` parts.
    """
    path: list[str | int] = []
    for part in key.split("."):
        match = _PART.fullmatch(part)
        if match is None:
            raise KeyPathError(
                f"{key!r} is not a mission key (dotted names and [index], "
                "as surface.friction or plan[1].contact.height_m)"
            )
        path.append(match.group(1))
        path.extend(int(index) for index in _INDEX.findall(match.group(2)))
    return tuple(path)


def with_overrides(data: dict[str, object], overrides: dict[Path_, object]) -> dict[str, object]:
    """A copy of mission ``data`` with the value at each path replaced (``data`` is kept).

    The parent of every path must be in the mission; the last key of a mapping may be new (the
    mission's validation then says whether it is a key missions have).

    Raises:
        KeyPathError: a path leads through something the mission does not have.
    """
    result = copy.deepcopy(data)
    for path, value in overrides.items():
        parent: object = result
        for depth, part in enumerate(path[:-1]):
            parent = _child(parent, part, path[: depth + 1])
        last = path[-1]
        in_mapping = isinstance(parent, dict) and isinstance(last, str)
        in_list = isinstance(parent, list) and isinstance(last, int) and last < len(parent)
        if in_mapping or in_list:
            parent[last] = value  # type: ignore[index]
        else:
            raise KeyPathError(f"{format_path(path)}: the mission has no such value")
    return result


def _child(node: object, part: str | int, where: Path_) -> object:
    if isinstance(node, dict) and isinstance(part, str) and part in node:
        return node[part]
    if isinstance(node, list) and isinstance(part, int) and part < len(node):
        return node[part]
    raise KeyPathError(f"{format_path(where)}: the mission has no such value")
