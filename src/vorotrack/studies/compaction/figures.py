"""The compaction study's figures: Fig. 5, the update rules, the arrangements, the punch
force and the solid fractions (matplotlib through :mod:`vorotrack.plots`)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ...plots import die_arrangement, mark_zeros_on_log_axis, pyplot, readable_log_ticks, save
from . import columns
from .results import dump_frames, picture_mode, thermo
from .runner import D_PARTICLE, N_PARTICLES, R_DIE


def fig5_plot(out: Path, bins: list[dict]) -> Path:
    """Fig. 5: mean and max |eps_Delta| per |dV/V0| bin, one colour per tracked mode."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.2))
    modes = sorted({b["mode"] for b in bins}, key=lambda m: (m.startswith("tol"), float(m.split("_")[1])))
    for k, m in enumerate(modes):
        bb = [b for b in bins if b["mode"] == m]
        xc = [math.sqrt(b["dV_over_V0_lo"] * b["dV_over_V0_hi"]) for b in bb]
        c = f"C{k}"
        eps = bb[0]["epsilon"]
        what = f"ε = {100 * eps:g} %" if eps is not None else f"tol = {bb[0]['tol']:g}"
        ax.loglog(xc, [b["mean_abs_eps_delta"] for b in bb], "o-", color=c, label=f"mean, {what}")
        ax.loglog(xc, [b["max_abs_eps_delta"] for b in bb], "s--", color=c, mfc="none",
                  label=f"max, {what}")
    ax.axhline(1.0, color="0.6", lw=0.8)
    ax.set_xlabel(r"$|\Delta V/V_0|$ at the threshold update")
    ax.set_ylabel(r"$|\varepsilon_\Delta|$")
    ax.set_title("Fig. 5: error of the volume change at threshold updates")
    if modes:
        # beside the axes: the bins span the whole plot
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    else:
        ax.text(0.5, 0.5, "no threshold-update records", transform=ax.transAxes, ha="center")
    return save(fig, Path(out) / "fig5.png", dpi=130, outside_legend=True)


def rules_plot(out: Path, rows: list[dict]) -> Path | None:
    """Threshold updates (and exact updates of all causes) vs the measured max and mean
    |eps_V| of the compact cells, one curve per update rule.  A mode without threshold
    updates is marked on the lower edge (a log axis has no 0)."""
    tracked = [r for r in rows if r.get("rule") and r.get("compact_max_eps_v")]
    if not any(r["rule"] == "tolerance" for r in tracked):
        return None
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6), sharey=True)
    for ax, measure, label in ((axes[0], "compact_max_eps_v", "max"),
                               (axes[1], "compact_mean_eps_v", "mean")):
        for rule, color, key in (("paper", "C0", "epsilon"), ("tolerance", "C3", "tol")):
            rr = sorted((r for r in tracked if r["rule"] == rule and r.get(measure)), key=lambda r: r[measure])
            if not rr:
                continue
            x = np.array([r[measure] for r in rr])
            thr = np.array([r["threshold"] for r in rr], dtype=float)
            pos = thr > 0
            ax.loglog(x[pos], thr[pos], "o-", color=color, label=f"{rule}: threshold updates")
            ax.loglog(x, [r["exact_updates"] for r in rr], "s--", color=color, mfc="none",
                      label=f"{rule}: exact updates, all causes")
            names = [f"{'ε' if key == 'epsilon' else 'tol'}={r[key]:g}" for r in rr]
            # paper labels above right, tolerance labels below left: the curves cross
            above = rule == "paper"
            for name, xv, yv, ok in zip(names, x, thr, pos):
                if ok:
                    ax.annotate(name, (xv, yv), fontsize=7, xytext=(4, 4) if above else (-4, -4),
                                textcoords="offset points", ha="left" if above else "right",
                                va="bottom" if above else "top", color=color)
            mark_zeros_on_log_axis(ax, x[~pos], [f"{n}: 0 threshold updates" for n, ok in zip(names, pos) if not ok],
                                   color=color)
        ax.set_xlabel(f"{label} |ε_V| of the compact cells (check)")
        readable_log_ticks(ax, "x")
        ax.grid(True, which="both", lw=0.3)
    readable_log_ticks(axes[0], "y")
    axes[0].set_ylabel("exact updates in the run")
    axes[0].legend(fontsize=7)
    fig.suptitle("die compaction: exact updates vs measured volume error, paper rule vs rule tolerance",
                 fontsize=10)
    return save(fig, Path(out) / "rules.png", dpi=120)


def arrangement_pictures(out: Path, results: dict[str, dict]) -> list[Path]:
    """Initial and final arrangement: spheres in the die, coloured by local solid fraction
    (grey: open cell, no solid fraction), from the first and last frame of a mode's dump."""
    mode = picture_mode(results)
    frames = dump_frames(out, mode) if mode else []
    if not frames:
        return []
    plt = pyplot()
    from matplotlib import cm, colors

    phi_key, status_key = columns.per_atom_key("solid_fraction"), columns.per_atom_key("status")
    norm = colors.Normalize(0.0, 1.0)
    cmap = cm.viridis
    zmax = max(float((f.column("z") + f.column("radius")).max()) for f in frames) * 1e3
    paths = []
    for label, f in (("initial", frames[0]), ("final", frames[-1])):
        fig = plt.figure(figsize=(4.6, 5.6))
        ax = fig.add_subplot(projection="3d")
        has_phi = phi_key in f.columns
        pos = np.column_stack([f.column(c) for c in ("x", "y", "z", "radius")]) * 1e3
        bounded = (f.column(status_key) == columns.BOUNDED) if has_phi else np.zeros(len(pos), bool)
        open_cells = int((~bounded).sum()) if has_phi else 0
        phi = f.column(phi_key) if has_phi else np.zeros(len(pos))
        sphere_colors = [cmap(norm(p)) if b else (0.75, 0.75, 0.75, 1.0) for p, b in zip(phi, bounded)]
        die_arrangement(ax, pos, sphere_colors, R_DIE * 1e3, zmax)
        title = f"{label} arrangement, step {f.step:,} ({mode})"
        if has_phi:
            title += f"\n{len(pos) - open_cells} cells bounded, {open_cells} open"
        ax.set_title(title, fontsize=9)
        if has_phi:
            sm = cm.ScalarMappable(norm=norm, cmap=cmap)
            fig.colorbar(sm, ax=ax, shrink=0.6, pad=0.12,
                         label="local solid fraction (grey: open cell)")
        paths.append(save(fig, Path(out) / f"arrangement_{label}.png", dpi=110))
    return paths


def punch_displacement(th: dict, start: dict) -> np.ndarray:
    """Punch travel (m) since the top of the stroke: from the run's first row, or from the
    stroke's start height when the run starts from a restart part-way down."""
    z0 = float(start["zpunch0"]) if start.get("kind") == "restart" else th["v_zpunch"][0]
    return z0 - th["v_zpunch"]


def bulk_solid_fraction(zpunch: np.ndarray) -> np.ndarray:
    """Particle volume / die volume below the punch."""
    vp = N_PARTICLES * math.pi * D_PARTICLE ** 3 / 6
    return vp / (math.pi * R_DIE ** 2 * zpunch)


def compaction_plots(out: Path, results: dict[str, dict]) -> list[Path]:
    """Punch force vs punch displacement, solid fraction vs time (with the number of open
    cells when the fix ran), and the distribution of the per-particle solid fractions at
    the last step."""
    mode = picture_mode(results)
    th = thermo(out, mode) if mode else {}
    if not th:
        return []
    plt = pyplot()
    paths = []
    start = results[mode].get("start", {})
    disp = punch_displacement(th, start) * 1e3
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.plot(disp, th["v_fpunch"], "-", lw=1)
    ax.set_xlabel("punch displacement since the top of the stroke (mm)")
    ax.set_ylabel("force on the upper punch (N)")
    ax.set_title(f"punch force vs displacement ({mode})", fontsize=10)
    paths.append(save(fig, Path(out) / "punch_force.png", dpi=120))

    fig, ax = plt.subplots(figsize=(5.5, 4))
    t_ms = th["Time"] * 1e3
    ax.plot(t_ms, bulk_solid_fraction(th["v_zpunch"]), "-",
            label="bulk: particle volume / die volume below the punch")
    if "c_phi" in th:
        ax.plot(t_ms, th["c_phi"], "-", label="mean local solid fraction of the cells (open cells count 0)")
    ax.set_xlabel("time (ms)")
    ax.set_ylabel("solid fraction")
    ax.set_title(f"solid fraction vs time ({mode})", fontsize=10)
    open_key = columns.global_key("open_cells")
    if open_key in th:
        ax2 = ax.twinx()
        ax2.plot(t_ms, th[open_key], ":", color="0.4", lw=1, label="open cells (right axis)")
        ax2.set_ylabel("open cells")
        ax2.set_ylim(bottom=0)
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        handles, labels = h1 + h2, l1 + l2
    else:
        handles, labels = ax.get_legend_handles_labels()
    # below the axes: the curves fill the whole height over a run
    ax.legend(handles, labels, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16))
    paths.append(save(fig, Path(out) / "solid_fraction.png", dpi=120, outside_legend=True))

    frames = dump_frames(out, mode)
    phi_key, status_key = columns.per_atom_key("solid_fraction"), columns.per_atom_key("status")
    if frames and phi_key in frames[-1].columns:
        f = frames[-1]
        ok = f.column(status_key) == columns.BOUNDED
        fig, ax = plt.subplots(figsize=(5.5, 4))
        ax.hist(f.column(phi_key)[ok], bins=20, range=(0, 1))
        ax.set_xlabel("local solid fraction (bounded cells)")
        ax.set_ylabel("particles")
        ax.set_title(f"per-particle solid fraction at step {f.step:,}: {ok.sum()} bounded, "
                     f"{(~ok).sum()} open", fontsize=9)
        paths.append(save(fig, Path(out) / "solid_fraction_hist.png", dpi=120))
    return paths
