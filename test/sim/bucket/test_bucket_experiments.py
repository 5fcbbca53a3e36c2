"""Experiment files and the thesis-finding checks (5.3.1, 5.3.2, 5.4), on constructed series
whose answer is known (independent reference: the findings as the thesis states them)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dragline_sim.bucket import experiments
from dragline_sim.bucket.measure import ZONE_NAMES
from dragline_sim.errors import ConfigError

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios" / "bucket"


def _run(index, label, final, rate, density=1900.0, zones=None):
    distance = np.linspace(0.0, 15.6, 60)
    payload = final * (1 - np.exp(-rate * distance))
    series = {"drag_distance_m": distance, "payload_t": payload, "fill_factor": payload / 81.3}
    for k, name in enumerate(ZONE_NAMES):
        series[f"zone_{name}_kg_per_m3"] = (zones or {}).get(name, 1000.0 + 0 * k) + 0 * distance
    summary = {"bulk_density_kg_per_m3": density, "payload_t": final, "fill_factor": final / 81.3}
    return {"index": index, "label": label, "seed": 0, "summary": summary, "series": series}


def test_every_experiment_file_loads_over_its_base() -> None:
    for name, count in (("fragmentation", 5), ("density", 5), ("zones", 1)):
        spec, base = experiments.load_experiment(SCENARIOS / f"{name}.toml")
        assert spec.name == name and len(spec.values) == count
        assert base.run.name == "newlands"  # from the base file
    spec, base = experiments.load_experiment(SCENARIOS / "fragmentation.toml")
    assert base.formation.radius_scale == 1.0 and base.drag.drag_lengths == 3.0
    first = experiments.variant(base, spec, 0, 0)
    assert first.formation.size == {"kind": "uniform", "r_min_m": 0.025, "r_max_m": 0.25}
    assert first.run.name == "fragmentation_0_seed0"


def test_a_bad_experiment_file_is_refused(tmp_path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('[experiment]\nname = "weather"\n')
    with pytest.raises(ConfigError, match="one of"):
        experiments.load_experiment(bad)


def test_fragmentation_findings() -> None:
    _, base = experiments.load_experiment(SCENARIOS / "fragmentation.toml")
    thesis_like = [
        _run(k, f"r{k}", final, rate)
        for k, (final, rate) in enumerate([(95, 0.5), (90, 0.4), (85, 0.3), (80, 0.25), (30, 0.05)])
    ]
    assert all(f["reproduced"] for f in experiments.assess_fragmentation(thesis_like, base))
    reversed_order = [_run(k, f"r{k}", 60 + 8 * k, 0.3) for k in range(5)]
    assert not any(f["reproduced"] for f in experiments.assess_fragmentation(reversed_order, base))


def test_density_findings() -> None:
    _, base = experiments.load_experiment(SCENARIOS / "density.toml")
    densities = [1200, 1300, 1400, 1900, 2100]
    payloads = [40, 55, 65, 80, 84]  # rising, flattening; fill factor falls
    runs = [
        _run(k, str(d), p, 0.3, density=d)
        for k, (d, p) in enumerate(zip(densities, payloads, strict=True))
    ]
    for run, d, p in zip(runs, densities, payloads, strict=True):
        run["summary"]["fill_factor"] = p / (d / 1000 * 42.8)
    findings = experiments.assess_density(runs, base)
    assert [f["reproduced"] for f in findings] == [True, True, False]  # fill rises here: no


def test_zone_findings() -> None:
    _, base = experiments.load_experiment(SCENARIOS / "zones.toml")
    zones = {
        "I": 1200,
        "II": 1900,
        "III": 3000,
        "IV": 2900,
        "V": 2950,
        "VI": 1400,
        "VII": 900,
        "VIII": 800,
        "IX": 700,
    }
    run = _run(0, "zones", 80, 0.3, zones=zones)
    run["series"]["zone_IV_kg_per_m3"] = (
        run["series"]["zone_IV_kg_per_m3"] + np.sin(run["series"]["drag_distance_m"]) * 300
    )  # the lower zones vary, the upper ones do not
    findings = experiments.assess_zones([run], base)
    assert all(f["reproduced"] for f in findings), findings
