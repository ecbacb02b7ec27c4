"""Fixtures of the log tests: Foxglove's official JSON Schemas, fetched with npm and node.

The schemas come from the npm package ``@foxglove/schemas`` (MIT), whose
``dist/jsonschema/index.js`` needs ``tslib``. Both packages are packed with ``npm pack`` into
``.cache/foxglove-schemas/`` at the repository's root (kept between runs, ignored by git) and
unpacked with :mod:`tarfile`; ``node`` then prints the schemas as JSON. Without npm or node
the tests that need them fail: CI installs both.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tarfile
from pathlib import Path
from typing import Any

import pytest

FOXGLOVE_SCHEMAS = "@foxglove/schemas@2.1.0"
OFFICIAL_NAMES = ("FrameTransforms", "SceneUpdate", "Log")
CACHE = Path(__file__).resolve().parents[3] / ".cache" / "foxglove-schemas"


def _tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        pytest.fail(
            f"'{name}' is not installed: the log tests need npm and node to fetch Foxglove's "
            f"official schemas ({FOXGLOVE_SCHEMAS}). Install Node.js and npm "
            "(Debian: apt-get install nodejs npm); CI installs them.",
            pytrace=False,
        )
    return path


def _packed(npm: str, spec: str, pattern: str) -> Path:
    """The tarball of an npm package in the cache, packing it if it is not there yet."""
    found = sorted(CACHE.glob(pattern))
    if found:
        return found[-1]
    result = subprocess.run(
        [npm, "pack", spec, "--json", "--pack-destination", str(CACHE)],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    if result.returncode != 0:
        pytest.fail(f"npm pack {spec} failed:\n{result.stderr}", pytrace=False)
    return CACHE / json.loads(result.stdout)[0]["filename"]


def _unpacked(tarball: Path, destination: Path) -> Path:
    """The package directory of an npm tarball, unpacked to ``destination`` once."""
    if not destination.is_dir():
        staging = destination.with_name(destination.name + ".unpacking")
        shutil.rmtree(staging, ignore_errors=True)
        with tarfile.open(tarball) as archive:
            archive.extractall(staging, filter="data")
        destination.parent.mkdir(parents=True, exist_ok=True)
        (staging / "package").rename(destination)
        shutil.rmtree(staging)
    return destination


@pytest.fixture(scope="session")
def official_schemas() -> dict[str, dict[str, Any]]:
    """Foxglove's own schemas by name: foxglove.FrameTransforms, foxglove.SceneUpdate, …"""
    npm, node = _tool("npm"), _tool("node")
    CACHE.mkdir(parents=True, exist_ok=True)
    schemas = _unpacked(
        _packed(npm, FOXGLOVE_SCHEMAS, "foxglove-schemas-2.1.0.tgz"), CACHE / "schemas-2.1.0"
    )
    _unpacked(_packed(npm, "tslib", "tslib-*.tgz"), CACHE / "node_modules" / "tslib")
    script = (
        f"const s = require({json.dumps(str(schemas / 'dist' / 'jsonschema' / 'index.js'))});"
        f"process.stdout.write(JSON.stringify([{', '.join(f's.{n}' for n in OFFICIAL_NAMES)}]));"
    )
    result = subprocess.run(
        [node, "-e", script],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
        env={**os.environ, "NODE_PATH": str(CACHE / "node_modules")},
    )
    if result.returncode != 0:
        pytest.fail(f"node could not load {FOXGLOVE_SCHEMAS}:\n{result.stderr}", pytrace=False)
    return {schema["title"]: schema for schema in json.loads(result.stdout)}
