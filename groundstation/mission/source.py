"""A validated mission together with where each of its fields stands in the file.

Errors and warnings about a mission are located by file, 1-based line and field path, and
print as ``FILE:LINE: field.path: what is wrong`` — always one line: characters that do not
print (a newline in a file name, a control character in a key) are shown escaped, as ``\\n``.
"""

from __future__ import annotations

from dataclasses import dataclass

from groundstation.mission.schema import Mission

Path_ = tuple[str | int, ...]


@dataclass(frozen=True, slots=True)
class Finding:
    """Something said about a mission, located by file, line (1-based) and field path."""

    file: str
    line: int | None
    path: Path_
    message: str

    def __str__(self) -> str:
        where = self.file if self.line is None else f"{self.file}:{self.line}"
        field = format_path(self.path)
        text = f"{where}: {field}: {self.message}" if field else f"{where}: {self.message}"
        return printable(text)


class MissionError(Exception):
    """A mission file that cannot be flown; ``finding`` says where and why."""

    def __init__(self, file: str, line: int | None, path: Path_, message: str) -> None:
        self.finding = Finding(file, line, path, message)
        super().__init__(str(self.finding))


def printable(text: str) -> str:
    """``text`` with every character that does not print escaped as Python would (``\\n``)."""
    if text.isprintable():
        return text
    return "".join(char if char.isprintable() else ascii(char)[1:-1] for char in text)


def format_path(path: Path_) -> str:
    """('plan', 2, 'path', 'radius_m') → 'plan[2].path.radius_m'."""
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else part)
    return text


@dataclass(frozen=True, slots=True)
class LoadedMission:
    """A validated mission with the line of every field, for later warnings."""

    mission: Mission
    file: str
    lines: dict[Path_, int]

    def error(self, path: Path_, message: str) -> MissionError:
        """An error located at ``path``."""
        return MissionError(self.file, nearest_line(self.lines, path), path, message)

    def warning(self, path: Path_, message: str) -> Finding:
        """A warning located at ``path``."""
        return Finding(self.file, nearest_line(self.lines, path), path, message)


def nearest_line(lines: dict[Path_, int], path: Path_) -> int | None:
    """Line of the field at ``path``, or of its nearest ancestor present in the file."""
    while path and path not in lines:
        path = path[:-1]
    return lines.get(path)
