"""Scenario files: every committed one parses, round-trips through TOML, and bad input is
refused with a message naming the key (reference: the documented keys in scenario.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from dragline_sim.bucket.cli import main
from dragline_sim.bucket.scenario import load_scenario, parse_scenario
from dragline_sim.errors import ConfigError

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios" / "bucket"


@pytest.mark.parametrize("name", ["newlands.toml", "reduced.toml"])
def test_committed_scenarios_parse_and_round_trip(name: str) -> None:
    scenario = load_scenario(SCENARIOS / name)
    again = parse_scenario(scenario.to_toml(), SCENARIOS)
    assert again == scenario


def test_newlands_is_table_3_5() -> None:
    s = load_scenario(SCENARIOS / "newlands.toml")
    f = s.formation
    assert (f.friction, f.effective_modulus_pa, f.stiffness_ratio, f.porosity) == (
        0.87, 2.82e9, 1.0, 0.35)  # fmt: skip
    assert (f.bucket_friction, f.normal_damping_ratio, f.shear_damping_ratio) == (0.58, 0.9, 0.9)
    assert f.size == {"kind": "uniform", "r_min_m": 0.025, "r_max_m": 0.2}
    assert s.bucket["mass_kg"] == 37000.0
    assert 1.5 <= s.drag.speed_m_per_s <= 2.0 and s.drag.drag_lengths == 4.0
    assert (s.bin.length_in_bucket_lengths, s.bin.width_in_bucket_widths,
            s.bin.depth_in_bucket_heights) == (10.0, 3.0, 2.0)  # fmt: skip


@pytest.mark.parametrize(
    "text, match",
    [
        ("[formation]\nbulk_density_kg_per_m3 = 1900\ncolour = 1\n", "unknown keys"),
        ("[run]\nname = 'x'\n", "bulk_density"),
        ("[formation]\nbulk_density_kg_per_m3 = -5\n", "positive"),
        (
            "[formation]\nbulk_density_kg_per_m3 = 1900\n[bucket]\nfile = 'b.stl'\n",
            "rated_capacity",
        ),
        ("[formation]\nbulk_density_kg_per_m3 = 1900\n[bucket]\npreset = 'dipper'\n", "preset"),
        (
            "[formation]\nbulk_density_kg_per_m3 = 1900\n[bucket]\npreset = 'esco_mark_iv'\n"
            "capacity_m3 = 47.0\nside_inclination_deg = 5.0\n",
            "capacity_m3",
        ),
        (
            "[formation]\nbulk_density_kg_per_m3 = 1900\n[bucket]\npreset = 'esco_mark_iv'\n"
            "capacity_m3 = 500.0\n",
            "holds",
        ),
        ("[formation]\nbulk_density_kg_per_m3 = 1900\n[drag]\npitch_deg = 80\n", "pitch"),
        ("[formation]\nbulk_density_kg_per_m3 = 1900\n[weather]\nrain = 1\n", "unknown tables"),
        ("not toml [", "not valid TOML"),
    ],
)
def test_bad_scenarios_are_refused(text: str, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        parse_scenario(text)


def test_cli_check_and_help(capsys) -> None:
    assert main(["check", str(SCENARIOS / "reduced.toml")]) == 0
    assert "ok" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exit_info:
        main(["--help"])
    assert exit_info.value.code == 0
    assert "validate" in capsys.readouterr().out
