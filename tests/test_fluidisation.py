"""C3 at CI size (docs/verification.md): the fluidisation curve of benchmarks/fluidisation_curve.py
on 1,000 particles of 0.5 mm in a 4 × 4 mm column periodic for particles and gas, at four
velocities held 0.1 s each (about 90 s), and the same bed coarse-grained at ℓ = 2 (about 20 s)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from conftest import benchmark

CI_CURVE = ["--particles", "1000", "--cells-across", "4", "--hold", "0.1", "--plateau-hold", "0.1",
            "--velocities", "0.05,0.1,0.2,0.25"]  # fmt: skip


@pytest.fixture(scope="module")
def original_curve(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], Path]:
    """The CI-size curve of the original bed (1,000 particles), run once for the tests here."""
    out = tmp_path_factory.mktemp("fluidisation")
    return benchmark("fluidisation_curve").main([*CI_CURVE, "--output", str(out)]), out


def test_fluidisation_curve_plateau_and_minimum_fluidisation(
    original_curve: tuple[dict[str, Any], Path],
) -> None:
    """The plateau carries the net weight per area within 3 % (2026-12-20: +0.8 %); U_mf is
    within 15 % of Ergun's at the void fraction of the fixed bed's core (0.149 against
    0.141 m/s at ε = 0.391, +6 %: the branch fitted through the origin leaves out Ergun's
    inertial term, about +5 % at Re_mf ≈ 4; the bed's ends short by 11 % before the
    packed-surface drag, docs/coupling.md) and above Wen–Yu's 0.135 m/s, whose constants
    stand for ε_mf ≈ 0.4."""
    result, tmp_path = original_curve
    assert abs(result["plateau"] / result["weight"] - 1) < 0.03
    assert abs(result["u_mf"] / result["u_mf_ergun"] - 1) < 0.15
    assert result["u_mf"] > result["u_mf_wen_yu"]
    fixed = [r for r in result["rows"] if r["U"] <= 0.1]
    # Below U_mf the floor still carries part of the weight; the rest is the gas's.
    assert all(r["floor_load"] > 0.3 * result["weight"] for r in fixed)
    assert (tmp_path / "fluidisation_curve.json").exists()


def test_a_coarse_grained_bed_fluidises_as_the_original(
    original_curve: tuple[dict[str, Any], Path], tmp_path: Path
) -> None:
    """The same bed at ℓ = 2 (125 particles of 1 mm standing for the 1,000 of 0.5 mm,
    docs/coarse_graining.md): the plateau within 3 % of the original's (2026-12-24: +1.8 %)
    and U_mf within 10 % (+6.7 %: a bed only 7 coarse diameters deep on 1-diameter cells, its
    loose floor and surface layers twice as thick, resists 5 % less below U_mf; on a bed
    twice as deep and wide the gap is smaller, benchmarks/RESULTS.md "Coarse graining")."""
    original, _ = original_curve
    coarse = benchmark("fluidisation_curve").main(
        [*CI_CURVE, "--coarse-grain", "2", "--output", str(tmp_path)]
    )
    assert coarse["particles"] == 125 and coarse["coarse_grain"] == 2.0
    assert coarse["weight"] == pytest.approx(original["weight"], rel=1e-12)
    assert abs(coarse["plateau"] / original["plateau"] - 1) < 0.03
    assert abs(coarse["u_mf"] / original["u_mf"] - 1) < 0.10
