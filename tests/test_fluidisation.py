"""C3 at CI size (docs/verification.md): the fluidisation curve of benchmarks/fluidisation_curve.py
on 1,000 particles of 0.5 mm in a 4 × 4 mm column periodic for particles and gas, at four
velocities held 0.1 s each (about 90 s)."""

from __future__ import annotations

from pathlib import Path

from conftest import benchmark


def test_fluidisation_curve_plateau_and_minimum_fluidisation(tmp_path: Path) -> None:
    """The plateau carries the net weight per area within 3 % (2026-12-20: +0.8 %); U_mf is
    within 15 % of Ergun's at the void fraction of the fixed bed's core (0.149 against
    0.141 m/s at ε = 0.391, +6 %: the branch fitted through the origin leaves out Ergun's
    inertial term, about +5 % at Re_mf ≈ 4; the bed's ends short by 11 % before the
    packed-surface drag, docs/coupling.md) and above Wen–Yu's 0.135 m/s, whose constants
    stand for ε_mf ≈ 0.4."""
    result = benchmark("fluidisation_curve").main(
        ["--particles", "1000", "--cells-across", "4", "--hold", "0.1", "--plateau-hold", "0.1",
         "--velocities", "0.05,0.1,0.2,0.25", "--output", str(tmp_path)]
    )  # fmt: skip
    assert abs(result["plateau"] / result["weight"] - 1) < 0.03
    assert abs(result["u_mf"] / result["u_mf_ergun"] - 1) < 0.15
    assert result["u_mf"] > result["u_mf_wen_yu"]
    fixed = [r for r in result["rows"] if r["U"] <= 0.1]
    # Below U_mf the floor still carries part of the weight; the rest is the gas's.
    assert all(r["floor_load"] > 0.3 * result["weight"] for r in fixed)
    assert (tmp_path / "fluidisation_curve.json").exists()
