"""Cutoff mode's tracked rows under certificates (face_certificate.hpp, docs/tracking.md
"Cutoff mode: tracking true cells"), through vorotrack.TrackedParticles.

References are the exact cells of the same positions: ParticleCells (its complete search)
and, on the lattices, voro++ (tests/_voro.py).  The error bound is the paper rule's
first-order remainder used by tests/test_tracked_particles.py: rows moved by at most
sqrt(3) eps r0 leave |eps_V| <= 3 eps^2 (r0 = a ~ half the spacing)."""
from __future__ import annotations

import numpy as np
import pytest

import vorotrack as vt
from _voro import voro_volumes

EVAL = {name: code for code, name in vt.TRACKED_EVALUATIONS.items()}


def sc_lattice(n=5, spacing=1.0):
    g = np.arange(n) * spacing
    return np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3).astype(float), n * spacing


def fcc_lattice(n=4, spacing=1.5):
    base = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    g = np.arange(n)
    cells = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 1, 3)
    return ((cells + base) * spacing).reshape(-1, 3), n * spacing


def site(x, rel):
    """The index of the lattice site at x[centre] + rel (centre: the site (2, 2, 2))."""
    centre = int(np.argmin(np.linalg.norm(x - 2.0, axis=1)))
    target = x[centre] + np.asarray(rel, float)
    return centre, int(np.argmin(np.linalg.norm(x - target, axis=1)))


def rel_error(out, x, a, box):
    ref = vt.ParticleCells(x, a, box=box, faces=False, derivatives=False).volumes
    return np.abs(out.volume - ref) / ref, ref


def test_far_candidate_crossing_the_cutoff_sphere_causes_no_exact_update():
    """A particle crossing the cutoff sphere of a cell (entering and leaving its candidate
    list) far from the cell's faces: the cell stays approximate and exact."""
    x0, L = sc_lattice()
    box = vt.Box(L)
    i0, mover = site(x0, (2, 1, 0))
    tp = vt.TrackedParticles(neighbors="cutoff", cutoff=2.0, epsilon=1e-3)
    direction = (x0[mover] - x0[i0]) / np.linalg.norm(x0[mover] - x0[i0])
    distances = np.concatenate([np.linspace(2.2, 1.9, 8), np.linspace(1.9, 2.2, 8)])
    inside = []
    for s, dist in enumerate(distances):
        x = x0.copy()
        x[mover] = x0[i0] + dist * direction
        out = tp.step(x, 0.5, box=box, step=s)
        inside.append(dist < 2.0)
        err, _ = rel_error(out, x, 0.5, box)
        assert err[i0] <= 1e-12
        if s > 0:
            assert out.evaluation[i0] == EVAL["approximate"], s
    assert any(inside) and not all(inside)  # it entered and left the candidate list


def test_neighbour_becoming_a_face_is_selected_before_the_error_passes_the_bound():
    """A second-shell neighbour moves in until its plane cuts the cell: the cell gains it as
    a row (an exact update, counted in candidate_faces) no later than the step at which
    ParticleCells first has it as a face, and every cell stays within the rule's bound."""
    x0, L = sc_lattice()
    box = vt.Box(L)
    i0, mover = site(x0, (1, 1, 0))
    eps = 0.02
    tp = vt.TrackedParticles(neighbors="cutoff", cutoff=2.0, epsilon=eps)
    gained, first_face = None, None
    for s in range(30):
        x = x0.copy()
        x[mover] = x0[i0] + (1.15 - 0.01 * s) * np.array([1.0, 1.0, 0.0])
        out = tp.step(x, 0.5, box=box, step=s)
        err, _ = rel_error(out, x, 0.5, box)
        assert err.max() <= 3 * eps**2, (s, err.max())
        cells = vt.ParticleCells(x, 0.5, box=box, derivatives=False)
        f = cells.faces
        k = slice(f.offsets[i0], f.offsets[i0 + 1])
        is_face = np.any((f.neighbor[k] == mover) & (f.area[k] > 0))
        if is_face and first_face is None:
            first_face = s
        if s > 0 and gained is None and out.evaluation[i0] == EVAL["contact_change"]:
            gained = s
    assert first_face is not None and gained is not None and gained <= first_face, (gained, first_face)
    assert tp.counters["candidate_faces"] >= 1


def test_face_neighbour_moving_away():
    """A face neighbour moves away (its face shrinks): the cell keeps its rows (no contact
    change of that cell) and every cell stays within the rule's bound."""
    x0, L = sc_lattice()
    box = vt.Box(L)
    i0, mover = site(x0, (1, 0, 0))
    eps = 0.02
    tp = vt.TrackedParticles(neighbors="cutoff", cutoff=2.0, epsilon=eps)
    for s in range(40):
        x = x0.copy()
        x[mover, 0] += 0.01 * s
        out = tp.step(x, 0.5, box=box, step=s)
        err, _ = rel_error(out, x, 0.5, box)
        assert err.max() <= 3 * eps**2, (s, err.max())
        if s > 0:
            assert out.evaluation[i0] != EVAL["contact_change"], s
    assert tp.counters["approximate"] > 0


@pytest.mark.parametrize("lattice", ["sc", "fcc"])
def test_jittered_lattice_tracked_against_exact_cells(lattice, voro_bin):
    """Jittered simple-cubic and FCC lattices (planes of the second shell touching the
    cells' vertices and edges), drifting for 60 steps: every cell within the rule's bound of
    the exact cell at every step (ParticleCells; voro++ every 20 steps)."""
    if lattice == "sc":
        x0, L = sc_lattice()
        a = 0.5
    else:
        x0, L = fcc_lattice()
        a = 0.53
    rng = np.random.default_rng(11)
    x0 = x0 + rng.normal(0.0, 0.01, x0.shape)
    v = rng.normal(0.0, 1e-3, x0.shape)
    box = vt.Box(L)
    eps = 1e-2
    tp = vt.TrackedParticles(neighbors="cutoff", cutoff=2.0 * a * 2.2, epsilon=eps)
    worst = 0.0
    for s in range(60):
        x = x0 + s * v
        out = tp.step(x, a, box=box, step=s)
        assert np.all(out.status == 0)
        err, ref = rel_error(out, x, a, box)
        worst = max(worst, err.max())
        assert err.max() <= 3 * eps**2, (s, err.max())
        if s % 20 == 19:
            vv = voro_volumes(voro_bin, np.mod(x, L), a, (0, 0, 0), (L, L, L), (1, 1, 1), radical=True)
            assert np.max(np.abs(out.volume - vv) / vv) <= 3 * eps**2
            assert np.max(np.abs(ref - vv) / vv) <= 1e-10
    c = tp.counters
    assert c["approximate"] > 0 and c["selections"] >= len(x0)


def spike(t=0.02, clearance=0.1):
    """A cell with a badly conditioned vertex: particle 0 at the origin, neighbours at
    distance 2 along -x, +-y, +-z, and three at distance 2 whose directions are tilted by t
    out of the yz plane: their planes meet in an apex near x = 1/t, which moves by about
    dn / t^2 when their normals turn by dn.  A candidate on the +x axis has its plane
    `clearance` beyond the apex."""
    x = [[0, 0, 0], [-2, 0, 0], [0, 2, 0], [0, -2, 0], [0, 0, 2], [0, 0, -2]]
    for k in range(3):
        ang = 2 * np.pi * k / 3
        n = np.array([t, np.cos(ang), np.sin(ang)])
        x.append(2 * n / np.linalg.norm(n))
    apex = np.linalg.norm([t, 1, 0]) / t  # |r|^2 / r_x of the rows r = n (unit, at 1)
    x.append([2 * (apex + clearance), 0, 0])
    return np.array(x, float), apex


def test_badly_conditioned_vertex_the_farthest_vertex_rule_misses():
    """The spike's three rows turn by 1e-4 (less than the paper rule's eps r0, so no
    threshold update): the apex moves by ~0.25, past a candidate's plane 0.1 beyond it, so
    the candidate becomes a face (ParticleCells).  The earlier rule (a candidate's plane
    within the farthest vertex rho0 + 2 b) would keep the rows; the certificate does not:
    the cell is selected again, gains the candidate and is exact."""
    x0, apex = spike()
    a, eps = 1.0, 1e-3
    cutoff = 2 * apex + 2.0
    tp = vt.TrackedParticles(neighbors="cutoff", cutoff=cutoff, epsilon=eps)
    out0 = tp.step(x0, a, step=0)
    assert out0.status[0] == 0 and out0.vertex_radius[0] == pytest.approx(apex, rel=1e-9)
    x1 = x0.copy()
    x1[6:9, 0] -= 2e-4  # the rows (half the displacements) turn by 1e-4
    out1 = tp.step(x1, a, step=1)
    cand = len(x0) - 1
    cells = vt.ParticleCells(x1, a, neighbors="cutoff", cutoff=cutoff, derivatives=False)
    f = cells.faces
    k = slice(f.offsets[0], f.offsets[1])
    assert np.any((f.neighbor[k] == cand) & (f.area[k] > 0))  # the candidate is a face now
    # the earlier rule would not have noticed: the plane beyond rho0 + 2 b, the rows within eps r0
    b = np.sqrt(3) * eps * a
    h_cand = 0.5 * np.linalg.norm(x1[cand])
    assert h_cand > out0.vertex_radius[0] + 2 * b
    assert 0.5 * 2e-4 < eps * a
    # the certificate did
    assert out1.evaluation[0] == EVAL["contact_change"]
    assert out1.volume[0] == pytest.approx(cells.volumes[0], rel=1e-12)
    # and it matters: without the candidate the cell is larger (the rows kept by the earlier
    # rule would give this volume at their next exact update)
    without = vt.ParticleCells(x1[:-1], a, neighbors="cutoff", cutoff=cutoff, faces=False, derivatives=False)
    assert without.volumes[0] > cells.volumes[0] * (1 + 1e-9)
    assert tp.counters["candidate_faces"] == 1


def test_certificates_survive_save_and_restore():
    """A restored TrackedParticles continues exactly as the saved one (volumes, evaluations,
    every counter, selections included): the certificates are in the save, so the restored
    cells are not selected again."""
    x0, L = fcc_lattice()
    rng = np.random.default_rng(2)
    x0 = x0 + rng.normal(0.0, 0.02, x0.shape)
    v = rng.normal(0.0, 1e-3, x0.shape)
    box = vt.Box(L)
    opts = dict(neighbors="cutoff", cutoff=2.4, epsilon=1e-2)
    a = vt.TrackedParticles(**opts)
    for s in range(6):
        a.step(x0 + s * v, 0.53, box=box, step=s)
    saved = a.save()
    b = vt.TrackedParticles(**opts)
    b.restore(saved)
    before = a.counters["selections"]
    for s in range(6, 12):
        oa = a.step(x0 + s * v, 0.53, box=box, step=s)
        ob = b.step(x0 + s * v, 0.53, box=box, step=s)
        np.testing.assert_array_equal(oa.volume, ob.volume)
        np.testing.assert_array_equal(oa.evaluation, ob.evaluation)
    ca, cb = (dict(t.counters) for t in (a, b))
    assert ca.pop("fix_time") >= 0.0 and cb.pop("fix_time") >= 0.0  # wall time: not reproducible
    assert ca == cb
    # not vacuous: the continued run mostly kept its rows (a lost certificate would select every cell)
    assert a.counters["selections"] - before < 6 * len(x0) / 2


def _without_certificates(saved, fingerprint):
    """The same state in the layout before certificates (save format 2: 13 accounting
    values, no certificate block), built from a format-3 save."""
    head = 1 + fingerprint
    core = saved[head:]
    assert core[1] == 3.0
    acc, rest = core[2:16], core[16:]
    n_faces = int(rest[2])
    faces_end = 3 + 3 * n_faces
    at = faces_end + 1
    for _ in range(int(rest[faces_end])):
        at += 2 + int(rest[at + 1])
    old = np.concatenate([[core[0], 2.0], acc[:13], rest[:faces_end], rest[at:]])
    return np.concatenate([saved[:head], old])


def test_a_save_without_certificates_is_selected_again_and_stays_exact():
    """A state saved before certificates existed (format 2) restores: each tracked cell is
    selected again at its next step (one selection per cell), which keeps its rows unless a
    candidate came near, and the volumes stay within the rule's bound of the exact cells."""
    x0, L = fcc_lattice()
    rng = np.random.default_rng(8)
    x0 = x0 + rng.normal(0.0, 0.02, x0.shape)
    v = rng.normal(0.0, 1e-3, x0.shape)
    box = vt.Box(L)
    eps = 1e-2
    opts = dict(neighbors="cutoff", cutoff=2.4, epsilon=eps)
    a = vt.TrackedParticles(**opts)
    for s in range(4):
        a.step(x0 + s * v, 0.53, box=box, step=s)
    b = vt.TrackedParticles(**opts)
    b.restore(_without_certificates(a.save(), len(b._fingerprint)))
    assert b.counters["candidate_faces"] == 0 and b.counters["selections"] == a.counters["selections"]
    before = b.counters
    x = x0 + 4 * v
    ob = b.step(x, 0.53, box=box, step=4)
    assert b.counters["selections"] - before["selections"] == len(x0)
    err, _ = rel_error(ob, x, 0.53, box)
    assert err.max() <= 3 * eps**2
    oa = a.step(x, 0.53, box=box, step=4)
    kept = ob.evaluation == oa.evaluation
    assert kept.mean() > 0.5  # most cells kept their rows (the others gained a near candidate)
    np.testing.assert_allclose(ob.volume[kept], oa.volume[kept], rtol=1e-12)
