"""The figure helpers of vorotrack.plots and the figures written without LAMMPS: a point
with 0 on a log axis is marked, not dropped; tick labels stay apart; the voronoi
histograms and the rules figure are written as PNG files."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from vorotrack.plots import mark_zeros_on_log_axis, particle_histograms, pyplot, readable_log_ticks  # noqa: E402

PNG = b"\x89PNG\r\n\x1a\n"


def test_zero_is_marked_on_the_lower_edge():
    plt = pyplot()
    fig, ax = plt.subplots()
    ax.loglog([1e-4, 1e-3], [10, 100], "o-")
    mark_zeros_on_log_axis(ax, [3e-3], ["ε=0.01: 0 threshold updates"], color="C0")
    markers = [line for line in ax.lines if line.get_marker() == "v"]
    assert len(markers) == 1
    assert markers[0].get_xdata()[0] == 3e-3 and markers[0].get_ydata()[0] == 0.0
    assert not markers[0].get_clip_on()
    assert any("0 threshold updates" in t.get_text() for t in ax.texts)
    plt.close(fig)


@pytest.mark.parametrize("lo,hi", [(2e-5, 6e-5), (1e-9, 1e-2), (3e-6, 4e-3)])
def test_log_tick_labels_do_not_overlap(lo, hi):
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(4, 3))
    ax.loglog([lo, hi], [1, 10])
    ax.set_xlim(lo, hi)
    readable_log_ticks(ax, "x")
    fig.canvas.draw()
    boxes = [t.get_window_extent() for t in ax.get_xticklabels() if t.get_text() and t.get_visible()
             and lo <= t.get_position()[0] <= hi]
    assert len(boxes) >= 2
    boxes.sort(key=lambda b: b.x0)
    for a, b in zip(boxes, boxes[1:]):
        assert a.x1 <= b.x0, (a, b)
    plt.close(fig)


def test_rules_plot_keeps_a_mode_without_threshold_updates(tmp_path):
    from vorotrack.studies.compaction.figures import rules_plot

    rows = [
        {"mode": "approx_1e-3", "rule": "paper", "epsilon": 1e-3, "tol": None, "threshold": 500,
         "exact_updates": 900, "compact_max_eps_v": 1e-4, "compact_mean_eps_v": 1e-6},
        {"mode": "approx_1e-2", "rule": "paper", "epsilon": 1e-2, "tol": None, "threshold": 0,
         "exact_updates": 400, "compact_max_eps_v": 3e-3, "compact_mean_eps_v": 2e-5},
        {"mode": "tol_1e-5", "rule": "tolerance", "epsilon": None, "tol": 1e-5, "threshold": 700,
         "exact_updates": 1100, "compact_max_eps_v": 5e-5, "compact_mean_eps_v": 2e-6},
    ]
    path = rules_plot(tmp_path, rows)
    assert path == tmp_path / "rules.png" and path.read_bytes()[:8] == PNG


def test_particle_histograms_written(tmp_path):
    v = np.array([1.0, 1.2, np.inf, 0.9])
    phi = np.array([0.5, 0.45, 0.0, 0.6])
    path = particle_histograms(tmp_path / "h.png", v, phi, "four particles")
    assert path.read_bytes()[:8] == PNG
