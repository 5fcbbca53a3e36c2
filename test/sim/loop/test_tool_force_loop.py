"""The loop on force records of a blade pushed through a bed, made by LIGGGHTS 3.8 with effects
nobody declared (issue 21).

LIGGGHTS settles 1,500 spheres and pushes a flat blade through that bed, once dry (the
control) and once each with an effect the dataset's declaration leaves out: ``rolling_friction
epsd2`` (mu_r = 0.2), ``cohesion sjkr`` weak (k_c = 1e5 J/m^3) and strong (1e6). The
``dem_tool_force`` model reruns the declared (dry) set-up in this engine, and each candidate
effect on a small DEM grid. References: the effects put into LIGGGHTS's decks
(dragline_sim/peers/tool_force_record.py keeps them, under each dataset's ``liggghts/``).
"""

from __future__ import annotations

import shutil
from dataclasses import replace

import numpy as np
import pytest

from dragline_sim.errors import ConfigError
from dragline_sim.loop.dataset import load_dataset
from dragline_sim.loop.decide import NONE_SUPPORTED, run_loop
from dragline_sim.loop.fit import contiguous_blocks, folds
from dragline_sim.loop.models import model_for
from dragline_sim.loop.tool_force_model import ToolForceModel
from dragline_sim.peers.compare import ComparisonSetup

needs_liggghts = pytest.mark.skipif(shutil.which("liggghts") is None, reason="needs LIGGGHTS")

SETUP = replace(
    ComparisonSetup(), particles=1500, settle_steps=30_000, blade_width_fraction=0.5,
    blade_depth_fraction=0.4,
)  # fmt: skip
# the candidates offered (a CI-sized library; the model's default offers six), one run store
MODEL_EXTRA = (
    'effects = ["rolling_resistance", "cohesion", "contact_friction"]\n'
    'results = "../runs.jsonl"\n'
)
HIDDEN = {
    "control": {},
    "rolling": {"rolling_friction": 0.2},
    "weak_cohesion": {"cohesion_energy_density": 1.0e5},
    "strong_cohesion": {"cohesion_energy_density": 1.0e6},
    # not a candidate of the model: the grains are 50 % denser than declared
    "heavier_grains": {"density_kg_per_m3": 3750.0},
}


@pytest.fixture(scope="module")
def verdicts(tmp_path_factory):
    from dragline_sim.peers.tool_force_record import make_record, settle_bed

    root = tmp_path_factory.mktemp("tool_force")
    bed = settle_bed(SETUP, root)
    out = {}
    for name, hidden in HIDDEN.items():
        data = load_dataset(make_record(root / name, SETUP, bed, model_extra=MODEL_EXTRA,
                                        **hidden))  # fmt: skip
        model = model_for(data)
        figures = run_loop(model, data).figures()
        print(name, figures["verdict"])
        out[name] = (figures, model.cache)
    return out


@needs_liggghts
def test_the_control_supports_nothing(verdicts) -> None:
    figures, _ = verdicts["control"]
    assert figures["chosen_effect"] == NONE_SUPPORTED, figures["verdict"]


@needs_liggghts
def test_rolling_friction_is_named_and_sized_within_25_percent(verdicts) -> None:
    figures, _ = verdicts["rolling"]
    assert figures["chosen_effects"] == ["rolling_resistance"], figures["verdict"]
    mu_r = figures["effect_parameters"]["rolling_friction"]
    assert mu_r == pytest.approx(0.2, rel=0.25)
    assert figures["error_after"] < 0.3 * figures["error_before"]
    assert figures["validation"].startswith("10 contiguous blocks")


@needs_liggghts
def test_cohesion_is_named_as_cohesion_or_not_at_all(verdicts) -> None:
    """Strong cohesion: named as cohesion (not as rolling resistance), k_c within 25 %; where
    another candidate fits as well, the verdict says "indistinguishable" and which measurement
    would separate them. Weak cohesion: no false attribution (nothing, or cohesion). A run of
    2026-12-21 printed k_c = 8.09e5 (indistinguishable from contact friction) and 8.20e4."""
    strong, _ = verdicts["strong_cohesion"]
    assert strong["chosen_effects"] == ["cohesion"], strong["verdict"]
    assert strong["effect_parameters"]["cohesion_energy_density"] == pytest.approx(1e6, rel=0.25)
    if "indistinguishable" in strong["verdict"]:
        assert "tensile strength" in strong["verdict"]
    weak, _ = verdicts["weak_cohesion"]
    assert set(weak["chosen_effects"]) <= {"cohesion"}, weak["verdict"]


@needs_liggghts
def test_an_effect_outside_the_library_is_left_unexplained(verdicts) -> None:
    """Grains 50 % denser than declared: no candidate represents that. Whatever the loop adds
    must be reported as partial, with the structure it leaves named (a run of 2026-12-21 added
    cohesion, k_c = 5.0e5, "partial, not the cause", indistinguishable from rolling
    resistance, with a residual bias left)."""
    figures, _ = verdicts["heavier_grains"]
    assert figures["unexplained_structure"], figures["verdict"]
    assert all(status != "cause" for status in figures["effect_status"].values()), figures
    assert "unexplained" in figures["verdict"].lower() or "partial" in figures["verdict"]


@needs_liggghts
def test_datasets_of_one_declared_set_up_share_their_runs(verdicts) -> None:
    _, first = verdicts["control"]
    assert first["runs_computed"] == first["runs"] == 9
    for name in ("rolling", "weak_cohesion", "strong_cohesion", "heavier_grains"):
        _, cache = verdicts[name]
        assert cache["runs_computed"] == 0 and cache["runs_reused"] == cache["runs"], cache


def test_blocks_are_contiguous_in_the_order_column() -> None:
    order = np.array([0.5, 0.1, 0.3, 0.2, 0.4, 0.6])
    blocks = contiguous_blocks(order, count=3)
    np.testing.assert_array_equal(blocks, [2, 0, 1, 0, 1, 2])
    held = folds(len(order), groups=blocks)
    assert [sorted(order[f]) for f in held] == [[0.1, 0.2], [0.3, 0.4], [0.5, 0.6]]


TOOL = {"mesh": "b.stl", "velocity_m_per_s": [0.1, 0.0, 0.0], "travel_s": 1.0}


@pytest.mark.parametrize(
    ("config", "match"),
    [
        ({"particles": "bed.csv", "tol": 1}, "unknown setting"),
        ({"particles": "bed.csv"}, "needs 'tool'"),
        ({"particles": "bed.csv", "tool": {"mesh": "b.stl", "speed": 1}}, r"unknown \[model.tool"),
        ({"particles": "bed.csv", "tool": TOOL}, "particles file .* does not exist"),
        ({"particles": "bed.csv", "tool": TOOL, "contact": {"normal_stiffness": 1e4},
          "dt_s": 1e-5, "rolling_model": "cdt"}, "rolling_model"),
        ({"particles": "bed.csv", "tool": TOOL, "dt_s": 0.15}, "at least one step"),
    ],
)
def test_bad_declarations_are_refused_before_any_run(tmp_path, config, match) -> None:
    if "dt_s" in config:  # the files exist: the bad value is what is refused
        (tmp_path / "bed.csv").write_text("id\n")
        (tmp_path / "b.stl").write_text("solid\nendsolid\n")
    with pytest.raises(ConfigError, match=match):
        ToolForceModel(config, np.array([0.1, 0.2]), tmp_path, progress=False)
