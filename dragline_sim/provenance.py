"""What a cached result was made with: the code version and a digest of its settings.

A cache of simulator results (a sweep's results file) may reuse a record only if it was made by
the same code with the same settings. :func:`code_version` digests the source files of the
simulator's packages, so any edit to them gives a new version; :func:`settings_key` digests
the settings (with the version among them), so a task keyed by it can never be answered by a
record made otherwise: a stale record has another key and is recomputed, never reused.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from dragline_sim.errors import ConfigError

__all__ = ["SIMULATOR_PACKAGES", "code_version", "settings_key"]

#: The packages whose code makes a DEM result: the engine and the triaxial lab.
SIMULATOR_PACKAGES = ("dragline_sim.dem", "dragline_sim.triaxial")

DIGEST_CHARS = 16  # 64 bits of SHA-256: ample for telling versions and settings apart


def _source_files(package: str) -> tuple[Path, list[Path]]:
    """The package's folder and its ``.py`` files (sorted, ``__pycache__`` left out)."""
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.submodule_search_locations:
        raise ConfigError(f"code_version: {package!r} is not an importable package")
    root = Path(next(iter(spec.submodule_search_locations)))
    files = sorted(p for p in root.rglob("*.py") if "__pycache__" not in p.parts)
    return root, files


def code_version(packages: Iterable[str] = SIMULATOR_PACKAGES) -> str:
    """A short SHA-256 digest (16 hex digits) of the source of ``packages``: each file's path
    (relative to its package, so the checkout's location does not matter) and bytes, in sorted
    order. Any change to a file, a new file or a removed one gives another version."""
    digest = hashlib.sha256()
    for package in sorted(packages):
        root, files = _source_files(package)
        for path in files:
            relative = f"{package}/{path.relative_to(root).as_posix()}"
            data = path.read_bytes()
            digest.update(f"{relative}\0{len(data)}\0".encode())
            digest.update(data)
    return digest.hexdigest()[:DIGEST_CHARS]


def settings_key(settings: Mapping[str, Any]) -> str:
    """A short SHA-256 digest (16 hex digits) of JSON ``settings`` with sorted keys: equal
    settings (as they read back from JSON: tuples as lists) give equal keys."""
    try:
        text = json.dumps(settings, sort_keys=True, separators=(",", ":"), allow_nan=False)
    except (TypeError, ValueError) as err:
        raise ConfigError(f"settings_key needs JSON settings (finite numbers): {err}") from err
    return hashlib.sha256(text.encode()).hexdigest()[:DIGEST_CHARS]
