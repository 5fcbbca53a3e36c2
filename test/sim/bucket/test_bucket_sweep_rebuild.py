"""A bucket sweep's results file recorded with other parameters is set aside and rebuilt
(reference: the run folders, which the task reads back; here a counter file stands for them)."""

from __future__ import annotations

import json

from dragline_sim.bucket.run import run_bucket_sweep
from dragline_sim.sweep import Task, load_results


def test_results_of_an_older_format_are_set_aside_and_rebuilt(tmp_path) -> None:
    results = tmp_path / "results.jsonl"
    calls = []

    def task(value, label=""):
        calls.append(value)
        return {"value": value}

    run_bucket_sweep([Task("a", {"value": 1})], results, fn=task, workers=1, progress=False)
    # the same run, described with one more parameter (a newer scenario format)
    again = run_bucket_sweep(
        [Task("a", {"value": 1, "label": "x"})], results, fn=task, workers=1, progress=False
    )
    assert (tmp_path / "results.jsonl.stale").exists()
    assert [r["result"] for r in again] == [{"value": 1}]
    assert len(load_results(results)) == 1
    assert json.loads((tmp_path / "results.jsonl.stale").read_text())["params"] == {"value": 1}
    assert calls == [1, 1]
