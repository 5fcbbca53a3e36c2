"""Writers lose nothing when killed: real child processes killed by PID, then rerun.

Reference for every check: the uninterrupted run of the same command (kill_trials.py; more
trials: ``python test/faults/kill_trials.py --trials 50``, the figures of docs/reliability.md).
"""

from __future__ import annotations

import json
import random
import signal
from pathlib import Path

import kill_trials as trials
import pytest

from dragline_sim.dem.run import run_scenario
from dragline_sim.dem.scenario import parse_scenario
from dragline_sim.errors import ConfigError
from dragline_sim.files import (
    OutputNameError,
    atomic_path,
    check_output_name,
    read_json_lines,
    write_text,
)
from dragline_sim.sweep import Task, load_results, run_sweep


def _all_survived(tally: trials.Tally) -> None:
    assert tally.tried, "no kill landed"
    assert tally.survived == tally.tried, tally


def test_atomic_files_killed_anywhere_hold_the_old_or_the_new_content(tmp_path: Path) -> None:
    tally = trials.Tally()
    trials.atomic_file_trials(tmp_path, 8, tally, random.Random(1))
    trials.rename_window_trials(tmp_path, tally)
    _all_survived(tally)
    assert len(tally.tried) == 3  # random instants, before and after the rename


@pytest.fixture(scope="module")
def dem_reference(tmp_path_factory) -> tuple[Path, Path, bytes]:
    folder = tmp_path_factory.mktemp("dem")
    scenario, reference = trials.dem_reference(folder)
    return folder, scenario, reference


def test_dem_runs_killed_at_random_resume_to_the_uninterrupted_bytes(dem_reference) -> None:
    folder, scenario, reference = dem_reference
    tally = trials.Tally()
    trials.dem_random_kill_trials(folder, scenario, reference, 2, tally, random.Random(2))
    _all_survived(tally)


def test_a_kill_while_a_resume_cuts_the_time_series_loses_no_row(dem_reference) -> None:
    """The reported fault: the resume's rewrite of timeseries.csv left it empty, and the next
    resume went on without 10,001 rows. Killed before and after the rename, the next resume
    ends with the uninterrupted run's bytes (and no CRLF line ends)."""
    folder, scenario, reference = dem_reference
    tally = trials.Tally()
    trials.dem_resume_rewrite_trials(folder, scenario, reference, 4, tally, random.Random(3))
    _all_survived(tally)
    assert len(tally.tried) == 2, tally.tried  # both sides of the rename were hit


def test_a_resume_refuses_a_time_series_that_lost_rows(tmp_path: Path) -> None:
    text = trials.DEM_SCENARIO.replace("steps = 20000", "steps = 1000")
    run_scenario(parse_scenario(text), tmp_path, progress=False)
    series = tmp_path / "tiny" / "timeseries.csv"
    header = series.read_text().splitlines()[0]
    series.write_text(header + "\n")  # emptied by something outside the run
    longer = parse_scenario(text.replace("steps = 1000", "steps = 1500"))
    with pytest.raises(ConfigError, match="rows are missing"):
        run_scenario(longer, tmp_path, progress=False)
    assert series.read_text() == header + "\n"  # refused, nothing changed


def test_sweeps_killed_or_interrupted_finish_every_task_once(tmp_path: Path) -> None:
    tally = trials.Tally()
    rng = random.Random(4)
    trials.sweep_trials(tmp_path, 2, signal.SIGKILL, tally, rng, n=40)
    trials.sweep_trials(tmp_path, 1, signal.SIGINT, tally, rng, n=40)
    _all_survived(tally)


def test_a_whole_last_sweep_record_without_its_newline_is_kept(tmp_path: Path) -> None:
    """The reported fault: a valid last record that lacked its final newline was dropped (and
    cut from the file by the next sweep)."""
    results = tmp_path / "results.jsonl"
    tasks = [Task(f"k{i}", {"key": f"k{i}", "x": i, "sleep_s": 0.0}) for i in range(3)]
    run_sweep(trials.slow_square, tasks[:2], results, workers=1, progress=False)
    results.write_bytes(results.read_bytes().rstrip(b"\n"))  # the last newline lost
    assert [r["key"] for r in load_results(results)] == ["k0", "k1"]
    records = run_sweep(trials.slow_square, tasks, results, workers=1, progress=False)
    assert [r["key"] for r in records] == ["k0", "k1", "k2"]
    lines = results.read_text().splitlines()
    assert [json.loads(line)["key"] for line in lines] == ["k0", "k1", "k2"]  # k1 ran once


def test_the_loop_interrupted_by_ctrl_c_reruns_to_the_same_report(tmp_path: Path) -> None:
    tally = trials.Tally()
    trials.loop_sigint_trials(tmp_path, 3, tally, random.Random(5))
    _all_survived(tally)


def test_json_lines_reader_keeps_whole_records_and_drops_only_a_torn_tail() -> None:
    assert read_json_lines(b'{"a": 1}\n{"b": 2}\n') == ([{"a": 1}, {"b": 2}], 18, False)
    assert read_json_lines(b'{"a": 1}\n{"b": 2}') == ([{"a": 1}, {"b": 2}], 17, False)
    assert read_json_lines(b'{"a": 1}\n{"b": ') == ([{"a": 1}], 9, True)
    with pytest.raises(ValueError, match="line 2"):
        read_json_lines(b'{"a": 1}\nnot json\n{"b": 2}\n')


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path: Path) -> None:
    path = tmp_path / "report.md"
    write_text(path, "old\n")
    with pytest.raises(RuntimeError), atomic_path(path) as tmp:
        tmp.write_text("half")
        raise RuntimeError("the writer failed")
    assert path.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.md"]


@pytest.mark.parametrize("name", ["../x", "/tmp/x", "..", ".", "", "a/b", ".hidden", "a\\b"])
def test_output_names_that_leave_the_folder_are_refused(name: str) -> None:
    with pytest.raises(OutputNameError, match="name"):
        check_output_name(name)


def test_plain_output_names_pass() -> None:
    for name in ("tiny", "newlands_payloads", "run-2.5", "A1"):
        assert check_output_name(name) == name


def test_atomic_files_get_the_permissions_a_plain_open_would(tmp_path: Path) -> None:
    """mkstemp's temporary file is 0600; what it is renamed to must not be."""
    import os

    from dragline_sim.files import write_text

    umask = os.umask(0o022)
    try:
        fresh = write_text(tmp_path / "fresh.txt", "a")
        assert fresh.stat().st_mode & 0o777 == 0o644
        kept = tmp_path / "kept.txt"
        kept.write_text("old")
        kept.chmod(0o640)
        write_text(kept, "new")
        assert kept.stat().st_mode & 0o777 == 0o640 and kept.read_text() == "new"
    finally:
        os.umask(umask)
