"""One resumable executor for every parameter sweep (bucket fills, bucket comparisons, triaxials).

A sweep is a list of :class:`Task` (a unique key and the keyword arguments of one call) and a
picklable top-level function ``fn(**params) -> dict``. :func:`run_sweep` runs the tasks locally
(a spawn process pool, or in-process with ``workers=1``) or on a Dask cluster, and appends one
JSON line per finished task to a results file::

    {"key": "seed=3", "params": {...}, "result": {...}, "wall_time_s": 12.5,
     "finished_at": "2026-05-01T10:00:00+00:00", "error": null, "traceback": null}

Each line is flushed and fsynced when its task finishes, so a sweep killed at any moment loses at
most the tasks that were running. A rerun reads the file, skips every key already finished with
the same params, and runs the rest: tasks that failed (``error`` holds ``"Type: message"``) are
retried. A key that finished with other params is an error, so one file never mixes two
configurations under one name. Only the sweep's own process writes the file, under an exclusive
lock (POSIX ``flock``), so two sweeps cannot write to the same file at once.
"""

from __future__ import annotations

import fcntl
import json
import logging
import multiprocessing
import os
import pickle
import sys
import time
import traceback
import uuid
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import closing, contextmanager
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import IO, Any

from tqdm import tqdm

from dragline_sim.errors import ConfigError, DraglineSimError
from dragline_sim.files import append_json_line, read_json_lines

__all__ = [
    "ResultsFileError",
    "Task",
    "grid_tasks",
    "load_results",
    "run_sweep",
]

log = logging.getLogger(__name__)

#: Environment variables set to ``threads_per_task`` in local worker processes.
THREAD_ENV_VARS = (
    "NUMBA_NUM_THREADS",
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
)

SweepFn = Callable[..., Mapping[str, Any]]


class ResultsFileError(DraglineSimError):
    """A sweep results file is unreadable, corrupt before its last line, or in use by a sweep."""


def _json_default(obj: Any) -> Any:
    """Turn NumPy scalars and arrays (anything with ``tolist``) into plain JSON values."""
    if hasattr(obj, "tolist"):
        return obj.tolist()
    raise TypeError(f"{type(obj).__name__} is not JSON-serialisable")


def _to_json_value(value: Any, *, allow_nan: bool) -> Any:
    """``value`` as it reads back from JSON (tuples become lists, NumPy values plain numbers).

    Raises ``TypeError`` or ``ValueError`` (NaN/inf with ``allow_nan=False``) when it has no
    JSON form.
    """
    return json.loads(json.dumps(value, default=_json_default, allow_nan=allow_nan))


@dataclass(frozen=True)
class Task:
    """One call of a sweep function.

    Attributes:
        key: unique name of the task in its sweep and results file, e.g. ``"seed=3,rho=1800"``.
        params: keyword arguments of the call; stored as they read back from JSON (tuples become
            lists, NumPy scalars plain numbers), so a rerun compares like with like. NaN and
            infinity are refused: they do not compare equal to themselves.
    """

    key: str
    params: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.key, str) or not self.key:
            raise ConfigError(f"a task key must be a non-empty string, got {self.key!r}")
        if not isinstance(self.params, Mapping) or not all(isinstance(k, str) for k in self.params):
            raise ConfigError(
                f"task {self.key!r}: params must be a mapping of keyword names to values, "
                f"got {self.params!r}"
            )
        try:
            params = _to_json_value(dict(self.params), allow_nan=False)
        except (TypeError, ValueError) as err:
            raise ConfigError(
                f"task {self.key!r}: params must be JSON-serialisable finite values "
                f"(numbers, strings, lists, dicts; pass file paths as str): {err}"
            ) from err
        object.__setattr__(self, "params", params)

    def __hash__(self) -> int:  # params is a dict; equal tasks have equal keys
        return hash(self.key)


def grid_tasks(fixed: Mapping[str, Any] | None = None, **axes: Sequence[Any]) -> list[Task]:
    """The tasks of a full-factorial grid, keyed ``"name=value,..."`` in the axes' order.

    ``grid_tasks({"steps": 2000}, density=[1500, 1800], seed=[1, 2])`` gives four tasks, the
    first ``Task("density=1500,seed=1", {"steps": 2000, "density": 1500, "seed": 1})``.
    """
    fixed = dict(fixed or {})
    if not axes:
        raise ConfigError("grid_tasks needs at least one axis, e.g. seed=[1, 2, 3]")
    clash = sorted(set(fixed) & set(axes))
    if clash:
        raise ConfigError(f"grid_tasks: {clash} given both as fixed params and as axes; keep one")
    combos: list[dict[str, Any]] = [{}]
    for name, values in axes.items():
        if isinstance(values, str | bytes) or len(values) == 0:
            raise ConfigError(f"grid_tasks: axis {name!r} needs a non-empty list of values")
        combos = [{**combo, name: value} for combo in combos for value in values]
    return [Task(",".join(f"{k}={v}" for k, v in c.items()), {**fixed, **c}) for c in combos]


# --- the results file -------------------------------------------------------------------------


def _read_lines(path: Path) -> tuple[list[dict[str, Any]], int]:
    """The records of a results file and the byte length of its sound part.

    A last line that does not parse is torn (a kill during a write cuts a line short) and is
    left out of both; a last line that parses but lacks its newline is a whole record and is
    kept (its length counts, without the newline it lacks). A bad line before the last is
    corruption. Blank lines are skipped.
    """
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return [], 0
    except OSError as err:
        raise ResultsFileError(f"cannot read sweep results {path}: {err}") from err
    try:
        values, sound, _torn = read_json_lines(data, "sweep record")
    except ValueError as err:
        raise ResultsFileError(
            f"{path}, {err}; the file is corrupt. Move it aside, or delete that line to keep "
            "the rest."
        ) from err
    records: list[dict[str, Any]] = []
    for number, value in enumerate(values, start=1):
        if not isinstance(value, dict) or not isinstance(value.get("key"), str):
            raise ResultsFileError(
                f"{path}, record {number} is not a sweep record (not a JSON object with a "
                "string 'key'); the file is corrupt. Move it aside, or delete that line to keep "
                "the rest."
            )
        records.append(value)
    return records, sound


def load_results(results_path: str | Path, *, include_failed: bool = False) -> list[dict[str, Any]]:
    """The records of a results file in the order written, finished ones only unless asked.

    A truncated last line (a sweep killed while writing) is ignored; the file is not changed.
    """
    records, _ = _read_lines(Path(results_path))
    return [r for r in records if include_failed or r.get("error") is None]


@contextmanager
def _locked_results_file(path: Path) -> Iterator[tuple[IO[str], list[dict[str, Any]]]]:
    """Open ``path`` for appending under an exclusive lock, cut off a truncated last line, and
    yield the handle with the records already there."""
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        handle = open(path, "a+", encoding="utf-8")  # closed in the finally below
    except OSError as err:
        raise ResultsFileError(f"cannot open sweep results {path}: {err}") from err
    try:
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as err:
            raise ResultsFileError(
                f"another sweep is writing to {path}; wait for it to end or use another file"
            ) from err
        records, complete = _read_lines(path)
        size = os.path.getsize(path)
        if size != complete:
            # only the torn bytes after the last whole record go; no record is rewritten
            log.warning("%s: dropping a truncated last line (a sweep killed while writing)", path)
            handle.truncate(complete)
            _flush(handle)
        if complete and not _ends_with_newline(path):
            # a whole last record that lost its newline: end its line before appending
            handle.write("\n")
            _flush(handle)
        yield handle, records
    finally:
        handle.close()


def _ends_with_newline(path: Path) -> bool:
    with open(path, "rb") as f:
        f.seek(-1, os.SEEK_END)
        return f.read(1) == b"\n"


def _flush(handle: IO[str]) -> None:
    handle.flush()
    os.fsync(handle.fileno())


def _append(handle: IO[str], record: Mapping[str, Any]) -> None:
    """Write one record as a line (one write call) and force it to disk."""
    append_json_line(handle, record, allow_nan=True)


def _finished_by_key(records: Sequence[Mapping[str, Any]]) -> dict[str, Mapping[str, Any]]:
    """The first finished (error-free) record of each key."""
    finished: dict[str, Mapping[str, Any]] = {}
    for record in records:
        if record.get("error") is None:
            finished.setdefault(record["key"], record)
    return finished


def _check_tasks(
    tasks: Sequence[Task], finished: Mapping[str, Mapping[str, Any]], path: Path
) -> None:
    seen: set[str] = set()
    for task in tasks:
        if not isinstance(task, Task):
            raise ConfigError(f"run_sweep takes a list of Task, got {task!r}")
        if task.key in seen:
            raise ConfigError(f"task key {task.key!r} appears twice in the sweep; keys are unique")
        seen.add(task.key)
        done = finished.get(task.key)
        if done is not None and done.get("params") != task.params:
            raise ConfigError(
                f"task {task.key!r} already finished in {path} with params {done.get('params')}, "
                f"now given {task.params}. Give changed tasks new keys, or write to a new results "
                "file, so results of two configurations are not mixed."
            )


# --- running one task (in a worker) -----------------------------------------------------------


def _set_thread_env(threads: int) -> None:
    """Process-pool initializer: cap the thread pools of a fresh worker before it imports them."""
    for name in THREAD_ENV_VARS:
        os.environ[name] = str(threads)


@contextmanager
def _numba_threads(threads: int | None) -> Iterator[None]:
    """Use ``threads`` Numba threads in this thread for the duration, if Numba is installed."""
    if threads is None:
        yield
        return
    try:
        import numba
    except ImportError:
        yield
        return
    previous = numba.get_num_threads()
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    try:
        yield
    finally:
        numba.set_num_threads(previous)


def _execute(fn: SweepFn, params: Mapping[str, Any], threads: int | None) -> dict[str, Any]:
    """Call ``fn(**params)`` and return the outcome fields of its record; never raises."""
    start = time.perf_counter()
    result: Any = None
    error = trace = None
    try:
        with _numba_threads(threads):
            raw = fn(**params)
        if not isinstance(raw, Mapping):
            name = getattr(fn, "__name__", repr(fn))
            raise TypeError(f"a sweep function must return a dict, {name} gave {raw!r}")
        result = _to_json_value(dict(raw), allow_nan=True)
    except Exception as err:  # recorded; the sweep goes on
        result = None
        error = f"{type(err).__name__}: {err}"
        trace = traceback.format_exc()
    return {
        "result": result,
        "wall_time_s": time.perf_counter() - start,
        "finished_at": datetime.now(UTC).isoformat(timespec="seconds"),
        "error": error,
        "traceback": trace,
    }


def _lost(err: BaseException) -> dict[str, Any]:
    """Outcome fields for a task whose worker never answered (a crash, a lost worker)."""
    return {
        "result": None,
        "wall_time_s": None,
        "finished_at": datetime.now(UTC).isoformat(timespec="seconds"),
        "error": f"{type(err).__name__}: {err}",
        "traceback": "".join(traceback.format_exception(err)),
    }


# --- executors: each yields (task, outcome fields) as tasks finish ----------------------------

Outcomes = Iterator[tuple[Task, dict[str, Any]]]


def _run_in_process(fn: SweepFn, tasks: Sequence[Task], threads: int | None) -> Outcomes:
    for task in tasks:
        yield task, _execute(fn, task.params, threads)


def _run_process_pool(
    fn: SweepFn, tasks: Sequence[Task], workers: int, threads: int | None
) -> Outcomes:
    """At most ``workers`` tasks in flight, so a crash (``BrokenProcessPool``) is charged only to
    the tasks that were running; the pool is then replaced and the sweep goes on."""
    context = multiprocessing.get_context("spawn")
    pending = list(reversed(tasks))

    def new_pool() -> ProcessPoolExecutor:
        if threads is None:
            return ProcessPoolExecutor(max_workers=workers, mp_context=context)
        return ProcessPoolExecutor(
            max_workers=workers,
            mp_context=context,
            initializer=_set_thread_env,
            initargs=(threads,),
        )

    pool = new_pool()
    running: dict[Future[dict[str, Any]], Task] = {}
    try:
        while pending or running:
            while pending and len(running) < workers:
                task = pending.pop()
                running[pool.submit(_execute, fn, task.params, threads)] = task
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            broken = False
            for future in done:
                task = running.pop(future)
                try:
                    yield task, future.result()
                except BrokenProcessPool as err:
                    broken = True
                    yield task, _lost(err)
            if broken:
                for task in running.values():
                    yield task, _lost(BrokenProcessPool("a worker process died beside this task"))
                running.clear()
                pool.shutdown(wait=True)
                pool = new_pool()
    finally:
        pool.shutdown(wait=False, cancel_futures=True)


@contextmanager
def _dask_client(scheduler: Any) -> Iterator[Any]:
    """A ``distributed.Client`` for an address, a cluster object or a client (kept open)."""
    import distributed

    if isinstance(scheduler, distributed.Client):
        yield scheduler
        return
    if not isinstance(scheduler, str | distributed.deploy.Cluster):
        raise ConfigError(
            "scheduler must be a Dask scheduler address ('tcp://host:8786'), a distributed.Client "
            f"or a Dask cluster (e.g. LocalCluster), got {scheduler!r}"
        )
    try:
        client = distributed.Client(scheduler)
    except OSError as err:
        raise ConfigError(f"cannot reach the Dask scheduler {scheduler!r}: {err}") from err
    try:
        yield client
    finally:
        client.close()


def _run_dask(
    fn: SweepFn, tasks: Sequence[Task], scheduler: Any, threads: int | None, description: str
) -> Outcomes:
    import distributed

    with _dask_client(scheduler) as client:
        run_id = uuid.uuid4().hex[:8]
        futures = {
            client.submit(
                _execute,
                fn,
                task.params,
                threads,
                key=f"{description}-{task.key}-{run_id}",
                pure=False,
            ): task
            for task in tasks
        }
        try:
            for future in distributed.as_completed(futures):
                task = futures.pop(future)
                try:
                    outcome = future.result()
                except Exception as err:  # KilledWorker, lost connection
                    outcome = _lost(err)
                future.release()
                yield task, outcome
        finally:
            client.cancel(list(futures))


# --- the sweep --------------------------------------------------------------------------------


def _check_options(fn: SweepFn, scheduler: Any, workers: int, threads_per_task: int | None) -> None:
    if not callable(fn):
        raise ConfigError(f"run_sweep needs a function to call, got {fn!r}")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"workers must be an integer >= 1, got {workers!r}")
    if threads_per_task is not None and (
        isinstance(threads_per_task, bool)
        or not isinstance(threads_per_task, int)
        or threads_per_task < 1
    ):
        raise ConfigError(
            f"threads_per_task must be None or an integer >= 1, got {threads_per_task!r}"
        )
    if scheduler is None and workers > 1:
        try:
            pickle.dumps(fn)
        except (pickle.PicklingError, AttributeError, TypeError) as err:
            raise ConfigError(
                f"{fn!r} cannot be sent to worker processes ({err}). Define it at the top level of "
                "an importable module (not a lambda, a nested function or in `python -c`), or run "
                "with workers=1."
            ) from err


def run_sweep(
    fn: SweepFn,
    tasks: Sequence[Task],
    results_path: str | Path,
    *,
    scheduler: Any = None,
    workers: int = 2,
    threads_per_task: int | None = None,
    progress: bool = True,
    description: str = "sweep",
) -> list[dict[str, Any]]:
    """Run ``fn(**task.params)`` for every task not yet finished in ``results_path``.

    Args:
        fn: a picklable top-level function returning a JSON-serialisable dict (NumPy scalars and
            arrays are converted; NaN is stored as Python's JSON does).
        tasks: the sweep; keys unique.
        results_path: JSON Lines file, created if missing, appended to as tasks finish.
        scheduler: ``None`` to run locally; else a Dask scheduler address (``"tcp://host:8786"``),
            a ``distributed.Client`` (left open) or a Dask cluster object such as ``LocalCluster``.
        workers: local worker processes (spawned, so Numba threads start clean); ``1`` runs the
            tasks in this process, one after the other (easiest to debug). Ignored with Dask.
        threads_per_task: Numba threads per task. Local workers also get ``NUMBA_NUM_THREADS``,
            ``OMP_NUM_THREADS`` (and the BLAS ones) set before they import anything; in-process
            and on Dask workers only ``numba.set_num_threads`` applies, for the task's duration
            (start Dask workers with those variables set to cap OpenMP too). ``None`` leaves the
            thread counts alone: with several workers, set it to cores // workers.
        progress: show a tqdm bar with the failures so far.
        description: label of the progress bar and of the Dask task keys.

    Returns:
        The finished records of ``tasks`` (earlier runs' and this run's), in task order. Tasks
        that failed are recorded in the file with their error, are not returned, and are retried
        by the next run.

    Raises:
        ConfigError: bad options, duplicate keys, or a key finished earlier with other params.
        ResultsFileError: the results file is corrupt or another sweep is writing to it.
    """
    _check_options(fn, scheduler, workers, threads_per_task)
    path = Path(results_path)
    tasks = list(tasks)
    with _locked_results_file(path) as (handle, records):
        finished = _finished_by_key(records)
        _check_tasks(tasks, finished, path)
        todo = [task for task in tasks if task.key not in finished]
        bar = tqdm(
            total=len(tasks),
            initial=len(tasks) - len(todo),
            desc=description,
            unit="task",
            disable=not progress,
            file=sys.stderr,
            postfix={"failed": 0},
        )
        outcomes = _outcomes(fn, todo, scheduler, workers, threads_per_task, description)
        failed = 0
        with bar, closing(outcomes):
            for task, outcome in outcomes:
                record = {"key": task.key, "params": task.params, **outcome}
                _append(handle, record)
                if record["error"] is None:
                    finished[task.key] = record
                else:
                    failed += 1
                    log.warning("%s: task %r failed: %s", description, task.key, record["error"])
                    bar.set_postfix(failed=failed, refresh=False)
                bar.update()
    return [dict(finished[task.key]) for task in tasks if task.key in finished]


def _outcomes(
    fn: SweepFn,
    todo: Sequence[Task],
    scheduler: Any,
    workers: int,
    threads: int | None,
    description: str,
) -> Outcomes:
    """The outcomes of ``todo`` as they finish, from the executor the options ask for."""
    if not todo:
        return _run_in_process(fn, todo, threads)  # nothing to start
    if scheduler is not None:
        return _run_dask(fn, todo, scheduler, threads, description)
    if workers == 1:
        return _run_in_process(fn, todo, threads)
    return _run_process_pool(fn, todo, min(workers, len(todo)), threads)
