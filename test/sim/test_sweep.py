"""The sweep executor: JSON Lines results, resume after a kill, failures, local and Dask runs."""

from __future__ import annotations

import fcntl
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import sweep_task_functions as f

from dragline_sim.errors import ConfigError
from dragline_sim.sweep import ResultsFileError, Task, grid_tasks, load_results, run_sweep

HERE = Path(__file__).resolve().parent
RECORD_FIELDS = {"key", "params", "result", "wall_time_s", "finished_at", "error", "traceback"}


@pytest.fixture
def markers(tmp_path: Path) -> Path:
    path = tmp_path / "calls"
    path.mkdir()
    return path


def _lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_results_are_appended_and_finished_keys_skipped_on_rerun(tmp_path, markers):
    results = tmp_path / "out" / "results.jsonl"
    first = run_sweep(f.square, f.square_tasks(markers, 3), results, workers=1, progress=False)

    assert [r["key"] for r in first] == ["k0", "k1", "k2"]
    assert [r["result"]["square"] for r in first] == [0, 1, 4]
    lines = _lines(results)
    assert len(lines) == 3
    for line in lines:
        assert set(line) == RECORD_FIELDS
        assert line["error"] is None and line["traceback"] is None
        assert line["wall_time_s"] >= 0
        assert line["finished_at"].endswith("+00:00")

    tasks = f.square_tasks(markers, 4)
    second = run_sweep(f.square, tasks[::-1], results, workers=1, progress=False)

    assert [r["key"] for r in second] == ["k3", "k2", "k1", "k0"]  # task order
    assert [f.calls(markers, t.key) for t in tasks] == [1, 1, 1, 1]
    assert len(_lines(results)) == 4
    assert load_results(results) == _lines(results)


def test_process_pool_runs_tasks_in_other_processes(tmp_path, markers):
    records = run_sweep(
        f.square, f.square_tasks(markers, 4), tmp_path / "r.jsonl", workers=2, progress=False
    )

    assert [r["result"]["square"] for r in records] == [0, 1, 4, 9]
    assert os.getpid() not in {r["result"]["pid"] for r in records}


def test_resume_after_sigkill_runs_every_key_exactly_once(tmp_path, markers):
    results = tmp_path / "results.jsonl"
    n = 10
    script = textwrap.dedent(
        f"""
        import sys
        sys.path.insert(0, {str(HERE)!r})
        import sweep_task_functions as f
        from dragline_sim.sweep import run_sweep
        tasks = f.square_tasks({str(markers)!r}, {n}, sleep_s=0.3)
        run_sweep(f.square, tasks, {str(results)!r}, workers=2, progress=False)
        """
    )
    with open(tmp_path / "stderr.txt", "w") as stderr:
        # Own session, so the kill takes the pool's worker processes down with the sweep.
        proc = subprocess.Popen(
            [sys.executable, "-c", script], stderr=stderr, start_new_session=True
        )
        try:
            deadline = time.monotonic() + 30
            while not (results.exists() and results.read_text().count("\n") >= 3):
                assert proc.poll() is None, (tmp_path / "stderr.txt").read_text()
                assert time.monotonic() < deadline, "the sweep wrote no results in 30 s"
                time.sleep(0.02)
        finally:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    before = {r["key"] for r in load_results(results)}
    assert 3 <= len(before) < n, "the kill should land mid-sweep"

    tasks = f.square_tasks(markers, n, sleep_s=0.3)  # the killed sweep, unchanged
    records = run_sweep(f.square, tasks, results, workers=2, progress=False)

    assert [r["key"] for r in records] == [t.key for t in tasks]
    finished_keys = [line["key"] for line in _lines(results) if line["error"] is None]
    assert sorted(finished_keys) == sorted(t.key for t in tasks)  # each exactly once
    assert all(f.calls(markers, key) == 1 for key in before)
    assert all(f.calls(markers, t.key) >= 1 for t in tasks)


def test_truncated_last_line_is_ignored_and_rewritten(tmp_path, markers):
    results = tmp_path / "results.jsonl"
    tasks = f.square_tasks(markers, 3)
    run_sweep(f.square, tasks[:2], results, workers=1, progress=False)
    with open(results, "a") as out:
        out.write('{"key": "k2", "params": {"key": "k2", "mar')  # killed during the write

    assert [r["key"] for r in load_results(results)] == ["k0", "k1"]
    records = run_sweep(f.square, tasks, results, workers=1, progress=False)

    assert [r["key"] for r in records] == ["k0", "k1", "k2"]
    assert [line["key"] for line in _lines(results)] == ["k0", "k1", "k2"]
    assert [f.calls(markers, t.key) for t in tasks] == [1, 1, 1]


def test_a_bad_line_before_the_last_is_corruption(tmp_path, markers):
    results = tmp_path / "results.jsonl"
    run_sweep(f.square, f.square_tasks(markers, 2), results, workers=1, progress=False)
    lines = results.read_text().splitlines()
    results.write_text(lines[0] + "\nnot json\n" + lines[1] + "\n")

    with pytest.raises(ResultsFileError, match="line 2 is not a sweep record"):
        load_results(results)


def test_a_key_finished_with_other_params_is_a_config_error(tmp_path, markers):
    results = tmp_path / "results.jsonl"
    run_sweep(f.square, f.square_tasks(markers, 2), results, workers=1, progress=False)
    changed = [Task("k1", {"key": "k1", "marker_dir": str(markers), "x": 7})]

    with pytest.raises(ConfigError, match="'k1' already finished .* new keys"):
        run_sweep(f.square, changed, results, workers=1, progress=False)
    assert f.calls(markers, "k1") == 1


def test_a_failing_task_is_recorded_the_sweep_goes_on_and_it_is_retried(tmp_path, markers):
    results = tmp_path / "results.jsonl"
    flag = tmp_path / "flag"
    tasks = [
        Task(
            key,
            {
                "key": key,
                "marker_dir": str(markers),
                "flag": str(flag if key == "bad" else results),
                "x": x,
            },
        )
        for key, x in [("a", 1), ("bad", 2), ("c", 3)]
    ]

    first = run_sweep(f.fail_unless_flag, tasks, results, workers=1, progress=False)

    assert [r["key"] for r in first] == ["a", "c"]
    failed = [line for line in _lines(results) if line["error"] is not None]
    assert [line["key"] for line in failed] == ["bad"]
    assert failed[0]["error"].startswith("ValueError: flag") and failed[0]["result"] is None
    assert "fail_unless_flag" in failed[0]["traceback"]

    flag.touch()
    second = run_sweep(f.fail_unless_flag, tasks, results, workers=1, progress=False)

    assert [r["key"] for r in second] == ["a", "bad", "c"]
    assert second[1]["result"] == {"x": 2}
    assert [f.calls(markers, k) for k in ("a", "bad", "c")] == [1, 2, 1]
    assert len(load_results(results, include_failed=True)) == 4


def test_a_crashed_worker_fails_its_tasks_and_the_sweep_goes_on(tmp_path, markers):
    results = tmp_path / "results.jsonl"
    tasks = [
        Task(k, {"key": k, "marker_dir": str(markers), "x": x, "crash": k == "crash"})
        for k, x in [("crash", 0), ("k1", 1), ("k2", 2), ("k3", 3), ("k4", 4)]
    ]

    first = run_sweep(f.crash_or_square, tasks, results, workers=2, progress=False)

    failed = {
        r["key"]: r["error"] for r in load_results(results, include_failed=True) if r["error"]
    }
    assert "BrokenProcessPool" in failed["crash"]
    assert len(failed) <= 2  # the crash, and at most the task running beside it
    assert {r["key"] for r in first} == {t.key for t in tasks} - set(failed)
    assert len(first) >= 3  # a fresh pool ran the tasks after the crash

    fixed = [Task(t.key, {**t.params, "crash": False}) for t in tasks]
    second = run_sweep(f.crash_or_square, fixed, results, workers=2, progress=False)
    assert [r["result"]["square"] for r in second] == [0, 1, 4, 9, 16]


def test_a_result_that_is_not_a_dict_is_a_recorded_failure(tmp_path):
    records = run_sweep(
        _not_a_dict, [Task("t", {})], tmp_path / "r.jsonl", workers=1, progress=False
    )

    assert records == []
    error = load_results(tmp_path / "r.jsonl", include_failed=True)[0]["error"]
    assert error == "TypeError: a sweep function must return a dict, _not_a_dict gave 3"


def test_numpy_values_are_stored_as_plain_json(tmp_path):
    task = Task("t", {"xs": np.arange(3), "rho": np.float64(1800.0), "pair": (1, 2)})

    assert task.params == {"xs": [0, 1, 2], "rho": 1800.0, "pair": [1, 2]}
    records = run_sweep(dict, [task], tmp_path / "r.jsonl", workers=1, progress=False)
    assert records[0]["result"] == task.params


def test_bad_tasks_and_options_are_config_errors(tmp_path):
    path = tmp_path / "r.jsonl"
    with pytest.raises(ConfigError, match="JSON-serialisable"):
        Task("t", {"path": Path("x")})
    with pytest.raises(ConfigError, match="finite"):
        Task("t", {"x": float("nan")})
    with pytest.raises(ConfigError, match="non-empty string"):
        Task("", {})
    with pytest.raises(ConfigError, match="appears twice"):
        run_sweep(dict, [Task("t", {}), Task("t", {})], path, workers=1, progress=False)
    with pytest.raises(ConfigError, match="workers must be"):
        run_sweep(dict, [Task("t", {})], path, workers=0, progress=False)
    with pytest.raises(ConfigError, match="top level of an importable module"):
        run_sweep(lambda: {}, [Task("t", {})], path, workers=2, progress=False)
    with pytest.raises(ConfigError, match="scheduler must be"):
        run_sweep(dict, [Task("t", {})], path, scheduler=8786, progress=False)


def test_a_results_file_in_use_by_another_sweep_is_refused(tmp_path):
    path = tmp_path / "r.jsonl"
    with open(path, "a") as other:
        fcntl.flock(other.fileno(), fcntl.LOCK_EX)
        with pytest.raises(ResultsFileError, match="another sweep is writing"):
            run_sweep(dict, [Task("t", {})], path, workers=1, progress=False)


def test_threads_per_task_sets_the_worker_thread_environment(tmp_path, markers):
    tasks = [Task(k, {"key": k, "marker_dir": str(markers)}) for k in ("a", "b")]

    pooled = run_sweep(
        f.thread_settings,
        tasks,
        tmp_path / "p.jsonl",
        workers=2,
        threads_per_task=1,
        progress=False,
    )
    assert [(r["result"]["env"], r["result"]["omp"], r["result"]["numba"]) for r in pooled] == [
        ("1", "1", 1)
    ] * 2

    import numba

    before = numba.get_num_threads()
    local = run_sweep(
        f.thread_settings,
        tasks[:1],
        tmp_path / "l.jsonl",
        workers=1,
        threads_per_task=1,
        progress=False,
    )
    assert local[0]["result"]["numba"] == 1
    assert numba.get_num_threads() == before


def test_grid_tasks_is_the_full_factorial_in_axis_order():
    tasks = grid_tasks({"steps": 10}, density=[1500, 1800], seed=[1, 2])

    assert [t.key for t in tasks] == [
        "density=1500,seed=1",
        "density=1500,seed=2",
        "density=1800,seed=1",
        "density=1800,seed=2",
    ]
    assert tasks[0].params == {"steps": 10, "density": 1500, "seed": 1}
    with pytest.raises(ConfigError, match="both as fixed params and as axes"):
        grid_tasks({"seed": 1}, seed=[1])


def test_progress_bar_shows_done_and_failed(tmp_path, capsys):
    tasks = [Task("ok", {"x": 1}), Task("bad", {"y": 2})]
    run_sweep(_fail_on_y, tasks, tmp_path / "r.jsonl", workers=1, description="demo")
    err = capsys.readouterr().err

    assert "demo" in err and "2/2" in err and "failed=1" in err


def _fail_on_y(**params) -> dict:
    if "y" in params:
        raise RuntimeError("no y")
    return params


def _not_a_dict(**params) -> int:
    return 3


# --- Dask -------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def dask_cluster():
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
    )
    yield cluster
    cluster.close()


def test_dask_cluster_runs_records_failures_and_resumes(tmp_path, markers, dask_cluster):
    import distributed

    results = tmp_path / "results.jsonl"
    flag = tmp_path / "flag"
    tasks = f.square_tasks(markers, 3) + [
        Task("bad", {"key": "bad", "marker_dir": str(markers), "flag": str(flag), "x": 5})
    ]

    def fn(**params):  # one function for both kinds of task; cloudpickle sends it by value
        return (f.fail_unless_flag if "flag" in params else f.square)(**params)

    first = run_sweep(fn, tasks, results, scheduler=dask_cluster, progress=False)
    assert [r["key"] for r in first] == ["k0", "k1", "k2"]
    assert [r["result"]["square"] for r in first] == [0, 1, 4]
    assert os.getpid() not in {r["result"]["pid"] for r in first}
    (failed,) = [r for r in load_results(results, include_failed=True) if r["key"] == "bad"]
    assert failed["error"].startswith("ValueError: flag")

    flag.touch()
    second = run_sweep(fn, tasks, results, scheduler=dask_cluster.scheduler_address, progress=False)
    assert [r["key"] for r in second] == ["k0", "k1", "k2", "bad"]

    with distributed.Client(dask_cluster) as client:
        third = run_sweep(fn, tasks, results, scheduler=client, progress=False)
        assert client.status == "running"  # a client passed in is left open
    assert third == second
    assert [f.calls(markers, t.key) for t in tasks] == [1, 1, 1, 2]
