"""Small matplotlib helpers for the examples: time series and gas cross-sections, saved as
PNG files (the non-interactive Agg backend, so they work on machines without a display)."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ._files import atomic_path

__all__ = ["gas_section", "time_series"]


def _save(fig: Any, out: Path) -> None:
    """Saves `fig` to `out` whole or not at all (over ranks: rank 0's, see
    :func:`demcfd._files.atomic_path`); the format from the suffix."""
    with atomic_path(out, "plot path") as tmp:
        fig.savefig(tmp, format=out.suffix.lstrip(".") or None)


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def time_series(
    path: str | os.PathLike[str],
    time: Sequence[float],
    series: Mapping[str, Sequence[float]],
    *,
    ylabel: str,
    title: str = "",
    xlabel: str = "time [s]",
    marker: str | None = None,
) -> Path:
    """Plots each named series against ``time`` on one axis and saves ``path`` (PNG);
    ``marker`` (a matplotlib marker such as ``"o"``) marks the samples."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
    for label, values in series.items():
        ax.plot(np.asarray(time), np.asarray(values), label=label, marker=marker)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    if len(series) > 1:
        ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    out = Path(path)
    _save(fig, out)
    plt.close(fig)
    return out


def _decade_axes(ax: Any, x: np.ndarray, y: np.ndarray) -> None:
    """Log axes spanning at least a decade around the data, labelled at powers of ten only."""
    from matplotlib.ticker import NullFormatter

    for values, set_lim in ((x, ax.set_xlim), (y, ax.set_ylim)):
        lo, hi = float(values.min()), float(values.max())
        if hi / lo < 10:
            middle = np.sqrt(lo * hi)
            lo, hi = middle / np.sqrt(10), middle * np.sqrt(10)
        set_lim(lo / 1.5, hi * 1.5)
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.yaxis.set_minor_formatter(NullFormatter())


def error_against_cost(
    path: str | os.PathLike[str],
    seconds: Sequence[float],
    errors: Sequence[float],
    labels: Sequence[str],
    *,
    title: str = "",
    ylabel: str = "error",
) -> Path:
    """Error against wall time on log-log axes, each point labelled with its knob setting
    (a speed-against-error plot); saves ``path`` (PNG). Zero errors are drawn at the
    smallest positive one / 10 (round-off)."""
    return error_against_cost_panels(path, [(title, seconds, errors, labels, ylabel)], columns=1)


def error_against_cost_panels(
    path: str | os.PathLike[str],
    panels: Sequence[tuple[str, Sequence[float], Sequence[float], Sequence[str], str]],
    *,
    columns: int = 3,
) -> Path:
    """Several speed-against-error plots on one figure: each panel `(title, seconds,
    errors, labels, ylabel)` as in :func:`error_against_cost`; saves ``path`` (PNG)."""
    plt = _pyplot()
    rows = max(1, -(-len(panels) // columns))
    fig, axes = plt.subplots(rows, columns, figsize=(4.2 * columns, 3.4 * rows), dpi=110)
    flat = np.atleast_1d(axes).ravel()
    for ax, (title, seconds, errors, labels, ylabel) in zip(flat, panels, strict=False):
        err = np.asarray(errors, dtype=float)
        floor = err[err > 0].min() / 10 if np.any(err > 0) else 1e-16
        err = np.where(err > 0, err, floor)
        ax.loglog(np.asarray(seconds), err, marker="o")
        for x, y, label in zip(seconds, err, labels, strict=True):
            ax.annotate(label, (x, y), textcoords="offset points", xytext=(3, 3), fontsize=7)
        _decade_axes(ax, np.asarray(seconds, dtype=float), err)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("wall time [s]", fontsize=8)
        ax.set_ylabel(ylabel, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3, which="both")
    for ax in flat[len(panels) :]:
        ax.set_visible(False)
    fig.tight_layout()
    out = Path(path)
    _save(fig, out)
    plt.close(fig)
    return out


def gas_section(
    path: str | os.PathLike[str],
    fields: Mapping[str, Any],
    *,
    axis: str = "y",
    index: int | None = None,
    quantity: str = "pressure",
    title: str = "",
) -> Path:
    """A cross-section of the gas from :meth:`demcfd.Simulation.gas_fields`: ``quantity``
    (a scalar field) in colour on the plane normal to ``axis`` through cell ``index`` (default
    the middle), the in-plane gas velocity as arrows, cells inside walls hatched out."""
    plt = _pyplot()
    a = "xyz".index(axis)
    data = np.asarray(fields[quantity])
    n = data.shape[a]
    k = n // 2 if index is None else index
    take = [slice(None)] * 3
    take[a] = slice(k, k + 1)
    section = data[tuple(take)].squeeze(axis=a)
    u = np.asarray(fields["velocity"])[tuple(take)].squeeze(axis=a)
    solid = np.asarray(fields.get("solid_fraction", np.zeros_like(data)))[tuple(take)].squeeze(
        axis=a
    )
    h, v = [b for b in range(3) if b != a]
    xs, ys = np.asarray(fields["xyz"[h]]), np.asarray(fields["xyz"[v]])
    fig, ax = plt.subplots(figsize=(6, 5), dpi=120)
    masked = np.ma.masked_where(solid >= 1.0, section)
    mesh = ax.pcolormesh(xs * 1e3, ys * 1e3, masked.T, shading="nearest", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label=quantity)
    step = max(1, max(len(xs), len(ys)) // 24)
    speed = float(np.hypot(u[..., h], u[..., v]).max())
    if speed > 0:
        # The fastest arrow spans 0.9 of the arrow spacing.
        spacing_mm = step * float(xs[1] - xs[0]) * 1e3 if len(xs) > 1 else 1.0
        ax.quiver(
            xs[::step] * 1e3,
            ys[::step] * 1e3,
            u[::step, ::step, h].T,
            u[::step, ::step, v].T,
            color="white",
            angles="xy",
            scale_units="xy",
            scale=speed / (0.9 * spacing_mm),
        )
    ax.set_xlabel(f"{'xyz'[h]} [mm]")
    ax.set_ylabel(f"{'xyz'[v]} [mm]")
    ax.set_aspect("equal")
    ax.set_title(title or f"{quantity} and gas velocity, {axis} = {fields[axis][k] * 1e3:.3g} mm")
    fig.tight_layout()
    out = Path(path)
    _save(fig, out)
    plt.close(fig)
    return out
