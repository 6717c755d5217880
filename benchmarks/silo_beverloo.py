"""Beverloo's slot law fitted to the silo discharges of ``silo_discharge.py``, per coarse-grain ratio.

For a slot of width D across the depth T, W = C ρ_b √g T (D − k d)^{3/2} (Beverloo et al.,
Chem. Eng. Sci. 15 (1961) 260, in its two-dimensional form): W^{2/3} is linear in D, its root
D = k d. For each ℓ with two or more orifices, the line through (D, W^{2/3}) gives k (in that
ℓ's particle diameters) and C^{2/3}; a coarse model that keeps the original's dynamics keeps
C, and keeps k in its own diameters — its flow then differs from the original's by the empty
band along the slot's edges alone, ((D − k ℓ d)/(D − k d))^{3/2}. Prints each ℓ's fit, and
every flow against the original's at the same slot, measured and as the fit predicts.

    python benchmarks/silo_beverloo.py [--input benchmarks/out]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

OUT = Path(__file__).parent / "out"
D0 = 1e-3  # the original particles' diameter [m], as in silo_discharge.py


def fit(runs: list[dict[str, Any]]) -> tuple[float, float]:
    """k (in the runs' particle diameters) and the slope of W^{2/3} against D [kg^{2/3} s^{-2/3}
    m^{-1}] of Beverloo's slot law through `runs` (one ℓ, two or more orifices)."""
    slot = np.array([r["orifice_original_diameters"] * D0 for r in runs])
    flow = np.array([r["mass_flow"] for r in runs]) ** (2 / 3)
    slope, intercept = np.polyfit(slot, flow, 1)
    d = D0 * runs[0]["coarse_grain"]
    return float(-intercept / slope / d), float(slope)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--input", default=str(OUT), help="directory of the JSON results")
    args = parser.parse_args(argv)
    runs = [
        json.loads(f.read_text())
        for f in sorted(Path(args.input).glob("silo_discharge_cg*_D*.json"))
        if not f.name.endswith(".progress.json")
    ]
    if not runs:
        parser.error(
            f"--input {args.input}: no silo_discharge_cg*_D*.json results there"
            " (run benchmarks/silo_discharge.py --output there first)"
        )
    by_ratio: dict[float, list[dict[str, Any]]] = {}
    for r in runs:
        by_ratio.setdefault(r["coarse_grain"], []).append(r)
    fits = {}
    for ratio, group in sorted(by_ratio.items()):
        group.sort(key=lambda r: r["orifice_original_diameters"])
        slots = ", ".join(f"{r['orifice_original_diameters']:g}" for r in group)
        if len(group) < 2:
            print(f"ℓ = {ratio:g}: one orifice ({slots} d), no fit")
            continue
        k, slope = fit(group)
        fits[ratio] = {"k": k, "slope": slope}
        print(
            f"ℓ = {ratio:g}: slots {slots} d: k = {k:.2f} of its diameters, C^(2/3) slope {slope:.4g}"
        )
    original = {r["orifice_original_diameters"]: r for r in by_ratio.get(1.0, [])}
    rows = []
    for ratio, group in sorted(by_ratio.items()):
        if ratio == 1.0:
            continue
        for r in group:
            slot = r["orifice_original_diameters"]
            if slot not in original:
                continue
            measured = r["mass_flow"] / original[slot]["mass_flow"]
            row = {"coarse_grain": ratio, "slot": slot, "measured": measured}
            if 1.0 in fits:
                k = fits[1.0]["k"]
                row["annulus"] = ((slot - k * ratio) / (slot - k)) ** 1.5
            rows.append(row)
            annulus = (
                f", the empty band at k = {fits[1.0]['k']:.2f}: {row['annulus']:.3f}"
                if "annulus" in row
                else ""
            )
            print(
                f"ℓ = {ratio:g}, slot {slot:g} d ({slot / ratio:g} coarse d): {measured:.3f} of the original's flow{annulus}"
            )
    return {"fits": fits, "rows": rows}


if __name__ == "__main__":
    main()
