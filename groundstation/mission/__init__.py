"""Mission files: the YAML schema, its loader with located errors, the resolved plan.

Must not import drivers, the simulator or anything that does I/O beyond reading the file.
"""

from groundstation.mission.loader import load_mission, parse_mission
from groundstation.mission.schema import Mission
from groundstation.mission.source import Finding, LoadedMission, MissionError

__all__ = ["Finding", "LoadedMission", "Mission", "MissionError", "load_mission", "parse_mission"]
