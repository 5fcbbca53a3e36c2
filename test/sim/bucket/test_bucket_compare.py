"""The design comparison tells a bucket from a copy of itself (not significant) and from a
clearly worse design (significant). Reference: the paired t-test of dragline_sim.bucket.statistics
(itself checked against scipy and textbook values) on runs of a micro scenario."""

from __future__ import annotations

from pathlib import Path

import pytest

from dragline_sim.bucket.compare import compare_buckets
from dragline_sim.bucket.scenario import load_scenario

SCENARIO = Path(__file__).resolve().parents[3] / "scenarios" / "bucket" / "reduced.toml"


def _micro():
    """The reduced scenario made smaller still: coarser particles, a shorter bin and drag."""
    return load_scenario(SCENARIO).with_changes(
        formation={"size": {"kind": "uniform", "r_min_m": 0.055, "r_max_m": 0.07}},
        bin={"length_in_bucket_lengths": 4.0, "depth_in_bucket_heights": 1.0},
        drag={"drag_lengths": 1.5, "start_in_bucket_lengths": 1.4},
        run={"snapshot_every_s": 0.0, "checkpoint_every_s": 0.0, "measure_every_s": 0.1},
    )


@pytest.fixture(scope="module")
def comparisons(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare")
    base = _micro()
    copy = base.with_changes(bucket={})  # the same bucket, as a second scenario
    narrow = base.with_changes(bucket={"width_m": 0.45})  # 56 % of the width: catches less
    same = compare_buckets(
        base, copy, out / "same", seeds=(0, 1, 2), labels=("A", "copy"), progress=False
    )
    worse = compare_buckets(
        base, narrow, out / "worse", seeds=(0, 1, 2), labels=("A", "narrow"), progress=False
    )
    return same, worse, out


def test_a_copy_is_not_significantly_different(comparisons) -> None:
    same, _, _ = comparisons
    for metric in ("payload_t", "drag_energy_per_tonne_j_per_t"):
        assert not same["metrics"][metric]["significant"], metric


def test_a_clearly_worse_design_is_significantly_different(comparisons) -> None:
    _, worse, out = comparisons
    payload = worse["metrics"]["payload_t"]
    assert payload["significant"]
    assert payload["mean_b"] < payload["mean_a"]
    assert (out / "worse" / "report.md").read_text().count("|") > 10


def test_both_designs_dragged_through_the_same_beds(comparisons) -> None:
    _, _, out = comparisons
    beds = sorted(p.name for p in (out / "worse" / "beds").iterdir())
    assert beds == ["packings", "seed0", "seed1", "seed2"]  # one deposit per seed, shared
    assert len(list((out / "worse" / "beds" / "packings").iterdir())) == 3
    assert not (out / "worse" / "A_seed0" / "bed.npz").exists()
