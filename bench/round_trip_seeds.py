"""How much of a round trip's error is the specimen: its steps re-run on other packings.

    .venv/bin/python bench/round_trip_seeds.py [ROUND_TRIP.json] [--seeds 1 2] [--steps 0 best]

A round trip (`dragline calibrate formation`) runs each step on one specimen (packing seed 0),
and a specimen of 1,000 spheres has a scatter of its own (`bench/triaxial_protocol.py`: 2.1 %
in E_ym, 4.6 % in nu, 3.6 % in mu_f from seed to seed). This re-runs the micro-parameters of
the chosen steps (step 0, the ML prediction alone, and the best step by default) on specimens
packed from other seeds, with the round trip's own triaxial settings, and prints each
property's Table 3.4 % error per seed with the mean and the largest over all seeds. The
points are checkpointed (``seeds.jsonl`` beside the round trip), so a rerun reads them back.
Ends with one JSON line.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dragline_sim.calibration.roundtrip import (  # noqa: E402
    SCORED,
    property_errors_pct,
    triaxial_properties,
)

DEFAULT = ROOT / "docs" / "reports" / "calibration" / "round_trip" / "round_trip.json"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("round_trip", nargs="?", default=str(DEFAULT), help="round_trip.json")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2], help="packing seeds")
    parser.add_argument("--steps", nargs="+", default=["0", "best"], help="step indices, or 'best'")
    parser.add_argument("--threads", type=int, default=None, help="Numba threads")
    args = parser.parse_args(argv)
    if args.threads:
        import numba

        numba.set_num_threads(args.threads)
    path = Path(args.round_trip)
    record = json.loads(path.read_text())
    target, steps = record["target"], record["steps"]
    try:
        chosen = sorted({record["best_step"] if s == "best" else int(s) for s in args.steps})
    except ValueError:
        parser.error(f"--steps takes step indices or 'best', got {args.steps}")
    if not all(0 <= index < len(steps) for index in chosen):
        parser.error(f"{path} has steps 0 to {len(steps) - 1}; --steps asked for {chosen}")
    checkpoint = path.parent / "seeds.jsonl"
    out: dict[str, dict] = {}
    for index in chosen:
        step = steps[index]
        errors = {0: step["errors_pct"]}  # the round trip's own specimen
        for seed in args.seeds:
            simulate = triaxial_properties(
                seed=seed, checkpoint=checkpoint, **record.get("triaxial_settings", {})
            )
            errors[seed] = property_errors_pct(target, simulate(step["parameters"]))
        table = np.array([[errors[s][p] for p in SCORED] for s in errors])
        print(f"step {index}: {step['parameters']}")
        print("  seed | " + " | ".join(f"{p} %" for p in SCORED))
        for seed, row in zip(errors, table, strict=True):
            print(f"  {seed:4d} | " + " | ".join(f"{v:+.2f}" for v in row))
        print("  mean | " + " | ".join(f"{v:+.2f}" for v in table.mean(axis=0)))
        print("  max |.| " + " | ".join(f"{v:.2f}" for v in np.abs(table).max(axis=0)))
        out[str(index)] = {
            "parameters": step["parameters"],
            "errors_pct_by_seed": {str(s): errors[s] for s in errors},
            "mean_errors_pct": dict(zip(SCORED, table.mean(axis=0).tolist(), strict=True)),
            "max_abs_errors_pct": dict(
                zip(SCORED, np.abs(table).max(axis=0).tolist(), strict=True)
            ),
        }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
