"""A Numba discrete-element engine for spheres (thesis 3.1-3.2.1, equations 3.1-3.22).

Public entry points live in :mod:`dragline_sim.dem.engine` (``Simulation``) and
:mod:`dragline_sim.dem.contact` (``LinearContactModel``). The contact law is composed per model
(:mod:`dragline_sim.dem.law`) from the pieces of :mod:`dragline_sim.dem.pieces` and
:mod:`dragline_sim.dem.effects`; docs/simulation.md, "Adding a contact piece", shows how.

Two Numba settings are made here, before any kernel is compiled, unless the user set the
corresponding environment variable:

- threading layer: OpenMP first. On this project's 2-core machine Numba's default "workqueue"
  layer ran the short per-step kernels ten times slower (bench/threading_layers.py: 1,027
  against 10,725 steps/s on a 1,500-ball bed, 2 threads; figures in docs/benchmarks.md).
- cache directory: one per hash of this package's sources. Numba's on-disk cache checks only
  the file that defines a kernel, so a kernel that inlines a changed function from another
  module (or reads a changed constant) would otherwise load stale machine code.
"""

import hashlib as _hashlib
import os as _os
from pathlib import Path as _Path

import numba as _numba

if "NUMBA_THREADING_LAYER" not in _os.environ:
    _numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]

if "NUMBA_CACHE_DIR" not in _os.environ:
    _digest = _hashlib.sha256(_numba.__version__.encode())
    for _source in sorted(_Path(__file__).parent.glob("*.py")):
        _digest.update(_source.read_bytes())
    _base = _Path(_os.environ.get("XDG_CACHE_HOME", _Path.home() / ".cache"))
    _numba.config.CACHE_DIR = str(_base / "dragline" / f"numba-{_digest.hexdigest()[:16]}")
