"""``dragline loop example-survey`` for the ``stereo_ranging`` model: a synthetic survey.

Registered as the ``stereo_ranging`` entry point of the ``dragline.loop_examples`` group, so
``dragline_sim.loop`` writes it without importing ``dragline_perception``: a stereo survey
made by :func:`dragline_perception.ranging.rig_errors.synthetic_survey` with a hidden rig
error, written as a measured dataset the loop can run on.
"""

from __future__ import annotations

import math
from pathlib import Path

from dragline_perception.ranging.rig_errors import RigErrors, synthetic_survey
from dragline_sim.errors import ConfigError
from dragline_sim.loop.dataset import MIN_ROWS_FOR_EFFECTS, Column, MeasuredDataset, write_dataset

__all__ = ["RIG", "write_example_survey"]

RIG = {"baseline_m": 30.0, "fx_px": 1116.0, "cx_px": 319.5}
"""The surveyed rig: 30 m baseline, 640 px cameras of 32 degrees."""


def write_example_survey(
    out: str | Path,
    name: str,
    *,
    rows: int = 200,
    tilt_bias_deg: float = 0.0,
    baseline_error_m: float = 0.0,
    seed: int = 0,
) -> Path:
    """Write the survey dataset ``name`` into ``out``; returns what ``write_dataset`` does.

    ``tilt_bias_deg``: hidden bias of both tilt sensors, degrees; ``baseline_error_m``: hidden
    baseline error, metres. Raises ConfigError for too few rows or a non-positive baseline.
    """
    if rows < MIN_ROWS_FOR_EFFECTS:
        raise ConfigError(
            f"--rows must be {MIN_ROWS_FOR_EFFECTS} or more (what the loop needs to test an "
            f"effect), got {rows}"
        )
    if baseline_error_m <= -RIG["baseline_m"]:
        raise ConfigError(
            f"--baseline-error-m {baseline_error_m} would make the 30 m baseline zero or "
            "negative"
        )
    errors = RigErrors(
        left_tilt_bias_rad=math.radians(tilt_bias_deg),
        right_tilt_bias_rad=math.radians(tilt_bias_deg),
        baseline_error_m=baseline_error_m,
    )
    table = synthetic_survey(rows, errors=errors, seed=seed, **RIG)
    dataset = MeasuredDataset(
        name=name,
        description=(
            f"synthetic stereo survey: {rows} objects at surveyed ranges of 40-200 m seen "
            "by a 30 m baseline rig of 640 px, 32 degree cameras (0.3 px, 0.01 degree and "
            "5 cm noise), made by dragline loop example-survey"
        ),
        model="stereo_ranging",
        model_config=dict(RIG),
        conditions=(
            Column("left_u_px", "px", "box centre column, left image"),
            Column("right_u_px", "px", "box centre column, right image"),
            Column("left_tilt_rad", "rad", "left tilt-sensor reading"),
            Column("right_tilt_rad", "rad", "right tilt-sensor reading"),
        ),
        outcome=Column("range_m", "m", "surveyed range from the baseline mid-point"),
        metric="rmse",
        table=table,
        order="time_s",
    )
    return write_dataset(out, dataset)
