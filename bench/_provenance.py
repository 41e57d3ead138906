"""What produced a result file: commit, machine, package versions, command line, configuration.

Every summary a run writes (``summary.json`` of ``groundmap bench`` and of
the suite, ``tracking.json``) carries this under ``"provenance"``, so that
a number read later (``groundmap report``) can say where it came from. A
field that cannot be known (no git checkout, say) is None, never guessed.
"""

from __future__ import annotations

import hashlib
import json
import shlex
import subprocess
import sys
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

import psutil

from ._machine import machine

#: The distributions whose versions a result depends on (the numerical stack and the file formats).
PACKAGES = ("groundmap", "numpy", "scipy", "opencv-python-headless", "scikit-image", "pandas", "mcap", "zarr")


def git_commit(folder: Path | None = None) -> str | None:
    """The commit of the source tree groundmap runs from, ``+dirty`` when tracked files differ; None
    outside a git checkout (an installed wheel)."""
    folder = folder or Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "-C", str(folder), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(folder), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("+dirty" if dirty else "") if head else None


def package_versions() -> dict[str, str | None]:
    """Installed version of each of :data:`PACKAGES` (None when not installed)."""
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def method_options(matrix) -> dict[str, dict]:
    """Per row label: the registered method or preset and every config option it ran with (defaults,
    the preset's overrides, then the matrix's own)."""
    from ..methods._registry import describe

    return {spec.label: {"method": spec.method, "options": {**describe(spec.method)[1], **spec.config_dict()}}
            for spec in matrix.methods}


def config_hash(config: dict) -> str:
    """A short digest of ``config`` (sorted JSON): two runs with the same hash ran the same settings."""
    text = json.dumps(config, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def provenance(matrix=None) -> dict:
    """The provenance record of a run of ``matrix`` (:class:`bench._matrix.Matrix`; None for a run
    without one, such as the tracking table)."""
    config = {}
    if matrix is not None:
        config = {"methods": method_options(matrix), "tolerance_mm": matrix.tolerance_mm,
                  "crops": list(matrix.crops), "parts": list(matrix.parts)}
    info = {**machine(), "memory_gb": round(psutil.virtual_memory().total / 2 ** 30, 1)}
    return {"commit": git_commit(), "command": shlex.join([Path(sys.argv[0]).name, *sys.argv[1:]]),
            "machine": info, "packages": package_versions(), "config": json.loads(json.dumps(config, default=str)),
            "config_hash": config_hash(config) if config else None,
            "recorded_at": datetime.now(timezone.utc).isoformat(timespec="seconds")}
