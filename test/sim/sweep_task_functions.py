"""Module-level task functions for test_sweep.py: importable by spawned and Dask workers.

Every call appends its key to ``<marker_dir>/<key>.calls`` first, so a test counts executions.
"""

from __future__ import annotations

import os
import time
from pathlib import Path


def _mark(marker_dir: str, key: str) -> None:
    with open(Path(marker_dir) / f"{key}.calls", "a", encoding="utf-8") as f:
        f.write(f"{os.getpid()}\n")


def calls(marker_dir: str | Path, key: str) -> int:
    """How many times the task ``key`` was executed."""
    path = Path(marker_dir) / f"{key}.calls"
    return len(path.read_text().splitlines()) if path.exists() else 0


def square(key: str, marker_dir: str, x: float, sleep_s: float = 0.0) -> dict:
    """``{"square": x * x}`` after ``sleep_s`` seconds."""
    _mark(marker_dir, key)
    time.sleep(sleep_s)
    return {"square": x * x, "pid": os.getpid()}


def fail_unless_flag(key: str, marker_dir: str, flag: str, x: float) -> dict:
    """Raises ``ValueError`` while the file ``flag`` does not exist, then returns ``x``."""
    _mark(marker_dir, key)
    if not Path(flag).exists():
        raise ValueError(f"flag {flag} missing")
    return {"x": x}


def thread_settings(key: str, marker_dir: str) -> dict:
    """The worker's thread environment and Numba's thread count."""
    _mark(marker_dir, key)
    import numba

    return {
        "env": os.environ.get("NUMBA_NUM_THREADS"),
        "omp": os.environ.get("OMP_NUM_THREADS"),
        "numba": numba.get_num_threads(),
        "pid": os.getpid(),
    }


def square_tasks(marker_dir: str | Path, n: int, sleep_s: float = 0.0) -> list:
    """Tasks ``k0 .. k{n-1}`` of :func:`square` (the same list in a test and its subprocess)."""
    from dragline_sim.sweep import Task

    return [
        Task(f"k{i}", {"key": f"k{i}", "marker_dir": str(marker_dir), "x": i, "sleep_s": sleep_s})
        for i in range(n)
    ]


def crash_or_square(key: str, marker_dir: str, x: float, crash: bool = False) -> dict:
    """Kills its worker process outright (like a segfault or the OOM killer) when ``crash``."""
    _mark(marker_dir, key)
    if crash:
        time.sleep(0.2)  # let the other worker pick up a task first
        os._exit(3)
    return {"square": x * x}
