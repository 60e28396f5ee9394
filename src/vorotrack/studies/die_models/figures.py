"""The figures of the die-models study: punch force against bulk solid fraction, the
distributions of the cells' local solid fractions, and the final compacts."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ...plots import die_arrangement, pyplot, save
from .results import BOUNDED, frames, local_solid_fractions, thermo
from .runner import DESCRIBE, R_DIE

COLORS = {"linear": "C0", "pressure": "C3", "mdr": "C2"}


def force_plot(out: Path, summaries: dict[str, dict]) -> Path:
    """Force on the upper punch against the bulk solid fraction, one curve per model."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.2))
    for m in summaries:
        th = thermo(out, m)
        ax.semilogy(th["v_phibulk"], np.maximum(th["v_fpunch"], 1e-3), "-", color=COLORS[m],
                    label=f"{m}: {DESCRIBE[m]}")
    ax.set_xlabel("bulk solid fraction (solid volume / die volume below the punch)")
    ax.set_ylabel("force on the upper punch (N; floored at 1 mN)")
    ax.set_title("punch force against density", fontsize=10)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16))
    return save(fig, Path(out) / "punch_force.png", dpi=120, outside_legend=True)


def distribution_plot(out: Path, summaries: dict[str, dict]) -> Path:
    """Histograms of the local solid fraction of the bounded cells at several bulk solid
    fractions, one panel per model; phi > 1 (right of the dashed line) is solid volume that
    does not fit into its cell."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(summaries), figsize=(4.2 * len(summaries), 3.8), sharey=True,
                             squeeze=False)
    bins = np.linspace(0.0, 1.6, 33)
    for ax, (m, s) in zip(axes[0], summaries.items()):
        for k, snap in enumerate(s["snapshots"]):
            ax.hist(snap["phi_local"], bins=bins, histtype="step", color=f"C{k}",
                    label=f"bulk {snap['phi_bulk']:.2f}")
        ax.axvline(1.0, color="k", ls="--", lw=0.8)
        ax.set_title(m, fontsize=10)
        ax.set_xlabel("local solid fraction of a cell")
        if not s["snapshots"]:
            ax.text(0.5, 0.5, "no dump frame near the snapshot densities", transform=ax.transAxes,
                    ha="center", fontsize=8)
        ax.legend(fontsize=7, loc="upper left")
    axes[0][0].set_ylabel("bounded cells")
    return save(fig, Path(out) / "local_solid_fraction.png", dpi=120)


def compact_pictures(out: Path, summaries: dict[str, dict], volume_key: str, status_key: str) -> list[Path]:
    """The final compact of each model: spheres coloured by their cell's local solid
    fraction (grey: not a bounded cell)."""
    from matplotlib import cm, colors

    plt = pyplot()
    paths = []
    norm = colors.Normalize(vmin=0.5, vmax=1.3)
    cmap = cm.viridis
    for m in summaries:
        fr = frames(out, m)
        if not fr:
            continue
        f = fr[-1]
        ok = f.column(status_key) == BOUNDED
        phi = np.full(len(ok), np.nan)
        phi[ok] = local_solid_fractions(f, volume_key, status_key)
        spheres = np.column_stack([f.column(c) for c in ("x", "y", "z", "radius")]) * 1e3
        fig = plt.figure(figsize=(4.6, 5))
        ax = fig.add_subplot(projection="3d")
        sphere_colors = [cmap(norm(p)) if np.isfinite(p) else (0.6, 0.6, 0.6, 1.0) for p in phi]
        zmax = max(float((spheres[:, 2] + spheres[:, 3]).max()), 1.0)
        die_arrangement(ax, spheres, sphere_colors, R_DIE * 1e3, zmax)
        ax.set_title(f"final compact, {m} (step {f.step:,})\n{int(ok.sum())} bounded cells", fontsize=9)
        fig.colorbar(cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax, shrink=0.6, pad=0.12,
                     label="local solid fraction (grey: open cell)")
        paths.append(save(fig, Path(out) / f"compact_{m}.png", dpi=110))
    return paths
