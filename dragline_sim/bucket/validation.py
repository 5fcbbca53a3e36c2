"""Validation against the Newlands field payloads (thesis 3.3.7, Table 3.6, Figure 3.30).

The thesis fits a line to the ten field payloads against bulk density and scores a set of
payloads by ``mean |payload - fit(density)| / mean fit(density)`` (its "weighted % error"): the
field data themselves score 10.26 %, its PFC runs at six densities 16.55 %. This module holds the
table, the score, and the sweep that runs this model at the same six densities (more seeds if
asked), resumably, and writes the report.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from dragline_sim.bucket.scenario import BucketScenario
from dragline_sim.files import write_text

# Table 3.6, experimental rows (O'Beirne's Newlands field trial): (bulk density kg/m^3, payload t)
FIELD_PAYLOADS = np.array(
    [
        [2020, 114],
        [1910, 78],
        [1780, 54],
        [1860, 106],
        [1830, 77],
        [1770, 53],
        [1990, 114],
        [1880, 85],
        [1830, 57],
        [1870, 73],
    ],
    dtype=float,
)
# Table 3.6, the thesis's PFC simulation rows
THESIS_SIMULATION = np.array(
    [[1960, 119], [1960, 75], [1900, 94], [1900, 110], [1850, 67], [1930, 105]], dtype=float
)
THESIS_WEIGHTED_ERROR_PCT = 16.55
FIELD_SELF_ERROR_PCT = 10.26
# the six densities the thesis simulated, in its order; repeats get the next seed
THESIS_DENSITIES = tuple(float(d) for d in THESIS_SIMULATION[:, 0])


def field_fit() -> tuple[float, float]:
    """Least-squares line through the field payloads: (slope t per kg/m^3, intercept t)."""
    slope, intercept = np.polyfit(FIELD_PAYLOADS[:, 0], FIELD_PAYLOADS[:, 1], 1)
    return float(slope), float(intercept)


def weighted_error_pct(density, payload_t, fit=None) -> float:
    """The thesis's score: mean |payload - fit(density)| / mean fit(density), in %."""
    slope, intercept = fit or field_fit()
    density, payload_t = np.asarray(density, float), np.asarray(payload_t, float)
    best = slope * density + intercept
    return float(100.0 * np.mean(np.abs(payload_t - best)) / np.mean(best))


def error_against_field_points_pct(density, payload_t) -> float:
    """This model against the ten field points directly: a line through the model's payloads
    against density, evaluated at each field density, mean |model - field| / mean field, %.
    With runs at a single density the model's mean payload stands for every density."""
    density, payload_t = np.asarray(density, float), np.asarray(payload_t, float)
    if np.ptp(density) > 0:
        slope, intercept = np.polyfit(density, payload_t, 1)
        model = slope * FIELD_PAYLOADS[:, 0] + intercept
    else:
        model = np.full(len(FIELD_PAYLOADS), payload_t.mean())
    field = FIELD_PAYLOADS[:, 1]
    return float(100.0 * np.mean(np.abs(model - field)) / np.mean(field))


def validation_runs(densities=THESIS_DENSITIES, seeds_per_density: int = 1):
    """(density, seed) pairs: each listed density with ``seeds_per_density`` seeds; a density
    listed twice (as in the thesis) continues with the next seeds."""
    runs, used = [], {}
    for density in densities:
        start = used.get(density, 0)
        for seed in range(start, start + seeds_per_density):
            runs.append((float(density), seed))
        used[density] = start + seeds_per_density
    return runs


def run_name(density: float, seed: int) -> str:
    return f"newlands_{density:.0f}_seed{seed}"


def filling_shape(distance: np.ndarray, payload: np.ndarray) -> dict:
    """Payload gain per metre in the first, middle and last third of the drag, and whether the
    curve has the shape O'Beirne observed (thesis 3.3.7): slow start, steady rise, slowing near
    full (first and last thirds slower than the middle one)."""
    dragging = distance > 0
    d, p = distance[dragging], payload[dragging]
    if len(d) < 6:
        return {"rates_t_per_m": [], "matches_field_shape": False}
    edges = np.linspace(d[0], d[-1], 4)
    rates = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        rates.append(float((np.interp(b, d, p) - np.interp(a, d, p)) / (b - a)))
    return {
        "rates_t_per_m": rates,
        "slow_start": rates[0] < rates[1],
        "slowing_near_full": rates[2] < rates[1],
        "matches_field_shape": rates[0] < rates[1] and rates[2] < rates[1],
    }


def validate(
    base: BucketScenario,
    out_dir: str | Path,
    report_dir: str | Path,
    *,
    seeds_per_density: int = 1,
    densities=THESIS_DENSITIES,
    workers: int = 1,
    threads_per_task: int | None = None,
    scheduler=None,
    progress: bool = True,
) -> dict:
    """Run the model at the validation densities (finished runs kept and skipped), score it as
    Table 3.6 does, and write ``report_dir``/report.md, figures.json and plots."""
    from dragline_sim.bucket.run import run_bucket_sweep
    from dragline_sim.sweep import Task

    out_dir, report_dir = Path(out_dir), Path(report_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    tasks = []
    for density, seed in validation_runs(densities, seeds_per_density):
        scenario = base.with_changes(
            run={"name": run_name(density, seed), "seed": seed},
            formation={"bulk_density_kg_per_m3": density},
        )
        params = {
            "scenario_toml": scenario.to_toml(),
            "source_dir": str(base.source_dir),
            "out_dir": str(out_dir),
        }
        tasks.append(Task(key=scenario.run.name, params=params))
    records = run_bucket_sweep(
        tasks,
        out_dir / "results.jsonl",
        scheduler=scheduler,
        workers=workers,
        threads_per_task=threads_per_task,
        progress=progress,
        description="newlands",
    )
    summaries = [r["result"] for r in records]
    figures = score(summaries)
    figures["wall_time_s"] = float(sum(r["wall_time_s"] for r in records))
    figures["session_wall_time_s"] = time.perf_counter() - started
    figures["runs_missing"] = len(tasks) - len(summaries)
    write_report(report_dir, base, summaries, figures)
    return figures


def score(summaries: list[dict]) -> dict:
    density = np.array([s["bulk_density_kg_per_m3"] for s in summaries])
    payload = np.array([s["payload_t"] for s in summaries])
    slope, intercept = field_fit()
    figures = {
        "weighted_error_pct": weighted_error_pct(density, payload) if len(payload) else math.nan,
        "thesis_weighted_error_pct": THESIS_WEIGHTED_ERROR_PCT,
        "field_self_error_pct": weighted_error_pct(*FIELD_PAYLOADS.T),
        "thesis_pfc_rescored_pct": weighted_error_pct(*THESIS_SIMULATION.T),
        "error_vs_field_points_pct": error_against_field_points_pct(density, payload)
        if len(payload)
        else math.nan,
        "field_fit": {"slope_t_per_kg_per_m3": slope, "intercept_t": intercept},
        "runs": [
            {
                "name": s["name"],
                "density_kg_per_m3": s["bulk_density_kg_per_m3"],
                "seed": s["seed"],
                "payload_t": s["payload_t"],
                "fill_factor": s["fill_factor"],
                "field_fit_t": slope * s["bulk_density_kg_per_m3"] + intercept,
                "wall_time_s": s["wall_time_s"],
            }
            for s in summaries
        ],
    }
    figures["target_met"] = bool(figures["weighted_error_pct"] <= THESIS_WEIGHTED_ERROR_PCT)
    return figures


def write_report(report_dir: Path, base: BucketScenario, summaries: list[dict], figures: dict):
    from dragline_sim.bucket.plots import plot_payload_against_density
    from dragline_sim.bucket.run import read_timeseries

    report_dir.mkdir(parents=True, exist_ok=True)
    simulated = np.array([[s["bulk_density_kg_per_m3"], s["payload_t"]] for s in summaries])
    fit = (figures["field_fit"]["slope_t_per_kg_per_m3"], figures["field_fit"]["intercept_t"])
    plot_payload_against_density(
        report_dir / "payload_vs_density.png", FIELD_PAYLOADS, simulated.reshape(-1, 2), fit
    )
    shapes = []
    for s in summaries:
        series = read_timeseries(Path(s["folder"]) / "timeseries.csv")
        shapes.append(filling_shape(series["drag_distance_m"], series["payload_t"]))
    _plot_filling_curves(report_dir / "filling_curves.png", summaries)
    figures["filling_curve"] = {
        "runs_matching_field_shape": sum(bool(s.get("matches_field_shape")) for s in shapes),
        "runs": len(shapes),
        "per_run": shapes,
    }
    write_text(report_dir / "figures.json", json.dumps(figures, indent=2))
    f = base.formation
    lines = [
        "# Newlands validation: payload against bulk density (thesis Table 3.6)",
        "",
        "Written by `dragline bucket validate`; the runs' folders hold their time series, plots "
        "and ParaView files.",
        "",
        "## Score (the thesis's weighted % error against the field's linear best fit)",
        "",
        "| | weighted % error |",
        "|---|---|",
        f"| this model ({len(summaries)} runs) | **{figures['weighted_error_pct']:.2f}** |",
        f"| thesis PFC model (Table 3.6) | {THESIS_WEIGHTED_ERROR_PCT:.2f} "
        f"(rescored here: {figures['thesis_pfc_rescored_pct']:.2f}) |",
        f"| field data about their own fit | {figures['field_self_error_pct']:.2f} |",
        "",
        f"Target (at most {THESIS_WEIGHTED_ERROR_PCT} %): "
        f"{'met' if figures['target_met'] else 'not met'}. Against the ten field points "
        f"directly (a line through this model's payloads, evaluated at each field density): "
        f"{figures['error_vs_field_points_pct']:.2f} %.",
        "",
        "## Runs",
        "",
        "| run | density (kg/m^3) | seed | payload (t) | field fit (t) | fill factor | wall (s) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in figures["runs"]:
        lines.append(
            f"| {r['name']} | {r['density_kg_per_m3']:.0f} | {r['seed']} | {r['payload_t']:.1f} "
            f"| {r['field_fit_t']:.1f} | {r['fill_factor']:.2f} | {r['wall_time_s']:.0f} |"
        )
    fc = figures["filling_curve"]
    lines += [
        "",
        "![payload against density](payload_vs_density.png)",
        "",
        "## Filling curve",
        "",
        "O'Beirne's field curves (thesis 3.3.7, Figure 3.29) show a slow start, a steady rise and "
        "a slower rise as the bucket approaches full. Payload gain per metre of drag in the "
        "first, middle and last third of each run:",
        "",
    ]
    for s, shape in zip(summaries, fc["per_run"], strict=True):
        rates = ", ".join(f"{v:.2f}" for v in shape.get("rates_t_per_m", []))
        lines.append(
            f"- {s['name']}: {rates} t/m -> "
            f"{'same shape' if shape.get('matches_field_shape') else 'different shape'}"
        )
    lines += [
        "",
        f"{fc['runs_matching_field_shape']} of {fc['runs']} runs have the field's shape.",
        "",
        "![filling curves](filling_curves.png)",
        "",
        "## Model",
        "",
        f"Bucket {_bucket_line(base)}; Rangal parameters: E* = {f.effective_modulus_pa:.3g} Pa x "
        f"stiffness scale {f.stiffness_scale}, mu = {f.friction}, k* = {f.stiffness_ratio}, "
        f"damping ratios {f.normal_damping_ratio}/{f.shear_damping_ratio}, soil-metal friction "
        f"{f.bucket_friction}, porosity {f.porosity}; sizes {f.size} x radius scale "
        f"{f.radius_scale}; bin {base.bin}; drag {base.drag}.",
        "",
    ]
    write_text(report_dir / "report.md", "\n".join(lines))


def _bucket_line(base: BucketScenario) -> str:
    """The bucket as run: its name, main dimensions and rated capacity."""
    from dragline_sim.bucket.shapes import bucket_shape

    shape = bucket_shape(base)
    return (
        f"{shape.name} ({shape.width_m:g} x {shape.height_m:g} x {shape.length_m:g} m, rated "
        f"capacity {shape.rated_capacity_m3:g} m^3)"
    )


def _plot_filling_curves(path: Path, summaries: list[dict]) -> None:
    from dragline_sim.bucket.plots import pyplot, save_figure
    from dragline_sim.bucket.run import read_timeseries

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for s in summaries:
        series = read_timeseries(Path(s["folder"]) / "timeseries.csv")
        ax.plot(
            series["drag_distance_m"],
            series["payload_t"],
            label=f"{s['bulk_density_kg_per_m3']:.0f} kg/m^3, seed {s['seed']}",
        )
    ax.set_xlabel("drag distance (m)")
    ax.set_ylabel("payload (t)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    save_figure(fig, path, plt)
