"""The thesis's bucket-fill experiments (3.4.3, 3.4.4; results 5.3.1, 5.3.2, 5.4), each a TOML
file: a base scenario plus an ``[experiment]`` table naming the parameter varied::

    [experiment]
    name = "fragmentation"            # fragmentation | density | zones | scaling
    base = "newlands.toml"            # optional: the scenario this file's tables change
    parameter = "formation.size"      # table.field of the base scenario
    values = [ {...}, ... ]           # one run per value (and seed)
    labels = ["2.5-25 cm", ...]
    seeds = [0]

``dragline bucket experiment FILE`` runs every value (resumable, through the sweep executor)
and writes a report that states, beside each finding of the thesis, whether this model
reproduces it.
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats

from dragline_sim.bucket.run import read_timeseries, run_bucket_sweep
from dragline_sim.bucket.scenario import BucketScenario, merged_tables, scenario_from_tables
from dragline_sim.errors import ConfigError
from dragline_sim.files import write_text

KINDS = ("fragmentation", "density", "zones", "scaling")


@dataclass(frozen=True)
class Experiment:
    name: str
    parameter: str  # "table.field"
    values: tuple
    labels: tuple[str, ...]
    seeds: tuple[int, ...]


def load_experiment(path: str | Path) -> tuple[Experiment, BucketScenario]:
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as err:
        raise ConfigError(f"cannot read experiment {path}: {err}") from err
    table = data.pop("experiment", None)
    if table is None:
        raise ConfigError(f"{path} has no [experiment] table")
    allowed = {"name", "parameter", "values", "labels", "seeds", "base"}
    if set(table) - allowed or "name" not in table:
        raise ConfigError(f"{path} [experiment] takes {sorted(allowed)}; got {sorted(table)}")
    if table["name"] not in KINDS:
        raise ConfigError(f"{path}: experiment name must be one of {KINDS}")
    values = tuple(table.get("values", [None]))
    default = ["the base scenario" if v is None else str(v) for v in values]
    labels = tuple(str(v) for v in table.get("labels", default))
    if len(labels) != len(values):
        raise ConfigError(f"{path}: {len(values)} values but {len(labels)} labels")
    experiment = Experiment(
        table["name"],
        table.get("parameter", ""),
        values,
        labels,
        tuple(int(s) for s in table.get("seeds", [0])),
    )
    if "base" in table:  # a base scenario file, with this file's tables laid over it
        base_path = path.parent / table["base"]
        try:
            base_tables = tomllib.loads(base_path.read_text())
        except (OSError, tomllib.TOMLDecodeError) as err:
            raise ConfigError(f"{path}: cannot read its base scenario {base_path}: {err}") from err
        data = merged_tables(base_tables, data)
    return experiment, scenario_from_tables(data, path.parent, str(path))


def variant(base: BucketScenario, experiment: Experiment, index: int, seed: int):
    """The base scenario with the experiment's ``index``-th value and ``seed``."""
    name = f"{experiment.name}_{index}_seed{seed}"
    changes: dict = {"run": {"name": name, "seed": seed}}
    if experiment.parameter and experiment.values[index] is not None:
        table, field = experiment.parameter.split(".", 1)
        value = experiment.values[index]
        if table == "run":
            changes["run"][field] = value
        else:
            changes[table] = {field: value}
    return base.with_changes(**changes)


def run_experiment(
    experiment: Experiment,
    base: BucketScenario,
    out_dir: str | Path,
    report_dir: str | Path,
    *,
    workers: int = 1,
    threads_per_task: int | None = None,
    scheduler=None,
    progress: bool = True,
) -> dict:
    from dragline_sim.sweep import Task

    out_dir, report_dir = Path(out_dir), Path(report_dir)
    tasks = []
    for index in range(len(experiment.values)):
        for seed in experiment.seeds:
            scenario = variant(base, experiment, index, seed)
            tasks.append(
                Task(
                    key=scenario.run.name,
                    params={
                        "scenario_toml": scenario.to_toml(),
                        "source_dir": str(base.source_dir),
                        "out_dir": str(out_dir),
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
        description=experiment.name,
    )
    by_key = {r["key"]: r["result"] for r in records}
    runs = []
    for index, label in enumerate(experiment.labels):
        for seed in experiment.seeds:
            summary = by_key.get(f"{experiment.name}_{index}_seed{seed}")
            if summary is not None:
                series = read_timeseries(Path(summary["folder"]) / "timeseries.csv")
                runs.append(
                    {
                        "index": index,
                        "label": label,
                        "seed": seed,
                        "summary": summary,
                        "series": series,
                    }
                )
    findings = ASSESSMENTS[experiment.name](runs, base)
    figures = {
        "experiment": experiment.name,
        "runs": [
            {
                "label": r["label"],
                "seed": r["seed"],
                **{
                    k: r["summary"][k]
                    for k in (
                        "payload_t",
                        "fill_factor",
                        "distance_to_90pct_payload_m",
                        "drag_energy_per_tonne_j_per_t",
                        "wall_time_s",
                    )
                },
            }
            for r in runs
        ],
        "findings": findings,
        "runs_missing": len(tasks) - len(records),
    }
    report_dir.mkdir(parents=True, exist_ok=True)
    write_text(report_dir / "figures.json", json.dumps(figures, indent=2))
    _plot(report_dir / f"{experiment.name}.png", runs, experiment.name)
    _write_report(report_dir / "report.md", experiment, runs, findings)
    return figures


def _at_distance(run: dict, column: str, distance_m: float) -> float:
    s = run["series"]
    return float(np.interp(distance_m, s["drag_distance_m"], s[column]))


def _finding(section: str, thesis: str, measured: str, reproduced: bool) -> dict:
    return {
        "section": section,
        "thesis": thesis,
        "measured": measured,
        "reproduced": bool(reproduced),
    }


def assess_fragmentation(runs: list[dict], base: BucketScenario) -> list[dict]:
    """5.3.1 (Table 3.9's five size ranges in the thesis's order, finest first)."""
    from dragline_sim.bucket.shapes import bucket_shape

    length = bucket_shape(base).length_m
    order = [r["index"] for r in runs]
    early = [_at_distance(r, "payload_t", 0.5 * length) for r in runs]
    one = [_at_distance(r, "payload_t", 1.0 * length) for r in runs]
    fill = [_at_distance(r, "fill_factor", 1.5 * length) for r in runs]
    rho_early = stats.spearmanr(order, early).statistic if len(runs) > 2 else float("nan")
    findings = [
        _finding(
            "5.3.1",
            "after half a bucket length the finest range (2.5-25 cm) carries the highest payload "
            "and the coarsest (95-100 cm) the lowest; payload falls as sizes grow",
            "payload at 0.5 L: "
            + ", ".join(f"{r['label']} {p:.1f} t" for r, p in zip(runs, early, strict=True))
            + f" (Spearman rank correlation with size order {rho_early:.2f})",
            len(runs) >= 2
            and int(np.argmax(early)) == 0
            and int(np.argmin(early)) == len(runs) - 1
            and rho_early < 0,
        ),
        _finding(
            "5.3.1",
            "the same order holds after one bucket length",
            "payload at 1 L: " + ", ".join(f"{p:.1f}" for p in one) + " t",
            len(runs) >= 2 and int(np.argmax(one)) == 0 and int(np.argmin(one)) == len(runs) - 1,
        ),
        _finding(
            "5.3.1",
            "after 1.5 bucket lengths the coarsest range fills only about a third of the bucket "
            "(34 %) while the others reach 100 %",
            "fill factor at 1.5 L: "
            + ", ".join(f"{r['label']} {f:.2f}" for r, f in zip(runs, fill, strict=True)),
            len(runs) >= 2 and fill[-1] < 0.5 * min(fill[:-1]),
        ),
    ]
    return findings


def assess_density(runs: list[dict], base: BucketScenario) -> list[dict]:
    """5.3.2 (Table 3.10's densities, ascending)."""
    density = [r["summary"]["bulk_density_kg_per_m3"] for r in runs]
    payload = [r["summary"]["payload_t"] for r in runs]
    fill = [r["summary"]["fill_factor"] for r in runs]
    rho_payload = stats.spearmanr(density, payload).statistic if len(runs) > 2 else float("nan")
    rho_fill = stats.spearmanr(density, fill).statistic if len(runs) > 2 else float("nan")
    slopes = np.diff(payload) / np.diff(density) if len(runs) > 1 else np.array([])
    low, high = (float(slopes[0]), float(slopes[-1])) if len(slopes) else (np.nan, np.nan)
    return [
        _finding(
            "5.3.2",
            "payload (t) increases with material density",
            "payloads "
            + ", ".join(f"{d:.0f}: {p:.1f} t" for d, p in zip(density, payload, strict=True))
            + f" (Spearman {rho_payload:.2f})",
            rho_payload > 0,
        ),
        _finding(
            "5.3.2",
            "the increase is more pronounced at low densities (1200-1400) than "
            "at high ones (1900-2100)",
            f"payload gain {low * 1e3:.1f} t per 1000 kg/m^3 between the two lowest "
            f"densities, {high * 1e3:.1f} between the two highest",
            low > high,
        ),
        _finding(
            "5.3.2",
            "the fill factor falls as the density rises",
            "fill factors " + ", ".join(f"{f:.2f}" for f in fill) + f" (Spearman {rho_fill:.2f})",
            rho_fill < 0,
        ),
    ]


def assess_zones(runs: list[dict], base: BucketScenario) -> list[dict]:
    """5.4 (Figures 5.17-5.19): the zone densities of one run (the first seed)."""
    from dragline_sim.bucket.measure import ZONE_NAMES

    s = runs[0]["series"]
    dragging = s["drag_distance_m"] > 0
    peak = {z: float(s[f"zone_{z}_kg_per_m3"][dragging].max()) for z in ZONE_NAMES}
    spread = {z: float(s[f"zone_{z}_kg_per_m3"][dragging].std()) for z in ZONE_NAMES}
    bulk = base.formation.bulk_density_kg_per_m3
    high = [z for z in ZONE_NAMES if peak[z] > 1.5 * bulk]
    text = ", ".join(f"{z} {peak[z] / 1e3:.2f}" for z in ZONE_NAMES)
    return [
        _finding(
            "5.4",
            "ahead of the bucket, compression rises towards the lip: Region III "
            "(1 m ahead) densest, then II (3 m), I (5 m) least affected",
            f"peak densities (t/m^3): {text}",
            peak["III"] > peak["II"] > peak["I"],
        ),
        _finding(
            "5.4",
            "inside the bucket the front lower zones (IV, V) are densest and the rear (VI) lower",
            f"IV {peak['IV']:.0f}, V {peak['V']:.0f}, VI {peak['VI']:.0f} kg/m^3",
            min(peak["IV"], peak["V"]) > peak["VI"],
        ),
        _finding(
            "5.4",
            "the upper zones (VII-IX) vary least, being last to fill",
            "std over the drag: lower "
            + ", ".join(f"{spread[z]:.0f}" for z in ("IV", "V", "VI"))
            + "; upper "
            + ", ".join(f"{spread[z]:.0f}" for z in ("VII", "VIII", "IX"))
            + " kg/m^3",
            np.mean([spread[z] for z in ("VII", "VIII", "IX")])
            < np.mean([spread[z] for z in ("IV", "V", "VI")]),
        ),
        _finding(
            "5.4",
            "high-density zones (peak above 1.5 times the bulk density) form in "
            "Regions II, III, IV and V",
            f"zones above {1.5 * bulk:.0f} kg/m^3: {high or 'none'}",
            bool(high) and set(high) <= {"II", "III", "IV", "V"},
        ),
    ]


def assess_scaling(runs: list[dict], base: BucketScenario) -> list[dict]:
    """The effect of an affordability setting (coarsening, stiffness scaling) on the payload:
    each value against the first (the one the other scenarios use). The claim checked is the
    one the scenarios rely on: it changes the final payload by less than 10 %."""
    reference = runs[0]["summary"]["payload_t"]
    findings = []
    for run in runs[1:]:
        change = run["summary"]["payload_t"] / reference - 1.0
        findings.append(
            _finding(
                "affordability",
                f"{runs[0]['label']} instead of {run['label']} changes the payload by < 10 %",
                f"payload {reference:.1f} t against {run['summary']['payload_t']:.1f} t "
                f"({change:+.1%})",
                abs(change) < 0.10,
            )
        )
    return findings


ASSESSMENTS = {
    "scaling": assess_scaling,
    "fragmentation": assess_fragmentation,
    "density": assess_density,
    "zones": assess_zones,
}


def _plot(path: Path, runs: list[dict], name: str) -> None:
    from dragline_sim.bucket.plots import pyplot, save_figure

    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.0))
    if name == "zones" and runs:
        from dragline_sim.bucket.measure import ZONE_NAMES

        s = runs[0]["series"]
        for z in ZONE_NAMES:
            axes[0 if z in ("I", "II", "III") else 1].plot(
                s["drag_distance_m"], s[f"zone_{z}_kg_per_m3"] / 1e3, label=f"Region {z}"
            )
        axes[0].set_ylabel("zone density (t/m^3)")
    else:
        for r in runs:
            s = r["series"]
            axes[0].plot(s["drag_distance_m"], s["payload_t"], label=r["label"])
            axes[1].plot(s["drag_distance_m"], s["fill_factor"], label=r["label"])
        axes[0].set_ylabel("payload (t)")
        axes[1].set_ylabel("fill factor")
    for axis in axes:
        axis.set_xlabel("drag distance (m)")
        axis.legend(fontsize=8)
        axis.grid(alpha=0.3)
    save_figure(fig, path, plt)


def _write_report(path: Path, experiment: Experiment, runs: list[dict], findings: list[dict]):
    lines = [
        f"# Experiment: {experiment.name}",
        "",
        "Written by `dragline bucket experiment`. Each thesis finding, what this model "
        "gives, and whether it reproduces the finding.",
        "",
        "| thesis | finding | this model | reproduced |",
        "|---|---|---|---|",
    ]
    for f in findings:
        lines.append(
            f"| {f['section']} | {f['thesis']} | {f['measured']} | "
            f"{'yes' if f['reproduced'] else 'no'} |"
        )
    lines += [
        "",
        "| run | seed | payload (t) | fill factor | 90 % payload at (m) | wall (s) |",
        "|---|---|---|---|---|---|",
    ]
    for r in runs:
        s = r["summary"]
        lines.append(
            f"| {r['label']} | {r['seed']} | {s['payload_t']:.1f} | "
            f"{s['fill_factor']:.2f} | {s['distance_to_90pct_payload_m']:.1f} | "
            f"{s['wall_time_s']:.0f} |"
        )
    lines += ["", f"![{experiment.name}]({experiment.name}.png)", ""]
    write_text(path, "\n".join(lines))
