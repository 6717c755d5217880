"""The speed-against-error bench (python benchmarks/speed_vs_error.py): its cheap cases at
their quick settings converge as their knob is refined, and it writes its tables and plots."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from conftest import benchmark

bench = benchmark("speed_vs_error")


def test_quick_cases_converge_and_the_report_is_written(tmp_path: Path) -> None:
    chosen = bench.speed_vs_error(
        ["normal_impact", "poiseuille", "cavity", "empty_die"], quick=True, output=tmp_path
    )
    rows = {c.name: [r["error"] for r in c.rows] for c in chosen}
    # Velocity Verlet with the predicted velocity in the dashpot: second order in Δt
    # (Δt/t_c = 1/10 → 1/20: 4.3e-3 → 1.1e-3).
    assert rows["normal_impact"][0] / rows["normal_impact"][1] > 3.5
    assert rows["normal_impact"][2] < 1e-3  # D1's pass mark at Δt = t_c/50
    # Grid-aligned walls: second order in Δx (4 → 8 cells: 8.5e-2 → 2.1e-2).
    assert rows["poiseuille"][0] / rows["poiseuille"][1] > 3.5
    assert rows["cavity"][1] < rows["cavity"][0] < 0.05
    # The punch flux is exact to the pressure tolerance.
    assert rows["empty_die"][1] < 1e-8 < rows["empty_die"][0] < 1e-4
    table = (tmp_path / "speed_vs_error.md").read_text()
    for case in chosen:
        assert f"## {case.name}" in table
        assert (tmp_path / f"{case.name}.png").stat().st_size > 1000
    data = json.loads((tmp_path / "speed_vs_error.json").read_text())
    assert data["poiseuille"]["knob"] == "cells across"


def test_the_command_line_runs_a_case_and_refuses_an_unknown_one(tmp_path: Path) -> None:
    assert bench.main(["--cases", "oblique_impact", "--quick", "--output", str(tmp_path)]) == 0
    assert "oblique_impact" in (tmp_path / "speed_vs_error.md").read_text()
    with pytest.raises(ValueError, match="unknown case"):
        bench.speed_vs_error(["no_such_case"])
