"""Figures (matplotlib, Agg backend: files only, no screen needed)."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def random_study_figures(result, out: Path) -> list[Path]:
    """Fig. 3a (mean |eps| vs n with C/n^1.5 fits, inset C vs (rho/r0)^2), Fig. 3b (max |eps|
    vs n) and Fig. 4 (times relative to the exact volume, and absolute) as PNG files."""
    plt = _pyplot()
    out = Path(out)
    rows, fits = result.rows, result.fits
    rhos = sorted({r["rho_ratio"] for r in rows})
    colors = plt.cm.viridis(np.linspace(0, 0.9, len(rhos)))
    paths = []

    fig, ax = plt.subplots(figsize=(6, 4.5))
    for rr, col in zip(rhos, colors):
        sel = sorted((r for r in rows if r["rho_ratio"] == rr), key=lambda r: r["n"])
        n = np.array([r["n"] for r in sel])
        ax.loglog(n, [r["mean_abs_eps"] for r in sel], "o", color=col, label=f"ρ/r0 = {rr:.0%}")
        C = fits["per_rho"][str(rr)]["C"]
        nn = np.linspace(n.min(), n.max(), 50)
        ax.loglog(nn, C / nn**1.5, "-", color=col, lw=1)
    ax.set_xlabel("number of faces n")
    ax.set_ylabel("mean |ε|")
    ax.set_title("Fig. 3a: mean relative volume error (lines: C/n^1.5)")
    ax.legend(fontsize=8, loc="lower left")
    ins = ax.inset_axes([0.62, 0.62, 0.35, 0.33])
    x = np.array(rhos) ** 2
    Cs = [fits["per_rho"][str(rr)]["C"] for rr in rhos]
    ins.plot(x, Cs, "ko", ms=3)
    ins.plot([0, x.max()], [0, fits["c"] * x.max()], "k-", lw=0.8)
    ins.set_xlabel("(ρ/r0)²", fontsize=7)
    ins.set_ylabel("C", fontsize=7)
    ins.tick_params(labelsize=6)
    fig.tight_layout()
    paths.append(out / "fig3a_mean_error.png")
    fig.savefig(paths[-1], dpi=130)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4.5))
    for rr, col in zip(rhos, colors):
        sel = sorted((r for r in rows if r["rho_ratio"] == rr), key=lambda r: r["n"])
        ax.loglog([r["n"] for r in sel], [r["max_abs_eps"] for r in sel], "s-", color=col, label=f"ρ/r0 = {rr:.0%}")
    ax.set_xlabel("number of faces n")
    ax.set_ylabel("max |ε|")
    ax.set_title("Fig. 3b: maximal relative volume error")
    ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(out / "fig3b_max_error.png")
    fig.savefig(paths[-1], dpi=130)
    plt.close(fig)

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
        fig.tight_layout()
        paths.append(out / "fig4_times.png")
        fig.savefig(paths[-1], dpi=130)
        plt.close(fig)
    return paths
