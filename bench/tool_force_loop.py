"""The loop on full-size force records made by LIGGGHTS 3.8 with effects nobody declared (issue 21).

    .venv/bin/python bench/tool_force_loop.py                  # 20,000 spheres, two records
    .venv/bin/python bench/tool_force_loop.py --particles 3000 --out /tmp/tool_force

LIGGGHTS settles the bed of the comparison set-up (bench/dem_vs_liggghts.py, dry) and pushes a
flat blade through it, once with ``rolling_friction epsd2`` (mu_r = 0.2) and once with
``cohesion sjkr`` (k_c = 1e6 J/m^3), neither declared; each record is a dataset
(dragline_sim.peers.tool_force_record, the decks kept in its ``liggghts/``) and ``dragline
loop`` runs on it with four candidate effects (rolling resistance, SJKR cohesion, contact
friction, stiffness), its report written beside it. The two datasets declare the same set-up,
so the second reuses the first's DEM runs. Prints each verdict, the wall time of each loop
and how many DEM runs it computed, and ends with one JSON line.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dragline_sim.loop.dataset import load_dataset  # noqa: E402
from dragline_sim.loop.decide import run_loop  # noqa: E402
from dragline_sim.loop.models import model_for  # noqa: E402
from dragline_sim.loop.report import write_report  # noqa: E402
from dragline_sim.peers.compare import ComparisonSetup  # noqa: E402
from dragline_sim.peers.tool_force_record import make_record, settle_bed  # noqa: E402

EFFECTS = '["rolling_resistance", "cohesion", "contact_friction", "stiffness"]'
HIDDEN = {
    "liggghts_blade_rolling": {"rolling_friction": 0.2},
    "liggghts_blade_cohesion": {"cohesion_energy_density": 1.0e6},
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, default=20_000)
    parser.add_argument("--settle-steps", type=int, default=50_000)
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "reports" / "loop")
    args = parser.parse_args(argv)
    setup = replace(
        ComparisonSetup(), particles=args.particles, settle_steps=args.settle_steps,
        blade_width_fraction=0.5, blade_depth_fraction=0.4,
    )  # fmt: skip
    data_root = args.out / "liggghts_blade_data"
    started = time.perf_counter()
    bed = data_root / "bed.csv"
    if not bed.exists():
        settle_bed(setup, data_root)
    print(f"[bench] bed of {setup.particles} spheres: {time.perf_counter() - started:.0f} s")
    extra = f'effects = {EFFECTS}\nresults = "../dem_runs.jsonl"\n'
    figures = {}
    for name, hidden in HIDDEN.items():
        folder = data_root / name
        toml = folder / "dataset.toml"
        if not toml.exists():
            make_record(folder, setup, bed, model_extra=extra, name=name, **hidden)
        loop_started = time.perf_counter()
        data = load_dataset(toml)
        model = model_for(data)
        result = run_loop(model, data, log=print)
        out = write_report(args.out / name, result)
        seconds = time.perf_counter() - loop_started
        figures[name] = {
            "hidden": hidden,
            "verdict": out["verdict"],
            "chosen_effects": out["chosen_effects"],
            "effect_parameters": out["effect_parameters"],
            "error_before": out["error_before"],
            "error_after": out["error_after"],
            "loop_wall_s": seconds,
            "dem_runs": model.cache,
            "report": str(args.out / name / "report.md"),
        }
        print(f"[bench] {name}: {out['verdict']}")
        print(f"[bench] {name}: loop {seconds:.0f} s, DEM runs {model.cache}")
    print(json.dumps({"particles": setup.particles, "cases": figures}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
