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
- OpenMP wait policy: PASSIVE (threads that wait for the others sleep instead of spinning).
  With libgomp's default spin-wait, a 2-thread run beside a process that kept one core busy
  fell to a third of its quiet rate; passive waits keep half (the lost core's share) and
  cost a few per cent when the machine is quiet (bench/dem_shared_core.py, figures in
  docs/benchmarks.md). Left alone when OMP_WAIT_POLICY or GOMP_SPINCOUNT is set, or
  DRAGLINE_OMP_DEFAULT_WAIT=1 (libgomp's own default, as before).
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

_WAIT_SET = {"OMP_WAIT_POLICY", "GOMP_SPINCOUNT"} & set(_os.environ)
if not _WAIT_SET and _os.environ.get("DRAGLINE_OMP_DEFAULT_WAIT") != "1":
    # read by libgomp when it loads, at the first parallel kernel (after this import)
    _os.environ["OMP_WAIT_POLICY"] = "PASSIVE"

if "NUMBA_CACHE_DIR" not in _os.environ:
    _digest = _hashlib.sha256(_numba.__version__.encode())
    for _source in sorted(_Path(__file__).parent.glob("*.py")):
        _digest.update(_source.read_bytes())
    _base = _Path(_os.environ.get("XDG_CACHE_HOME", _Path.home() / ".cache"))
    _numba.config.CACHE_DIR = str(_base / "dragline" / f"numba-{_digest.hexdigest()[:16]}")
