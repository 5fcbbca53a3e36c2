"""How fast the calibration sweep ran, per code version, from its own results file.

    .venv/bin/python bench/calibration_rate.py [RESULTS.jsonl]

Every finished point records its tests' time steps and wall times and the code version that
ran it, so the sweep's speed needs no separate run: this prints, per code version, the points,
the median time steps per second of one worker (steps of the three tests over their wall time),
the median wall time of a point, and the points finished per hour of the span between the first
and the last (all workers together; gaps when nothing ran count against it). Ends with one JSON
line {code_version: {...}}.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from datetime import datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dragline_sim.calibration.generate import UNRECORDED_VERSION  # noqa: E402
from dragline_sim.sweep import load_results  # noqa: E402

DEFAULT = ROOT / "dragline_sim" / "calibration" / "data" / "triaxial_results.jsonl"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", nargs="?", default=str(DEFAULT), help="the sweep's JSON Lines")
    args = parser.parse_args(argv)
    groups: dict[str, list[dict]] = {}
    for record in load_results(args.results):
        result = record.get("result")
        if not result or not result.get("tests"):
            continue
        groups.setdefault(result.get("code_version", UNRECORDED_VERSION), []).append(record)
    figures = {}
    for version, records in groups.items():
        rates, walls, times = [], [], []
        for record in records:
            tests = record["result"]["tests"]
            steps = sum(t["loading_steps"] + t["consolidation_steps"] for t in tests)
            seconds = sum(t["wall_time_s"] for t in tests)
            rates.append(steps / seconds)
            walls.append(record["wall_time_s"])
            if record.get("finished_at"):
                times.append(datetime.fromisoformat(record["finished_at"]))
        span_h = (max(times) - min(times)).total_seconds() / 3600 if len(times) > 1 else 0.0
        figures[version] = {
            "points": len(records),
            "median_steps_per_s_per_worker": statistics.median(rates),
            "median_point_wall_s": statistics.median(walls),
            "points_per_hour": (len(times) - 1) / span_h if span_h > 0 else None,
            "first": min(times).isoformat() if times else None,
            "last": max(times).isoformat() if times else None,
        }
        f = figures[version]
        per_hour = f"{f['points_per_hour']:.0f}" if f["points_per_hour"] else "n/a"
        print(
            f"[bench] {version}: {f['points']} points, {f['median_steps_per_s_per_worker']:.0f} "
            f"steps/s per worker (median), {f['median_point_wall_s']:.0f} s per point (median), "
            f"{per_hour} points/h ({f['first']} to {f['last']})"
        )
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
