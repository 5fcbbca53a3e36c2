"""Bucket design comparison (the use the thesis argues for, 3.3): two buckets dragged through
the same formation beds over several seeds, compared on payload, drag distance to 90 % of the
final payload and drag energy per tonne, with 95 % confidence intervals and paired t-tests.

Both designs of seed ``k`` drag through one bed (made for design A's bin), so the seed-to-seed
scatter of the formation cancels in the paired differences.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from dragline_sim.bucket import statistics
from dragline_sim.bucket.run import prepare_bed, run_bucket_sweep
from dragline_sim.bucket.scenario import BucketScenario
from dragline_sim.errors import ConfigError
from dragline_sim.files import write_text

METRICS = (
    ("payload_t", "payload", "t"),
    ("distance_to_90pct_payload_m", "drag distance to 90 % of the final payload", "m"),
    ("drag_energy_per_tonne_j_per_t", "drag energy per tonne", "J/t"),
    ("fill_factor", "fill factor", "-"),
)


def _bed_task(scenario_toml: str, source_dir: str, bed_folder: str) -> dict:
    import numba

    from dragline_sim.bucket.scenario import parse_scenario

    scenario = parse_scenario(scenario_toml, Path(source_dir))
    scenario = scenario.with_changes(run={"threads": numba.get_num_threads()})
    bed = prepare_bed(scenario, Path(bed_folder), log=lambda _m: None)
    return {"particles": int(len(bed.radius)), "folder": bed_folder}


def compare_buckets(
    a: BucketScenario,
    b: BucketScenario,
    out_dir: str | Path,
    report_dir: str | Path | None = None,
    *,
    seeds=(0, 1, 2),
    labels=("A", "B"),
    alpha: float = 0.05,
    workers: int = 1,
    threads_per_task: int | None = None,
    scheduler=None,
    progress: bool = True,
) -> dict:
    """Run both designs on the same beds for each seed (resumable), compare, write the report
    (``report_dir``, default ``out_dir``): report.md and figures.json. Returns the figures."""
    from dragline_sim.sweep import Task

    if a.formation != b.formation or a.drag != b.drag:
        raise ConfigError(
            "the two scenarios must share [formation] and [drag]: only the "
            "bucket may differ in a design comparison"
        )
    seeds = [int(s) for s in seeds]
    if len(seeds) < 2:
        raise ConfigError("a comparison needs at least 2 seeds (for confidence intervals)")
    out_dir = Path(out_dir)
    report_dir = Path(report_dir) if report_dir else out_dir
    started = time.perf_counter()
    bed_tasks = []
    for seed in seeds:
        seeded = a.with_changes(run={"seed": seed})
        bed_tasks.append(
            Task(
                key=f"bed_seed{seed}",
                params={
                    "scenario_toml": seeded.to_toml(),
                    "source_dir": str(a.source_dir),
                    "bed_folder": str(out_dir / "beds" / f"seed{seed}"),
                },
            )
        )
    run_bucket_sweep(
        bed_tasks,
        out_dir / "beds.jsonl",
        fn=_bed_task,
        scheduler=scheduler,
        workers=workers,
        threads_per_task=threads_per_task,
        progress=progress,
        description="beds",
    )
    tasks = []
    for label, scenario in zip(labels, (a, b), strict=True):
        for seed in seeds:
            seeded = scenario.with_changes(run={"name": f"{label}_seed{seed}", "seed": seed})
            tasks.append(
                Task(
                    key=f"{label}_seed{seed}",
                    params={
                        "scenario_toml": seeded.to_toml(),
                        "source_dir": str(scenario.source_dir),
                        "out_dir": str(out_dir),
                        "bed_folder": str(out_dir / "beds" / f"seed{seed}"),
                    },
                )
            )
    records = run_bucket_sweep(
        tasks,
        out_dir / "results.jsonl",
        scheduler=scheduler,
        workers=workers,
        threads_per_task=threads_per_task,
        progress=progress,
        description="compare",
    )
    by_key = {r["key"]: r["result"] for r in records}
    missing = [t.key for t in tasks if t.key not in by_key]
    if missing:
        raise ConfigError(
            f"runs {missing} failed (see {out_dir / 'results.jsonl'}); rerun the "
            "command to retry them"
        )
    figures: dict = {"labels": list(labels), "seeds": seeds, "alpha": alpha, "metrics": {}}
    rows = []
    for key, name, unit in METRICS:
        values_a = [by_key[f"{labels[0]}_seed{s}"][key] for s in seeds]
        values_b = [by_key[f"{labels[1]}_seed{s}"][key] for s in seeds]
        result = statistics.compare(values_a, values_b, alpha=alpha, paired=True)
        rows.append((name, unit, result))
        figures["metrics"][key] = {
            "a": values_a,
            "b": values_b,
            "mean_a": result.summary_a.mean,
            "mean_b": result.summary_b.mean,
            "ci_a": [result.summary_a.ci_low, result.summary_a.ci_high],
            "ci_b": [result.summary_b.ci_low, result.summary_b.ci_high],
            "difference": result.difference,
            "difference_ci": [result.ci_low, result.ci_high],
            "p_value": result.p_value,
            "significant": result.significant,
        }
    figures["wall_time_s"] = time.perf_counter() - started
    report_dir.mkdir(parents=True, exist_ok=True)
    write_text(report_dir / "figures.json", json.dumps(figures, indent=2))
    lines = [
        f"# Bucket comparison: {labels[0]} against {labels[1]}",
        "",
        f"{len(seeds)} seeds (beds {seeds}); both buckets drag through the same bed for each "
        f"seed, so the tests are paired. Intervals at {1 - alpha:.0%}; significant when "
        f"p < {alpha}.",
        "",
        statistics.comparison_table(rows, labels[0], labels[1]),
        "",
        f"Runs: `{out_dir}`; wall time {figures['wall_time_s']:.0f} s this call.",
        "",
    ]
    write_text(report_dir / "report.md", "\n".join(lines))
    return figures
