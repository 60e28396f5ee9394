"""Figures (matplotlib, Agg backend: files only, no screen needed): the random study's
Figs. 3 and 4, the update-rules figure, the ``voronoi`` command's histograms, and the
helpers every figure uses (the compaction study's figures, in
:mod:`vorotrack.studies.compaction.figures`, use them too)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np


def pyplot():
    """matplotlib.pyplot on the Agg backend (ImportError when matplotlib is missing)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig, path: Path, dpi: int = 120, outside_legend: bool = False) -> Path:
    """Lay out, write and close ``fig``; return ``path``.  ``outside_legend``: the figure
    has a legend outside its axes (the saved area grows to hold it)."""
    fig.tight_layout()
    fig.savefig(path, dpi=dpi, bbox_inches="tight" if outside_legend else None)
    pyplot().close(fig)
    return Path(path)


def die_arrangement(ax, spheres_mm: np.ndarray, sphere_colors, die_radius_mm: float, zmax_mm: float) -> None:
    """Spheres (rows x, y, z, radius in mm) in a cylindrical die of radius
    ``die_radius_mm`` (its outline from z = 0 to ``zmax_mm``) on a 3-D axes, one colour per
    sphere, with equal scales on the three axes."""
    u, v = np.mgrid[0:2 * np.pi:14j, 0:np.pi:8j]
    su, sv, sw = np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)
    for (x, y, z, r), c in zip(spheres_mm, sphere_colors):
        ax.plot_surface(x + r * su, y + r * sv, z + r * sw, color=c, shade=True,
                        linewidth=0, antialiased=False, rstride=1, cstride=1)
    th = np.linspace(0, 2 * np.pi, 60)
    for zz in (0.0, zmax_mm):
        ax.plot(die_radius_mm * np.cos(th), die_radius_mm * np.sin(th), zz, color="0.4", lw=0.8)
    for a in (0, np.pi / 2, np.pi, 3 * np.pi / 2):
        ax.plot([die_radius_mm * np.cos(a)] * 2, [die_radius_mm * np.sin(a)] * 2, [0, zmax_mm],
                color="0.4", lw=0.5)
    ax.set_box_aspect((1, 1, zmax_mm / (2 * die_radius_mm)))
    ax.set_xlim(-die_radius_mm, die_radius_mm)
    ax.set_ylim(-die_radius_mm, die_radius_mm)
    ax.set_zlim(0, zmax_mm)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")


def readable_log_ticks(ax, axis: str = "x") -> None:
    """Tick labels on a log axis that do not overlap: labels on decades only (at most about
    six), none on minor ticks; an axis spanning less than a decade gets a few plain labels."""
    from matplotlib import ticker

    a = ax.xaxis if axis == "x" else ax.yaxis
    lo, hi = (ax.get_xlim() if axis == "x" else ax.get_ylim())
    if not (lo > 0 and hi > lo):
        return
    decades = math.log10(hi) - math.log10(lo)
    a.set_minor_formatter(ticker.NullFormatter())
    if decades < 1.0:
        a.set_major_locator(ticker.LogLocator(base=10, subs=(1.0, 2.0, 5.0), numticks=6))
        a.set_major_formatter(ticker.FuncFormatter(lambda v, _pos: f"{v:.2g}"))
    else:
        step = max(1, math.ceil(decades / 6))
        a.set_major_locator(ticker.LogLocator(base=10 ** step, numticks=8))
        a.set_major_formatter(ticker.LogFormatterSciNotation(base=10))


def integer_ticks(ax, values) -> None:
    """Label a log x axis with the integers ``values`` (e.g. face counts), no minor labels."""
    from matplotlib import ticker

    ax.xaxis.set_major_locator(ticker.FixedLocator(sorted(values)))
    ax.xaxis.set_major_formatter(ticker.FixedFormatter([str(v) for v in sorted(values)]))
    ax.xaxis.set_minor_formatter(ticker.NullFormatter())


def mark_zeros_on_log_axis(ax, xs, labels, color="k") -> None:
    """Points whose y is 0 cannot sit on a log y axis: mark each at its x on the lower edge
    (a ▼ drawn over the frame) with its label, instead of leaving it out silently."""
    from matplotlib.transforms import blended_transform_factory

    tr = blended_transform_factory(ax.transData, ax.transAxes)
    for x, label in zip(xs, labels):
        ax.plot([x], [0.0], "v", color=color, ms=8, transform=tr, clip_on=False, zorder=5)
        ax.annotate(label, (x, 0.0), xycoords=tr, xytext=(4, 6), textcoords="offset points",
                    fontsize=7, color=color)


def random_study_figures(result, out: Path) -> list[Path]:
    """Fig. 3a (mean |eps| vs n with C/n^1.5 fits, inset C vs (rho/r0)^2), Fig. 3b (max |eps|
    vs n) and Fig. 4 (times relative to the exact volume, and absolute) as PNG files."""
    plt = pyplot()
    out = Path(out)
    rows, fits = result.rows, result.fits
    rhos = sorted({r["rho_ratio"] for r in rows})
    colors = plt.cm.viridis(np.linspace(0, 0.9, len(rhos)))
    paths = []

    # the "inset" (C against (rho/r0)^2) is a panel of its own beside the data, never over it
    fig, (ax, ins) = plt.subplots(1, 2, figsize=(8.6, 4.5), gridspec_kw={"width_ratios": [3, 1.25]})
    for rr, col in zip(rhos, colors):
        sel = sorted((r for r in rows if r["rho_ratio"] == rr), key=lambda r: r["n"])
        n = np.array([r["n"] for r in sel])
        ax.loglog(n, [r["mean_abs_eps"] for r in sel], "o", color=col, label=f"ρ/r0 = {rr:.0%}")
        C = fits["per_rho"][str(rr)]["C"]
        nn = np.linspace(n.min(), n.max(), 50)
        ax.loglog(nn, C / nn**1.5, "-", color=col, lw=1)
    ns = sorted({r["n"] for r in rows})
    integer_ticks(ax, ns)
    ax.set_xlabel("number of faces n")
    ax.set_ylabel("mean |ε|")
    ax.set_title("Fig. 3a: mean relative volume error (lines: C/n^1.5)")
    ax.legend(fontsize=8, loc="lower left")
    x = np.array(rhos) ** 2
    Cs = [fits["per_rho"][str(rr)]["C"] for rr in rhos]
    ins.plot(x, Cs, "ko", ms=4)
    ins.plot([0, x.max()], [0, fits["c"] * x.max()], "k-", lw=0.8, label=f"C = {fits['c']:.3g} (ρ/r0)²")
    ins.set_xlabel("(ρ/r0)²")
    ins.set_ylabel("C")
    ins.set_title("C of the fits vs (ρ/r0)²", fontsize=9)
    ins.ticklabel_format(axis="x", style="sci", scilimits=(-2, 2))
    ins.legend(fontsize=7, loc="upper left")
    paths.append(save(fig, out / "fig3a_mean_error.png", dpi=130))

    fig, ax = plt.subplots(figsize=(6, 4.5))
    for rr, col in zip(rhos, colors):
        sel = sorted((r for r in rows if r["rho_ratio"] == rr), key=lambda r: r["n"])
        ax.loglog([r["n"] for r in sel], [r["max_abs_eps"] for r in sel], "s-", color=col, label=f"ρ/r0 = {rr:.0%}")
    integer_ticks(ax, ns)
    ax.set_xlabel("number of faces n")
    ax.set_ylabel("max |ε|")
    ax.set_title("Fig. 3b: maximal relative volume error")
    ax.legend(fontsize=8)
    paths.append(save(fig, out / "fig3b_max_error.png", dpi=130))

    if result.timing:
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.5))
        for engine, marker in zip(sorted({t["engine"] for t in result.timing}), "os^d"):
            sel = sorted((t for t in result.timing if t["engine"] == engine), key=lambda t: t["n"])
            n = [t["n"] for t in sel]
            a1.semilogy(n, [t["approx_s"] / t["exact_s"] for t in sel], marker + "-", label=f"approximate / exact ({engine})")
            a1.semilogy(n, [t["full_s"] / t["exact_s"] for t in sel], marker + "--", label=f"exact + gradient / exact ({engine})")
            a2.semilogy(n, [t["exact_s"] * 1e6 for t in sel], marker + "-", label=f"exact V ({engine})")
            a2.semilogy(n, [t["full_s"] * 1e6 for t in sel], marker + "--", label=f"exact V + G ({engine})")
            a2.semilogy(n, [t["approx_s"] * 1e6 for t in sel], marker + ":", label=f"approximate ({engine})")
        a1.set_xlabel("number of faces n")
        a1.set_ylabel("time relative to the exact volume")
        a1.set_title("Fig. 4: relative computation times")
        a1.legend(fontsize=7)
        a2.set_xlabel("number of faces n")
        a2.set_ylabel("µs per cell (1 thread)")
        a2.set_title("absolute times per cell")
        a2.legend(fontsize=7)
        paths.append(save(fig, out / "fig4_times.png", dpi=130))
    return paths


def update_rules_figure(result, out: Path) -> list[Path]:
    """update_rules.png: threshold updates per cell vs max and vs mean |eps_V| (both rules,
    one colour per n), and delivered max and mean |eps_V| / tol vs tol."""
    try:
        plt = pyplot()
    except ImportError:  # matplotlib is optional
        return []
    rows = result.rows
    ns = sorted({r["n"] for r in rows})
    colors = plt.cm.viridis(np.linspace(0, 0.85, len(ns)))
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    for n, col in zip(ns, colors):
        for rule, style, label, face in (("paper", "o-", "paper ε", col), ("tolerance", "s--", "tolerance tol", "white")):
            sel = sorted((r for r in rows if r["n"] == n and r["rule"] == rule), key=lambda r: r["value"])
            u = np.array([r["threshold_per_cell"] for r in sel])
            pos = u > 0
            for ax, key in zip(axes[:2], ("max_abs_eps", "mean_abs_eps")):
                e = np.array([r[key] for r in sel])
                ax.loglog(e[pos], u[pos], style, color=col, mfc=face, ms=4, label=f"n = {n}, {label}")
        sel = sorted((q for q in result.ratios if q["n"] == n), key=lambda q: q["tol"])
        t = [q["tol"] for q in sel]
        axes[2].semilogx(t, [q["delivered_max"] for q in sel], "s-", color=col, ms=4, label=f"n = {n}, max")
        axes[2].semilogx(t, [q["delivered_mean"] for q in sel], "^:", color=col, ms=4, label=f"n = {n}, mean")
    for ax, what in zip(axes[:2], ("max", "mean")):
        ax.set_xlabel(f"{what} |ε_V| over all cell-steps")
        ax.set_ylabel("threshold updates per cell")
        ax.set_title(f"exact updates vs {what} error")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7, handlelength=3)
    axes[2].axhline(1.0, color="k", lw=0.8)
    axes[2].set_yscale("log")
    axes[2].set_xlabel("tol")
    axes[2].set_ylabel("delivered |ε_V| / tol")
    axes[2].set_title("tolerance rule: delivered error / tol")
    axes[2].grid(True, which="both", alpha=0.3)
    axes[2].legend(fontsize=7, handlelength=3)
    return [save(fig, Path(out) / "update_rules.png", dpi=120)]


def particle_histograms(path: Path, volumes, phi, title: str) -> Path:
    """The ``voronoi`` command's picture: histograms of the finite cell volumes and of the
    positive local solid fractions."""
    plt = pyplot()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.6))
    v = np.asarray(volumes)[np.isfinite(volumes)]
    ax1.hist(v, bins=min(60, max(5, int(math.sqrt(max(len(v), 1))))), color="tab:blue")
    ax1.set_xlabel("cell volume")
    ax1.set_ylabel("particles")
    p = np.asarray(phi)[np.isfinite(phi) & (np.asarray(phi) > 0)]
    ax2.hist(p, bins=min(60, max(5, int(math.sqrt(max(len(p), 1))))), color="tab:orange")
    ax2.set_xlabel("local solid fraction (particle / cell volume)")
    from matplotlib import ticker

    for ax in (ax1, ax2):
        ax.yaxis.set_major_locator(ticker.MaxNLocator(integer=True))   # counts of particles
    fig.suptitle(title, fontsize=10)
    return save(fig, path, dpi=120)
