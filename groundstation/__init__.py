"""The catenary ground station: models, mission files, control, and the flight loop.

Layers (see docs/architecture.md): pure models (catenary, formation, box, trajectories,
vehicles, feasibility) and mission files here; drivers behind the contract in ``drivers``;
the simulated lab in ``sim``. Nothing here imports ``sim``.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("catenary-groundstation")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0+unknown"
