"""vorotrack.TrackedParticles without LAMMPS (the comparison with the fix is in
tests/lammps/test_lammps_tracked.py).

References: mode exact against ParticleCells (contact cells and true cutoff cells) on a
moving, deforming periodic box; tracked volumes against vorotrack.VolumeTracker fed with
rows and keys built here in numpy from the closed forms (bisectors d/2 of the minimum
image, keys = ids); a save/restore round trip against the uninterrupted run; bad input."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

import vorotrack as vt

N = 256  # particles of jittered_fcc(): 4 x 4 x 4 cells of 4


def jittered_fcc(n_cells=4, spacing=1.5, jitter=0.05, seed=3):
    rng = np.random.default_rng(seed)
    base = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    g = np.arange(n_cells)
    cells = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 1, 3)
    x = ((cells + base) * spacing).reshape(-1, 3)
    return x + rng.normal(0.0, jitter, x.shape), n_cells * spacing


def trajectory(steps=12, seed=5, drift=0.01, shrink=0.004):
    """A jittered fcc packing in a periodic box that shrinks along z (by `shrink` per step)
    and shears, particles drifting (by about `drift` per step): contacts change, rows move
    past thresholds."""
    x0, L = jittered_fcc()
    rng = np.random.default_rng(seed)
    v = rng.normal(0.0, drift, x0.shape)
    radii = np.full(len(x0), 0.55)
    for s in range(steps):
        lz = L * (1.0 - shrink * s)
        box = vt.Box((L, L, lz), tilt=(0.5 * shrink * s, 0.0, 0.0))
        x = x0 * np.array([1.0, 1.0, lz / L]) + v * s
        yield s, x, radii, box


def test_mode_exact_is_particle_cells_each_step():
    """Contact and cutoff mode, mode exact: every step's volumes are those of ParticleCells on
    the same snapshot (ids shuffled each step)."""
    contact = vt.TrackedParticles(mode="exact", unbounded="inf")
    cutoff = vt.TrackedParticles(neighbors="cutoff", cutoff=2.5, mode="exact")
    rng = np.random.default_rng(1)
    for s, x, a, box in trajectory():
        order = rng.permutation(len(x))
        ids = np.arange(len(x))[order]
        ref_c = vt.ParticleCells(x, a, box=box, neighbors="contact", faces=False, derivatives=False)
        ref_t = vt.ParticleCells(x, a, box=box, faces=False, derivatives=False)
        out_c = contact.step(x[order], a[order], ids, box=box)
        out_t = cutoff.step(x[order], a[order], ids, box=box)
        back = np.argsort(order)
        vc, vt_ = out_c.volume[back], out_t.volume[back]
        assert np.all(out_c.evaluation == (1 if s == 0 else 5))
        finite = np.isfinite(ref_c.volumes)
        assert np.array_equal(np.isinf(vc), ~finite)
        assert np.max(np.abs(vc[finite] - ref_c.volumes[finite]) / ref_c.volumes[finite]) <= 1e-12
        assert np.all(out_t.status == 0)  # every cell certified within the security radius
        assert np.max(np.abs(vt_ - ref_t.volumes) / ref_t.volumes) <= 1e-12
        assert abs(vt_.sum() - box.volume) <= 1e-10 * box.volume  # the true cells tile the box
    assert contact.counters["mode_exact"] == 11 * N and contact.counters["new_cell"] == N


def numpy_rows(x, a, ids, box):
    """Contact rows from the closed forms: bisectors d/2 of the minimum image for overlapping
    pairs (equal radii), keyed by the neighbour's id; the box is orthorhombic here."""
    L = box.lengths
    keys, R, offsets = [], [], [0]
    for i in range(len(x)):
        d = x - x[i]
        d -= L * np.round(d / L)
        dist = np.linalg.norm(d, axis=1)
        nb = np.flatnonzero((dist <= a[i] + a) & (np.arange(len(x)) != i))
        keys.extend(ids[nb])
        R.extend(d[nb] / 2)
        offsets.append(len(keys))
    return np.array(keys, dtype=np.int64), np.array(R), np.array(offsets)


@pytest.mark.parametrize("rule", [dict(epsilon=2e-3), dict(rule="tolerance", tol=1e-6)])
def test_tracked_volumes_are_the_tracker_on_closed_form_rows(rule):
    """The data path particles -> rows -> tracker: the class's tracked volumes, evaluation codes
    and thresholds are those of a VolumeTracker stepped on rows built here from the closed
    forms (orthorhombic periodic box, equal radii, r0 = 0.55)."""
    tracked = vt.TrackedParticles(unbounded="inf", **rule)
    tracker = vt.VolumeTracker(r0=0.55, **rule)
    kinds = set()
    for s, x, a, box in trajectory(steps=16, drift=3e-4, shrink=3e-4):
        box = vt.Box(box.lengths)  # orthorhombic for the numpy rows
        ids = np.arange(len(x), dtype=np.int64)[::-1].copy()
        out = tracked.step(x, a, ids, box=box)
        wrapped = out.positions
        keys, R, offsets = numpy_rows(wrapped, a, ids, box)
        V = tracker.step(keys, R, offsets, ids, step_number=s)
        assert np.array_equal(out.evaluation, tracker.last_evaluations), s
        fin = np.isfinite(V)
        assert np.array_equal(np.isinf(out.volume), ~fin)
        assert np.max(np.abs(out.volume[fin] - V[fin]) / V[fin]) <= 1e-12, s
        # the tolerance rule's Delta scales ||R1 - R0||_F, a difference of close rows: rows
        # that differ here in the last bit (the image shift is added in another order) move
        # it by ~1e-16 / 1e-4; the paper rule's threshold is epsilon r0 exactly
        np.testing.assert_allclose(out.threshold, tracker.last_update_threshold,
                                   rtol=1e-9 if "tol" in rule else 0.0)
        kinds |= set(out.evaluation.tolist())
    assert {0, 2, 3} <= kinds  # approximate steps, contact changes and threshold updates
    c, t = tracked.counters, tracker.counters
    assert (c["new_cell"], c["contact_change"], c["threshold_updates"], c["approximate"]) == \
        (t["new_cell"], t["contact_change"], t["threshold"], t["approximate"])


def test_save_restore_continues_identically():
    steps = list(trajectory(steps=10))
    a_run = vt.TrackedParticles(check=2, epsilon=0.05)
    outs = []
    for k, (s, x, a, box) in enumerate(steps):
        out = a_run.step(x, a, box=box, step=s)
        if k == 4:
            saved = a_run.save()
            saved_time = a_run.counters["fix_time"]
        if k > 4:
            outs.append(out)
    b_run = vt.TrackedParticles(check=2, epsilon=0.05)
    b_run.restore(saved)
    for (s, x, a, box), want in zip(steps[5:], outs):
        got = b_run.step(x, a, box=box, step=s)
        for name in vt.TrackedStep.__dataclass_fields__:
            assert np.array_equal(getattr(got, name), getattr(want, name), equal_nan=True), (s, name)
    timeless = lambda c: {k: v for k, v in c.items() if k != "fix_time"}  # wall time: not reproducible
    assert timeless(b_run.counters) == timeless(a_run.counters)
    assert b_run.counters["fix_time"] > saved_time > 0.0  # the save keeps the time; the steps add theirs
    assert a_run.counters["approximate"] > 0 and a_run.counters["check_cell_steps"] > 0
    with pytest.raises(ValueError, match="'check' option"):
        vt.TrackedParticles(check=3, epsilon=0.05).restore(saved)
    with pytest.raises(ValueError, match="other mode, rule, epsilon"):
        vt.TrackedParticles(check=2).restore(saved)
    with pytest.raises(ValueError, match="not a saved TrackedParticles"):
        vt.TrackedParticles().restore(saved[:3])
    with pytest.raises(ValueError, match="not a valid saved tracker"):
        vt.TrackedParticles(check=2, epsilon=0.05).restore(saved[:-1])  # the last cell's state cut short


def test_damaged_saves_are_refused_unchanged():
    """Every value of the save's header (the options, the counters, the step numbers, the
    face-area count) set to a value no save holds: refused, the state unchanged."""
    steps = list(trajectory(steps=3))
    tp = vt.TrackedParticles(epsilon=0.05)
    for s, x, a, box in steps[:2]:
        tp.step(x, a, box=box, step=s)
    saved = tp.save()
    header = 1 + 7 + 2 + 11 + 3  # marker, options; core marker, format, accounting, steps, face entries
    for k in range(header):
        for bad in (np.nan, -1.5, 0.5, 1e300):
            damaged = saved.copy()
            damaged[k] = bad
            other = vt.TrackedParticles(epsilon=0.05)
            other.step(*steps[0][1:3], box=steps[0][3], step=0)
            before = other.save()
            try:
                other.restore(damaged)
            except ValueError:
                assert np.array_equal(other.save(), before, equal_nan=True), (k, bad)
            else:  # a value the save may hold (a sum or maximum of relative errors)
                assert np.array_equal(other.save(), damaged, equal_nan=True), (k, bad)


def test_order_and_absent_particles():
    """Cells follow ids: a reordering changes nothing; a particle absent from a step is
    forgotten and comes back as a new cell."""
    steps = list(trajectory(steps=4))
    p, q = vt.TrackedParticles(), vt.TrackedParticles()
    rng = np.random.default_rng(2)
    for s, x, a, box in steps:
        order = rng.permutation(len(x))
        op = p.step(x, a, box=box)
        oq = q.step(x[order], a[order], order, box=box)
        back = np.argsort(order)
        assert np.array_equal(op.evaluation, oq.evaluation[back])
        np.testing.assert_allclose(oq.volume[back], op.volume, rtol=1e-13)
    # the same counters; means of relative errors summed in another order agree to rounding
    pc, qc = p.counters, q.counters
    assert pc.keys() == qc.keys()
    for name in pc:
        if name != "fix_time":  # each object's own wall time
            assert pc[name] == pytest.approx(qc[name], rel=1e-12), name
    s, x, a, box = steps[-1]
    keep = np.arange(1, len(x))
    p.step(x[keep], a[keep], keep, box=box)
    assert 0 not in p.tracked_ids
    out = p.step(x, a, box=box)
    assert out.evaluation[0] == 1  # new cell again


def test_walls_untied_and_coincident_cells():
    """A centre within 1e-3 radii of a wall (the floor face of a 'ppf' box) has an untied wall
    row: tracked like the others (a new cell at its first step), its volume that of the
    half-spaces built here (bisectors of its contacts, the floor z >= 0); a neighbour at the
    centre makes the cell invalid (status 4, NaN) with a warning."""
    x, L = jittered_fcc(n_cells=3)
    x[:, 2] = np.clip(x[:, 2], 0.3, L - 0.3)
    x[0, 2] = 1e-5  # on the floor
    a = np.full(len(x), 0.55)
    box = vt.Box(L, periodic="ppf")
    tp = vt.TrackedParticles()
    out = tp.step(x, a, box=box)
    assert out.evaluation[0] == 1 and out.wall_rows[0] == 1 and out.status[0] == 0 and out.threshold[0] > 0
    d = x - x[0]
    d[:, :2] -= L * np.round(d[:, :2] / L)
    dist = np.linalg.norm(d, axis=1)
    nb = np.flatnonzero((dist <= 1.1) & (dist > 0))
    R = np.vstack([d[nb] / 2, [[0.0, 0.0, -1.0]]])
    f = np.r_[np.sum((d[nb] / 2) ** 2, axis=1), x[0, 2]]
    want = vt.cell_volume(R, f)
    assert abs(out.volume[0] - want) <= 1e-12 * want
    assert tp.counters["untied"] == 1 and tp.counters["exact_updates"] == len(x) == tp.counters["new_cell"]
    y = x.copy()
    y[5] = y[4]
    with pytest.warns(RuntimeWarning, match="invalid"):
        out = vt.TrackedParticles().step(y, a, box=box)
    assert out.status[4] == 4 and np.isnan(out.volume[4]) and out.evaluation[4] == -1


@pytest.mark.parametrize("call, match", [
    (lambda t, x, a: t.step(x[:, :2], a), r"positions must have shape \(N, 3\)"),
    (lambda t, x, a: t.step(np.where(np.arange(len(x))[:, None] == 7, np.nan, x), a), "particle 7: non-finite"),
    (lambda t, x, a: t.step(x, a[:-1]), "radii must be"),
    (lambda t, x, a: t.step(x, -a), "particle 0: radius"),
    (lambda t, x, a: t.step(x, a, np.r_[np.arange(len(x) - 1), 3]), "particles 3 and .* both have id 3"),
    (lambda t, x, a: t.step(x, a, np.arange(len(x))[::-1][:5]), r"ids must have shape"),
    (lambda t, x, a: t.step(x, a, np.arange(len(x)) + 2**32), "outside 0 .. 2\\^32"),
    (lambda t, x, a: t.step(x, a, step=-1), "step must be >= 0"),
    (lambda t, x, a: t.step(x + 100.0, a, box=vt.Box(6.0, periodic=False)), "outside the box"),
    (lambda t, x, a: t.step(x, a, walls=["floor"]), r"walls\[0\] must be a PlaneWall"),
])
def test_bad_step_input_names_it(call, match):
    x, _ = jittered_fcc(n_cells=2)
    a = np.full(len(x), 0.55)
    with pytest.raises(ValueError, match=match):
        call(vt.TrackedParticles(), x, a)


@pytest.mark.parametrize("options, match", [
    (dict(neighbour="contact"), "unknown option 'neighbour'"),
    (dict(neighbors="voronoi"), "neighbors must be one of"),
    (dict(neighbors="cutoff"), "needs cutoff"),
    (dict(cutoff=2.0), "cutoff applies to neighbors='cutoff'"),
    (dict(neighbors="cutoff", cutoff=np.nan), "cutoff must be a finite distance"),
    (dict(mode="fast"), "mode must be one of"),
    (dict(rule="tolerance"), "needs tol"),
    (dict(epsilon=-1.0), "epsilon must be"),
    (dict(r0=0.0), "r0 must be"),
    (dict(unbounded="big"), "unbounded must be one of"),
    (dict(check=-2), "check must be >= 0"),
    (dict(walls=[1.0]), r"walls\[0\] must be"),
    (dict(pressure=(0.0, 0.5)), "pressure: K must be finite and > 0"),
    (dict(pressure=(1.0, 1.5)), "pressure: phi_c must be > 0 and <= 1"),
    (dict(pressure=(1.0,)), r"pressure must be \(K, phi_c\)"),
    (dict(pressure="stiff"), r"pressure must be \(K, phi_c\)"),
])
def test_bad_options_name_them(options, match):
    with pytest.raises(ValueError, match=match):
        vt.TrackedParticles(**options)


def test_too_many_rows_is_an_error_before_tracking():
    # contact mode: every contact is a row (cutoff mode keeps only the planes that cut, far
    # fewer than its candidates)
    x, L = jittered_fcc(n_cells=4, spacing=1.0)
    tp = vt.TrackedParticles()
    with pytest.raises(ValueError, match=f"more than {vt.MAX_ROWS}"):
        tp.step(x, 1.5, box=vt.Box(L))
    assert len(tp.tracked_ids) == 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = vt.TrackedParticles(neighbors="cutoff", cutoff=1.6).step(x, 0.5, box=vt.Box(L))
    assert np.all(out.status == 0)


def test_pressure_is_the_closed_form_of_each_bounded_cell():
    """pressure=(K, phi_c): p = K (phi - phi_c) and E = K [V_s ln(V_c / V) - phi_c (V_c - V)]
    (V_c = V_s / phi_c) of every bounded cell with phi > phi_c, 0 elsewhere; the counters are
    the step's sums and counts.  The reference is the formula written here in numpy."""
    K, phi_c = 2.0, 0.42
    tp = vt.TrackedParticles(pressure=(K, phi_c), unbounded="inf")
    plain = vt.TrackedParticles(unbounded="inf")
    for s, x, a, box in trajectory(steps=4):
        out, ref = tp.step(x, a, box=box), plain.step(x, a, box=box)
        assert np.array_equal(out.volume, ref.volume, equal_nan=True)
        assert not ref.pressure.any() and not ref.pressure_energy.any()  # off: zero columns
        V, Vs = out.volume, 4.0 / 3.0 * np.pi * a**3
        Vc = Vs / phi_c
        on = (out.status == 0) & (V < Vc)
        assert 0 < on.sum() < len(x)  # some cells compact enough, some not
        p = np.where(on, K * (Vs / np.where(on, V, 1.0) - phi_c), 0.0)
        E = np.where(on, K * (Vs * np.log(Vc / np.where(on, V, 1.0)) - phi_c * (Vc - V)), 0.0)
        np.testing.assert_allclose(out.pressure, p, rtol=1e-12, atol=0.0)
        np.testing.assert_allclose(out.pressure_energy, E, rtol=1e-9, atol=1e-15 * K * Vs.max())
        c = tp.counters
        assert c["pressure_cells"] == int(np.sum(p > 0))
        assert c["no_pressure_cells"] == int(np.sum(out.status != 0))
        assert c["pressure_energy_sum"] == pytest.approx(E.sum(), rel=1e-9)
        assert plain.counters["pressure_cells"] == 0 and plain.counters["pressure_energy_sum"] == 0.0


def test_cutoff_tracking_selects_rows_and_follows_the_true_cells():
    """Cutoff mode, tracked: rows are selected by the cell search (counter `selections`,
    one per new cell at the first step), followed between selections, and the tracked
    volumes stay within the paper rule's first-order error of the true cells (ParticleCells);
    mode exact selects nothing and is the true cell."""
    eps = 0.02  # rows move ~0.01 per step: a threshold this large leaves approximate steps
    tracked = vt.TrackedParticles(neighbors="cutoff", cutoff=2.5, epsilon=eps)
    exact = vt.TrackedParticles(neighbors="cutoff", cutoff=2.5, mode="exact")
    for s, x, a, box in trajectory(steps=6):
        out, ex = tracked.step(x, a, box=box), exact.step(x, a, box=box)
        ref = vt.ParticleCells(x, a, box=box, faces=False, derivatives=False)
        assert np.max(np.abs(ex.volume - ref.volumes) / ref.volumes) <= 1e-12
        assert np.all(out.status == 0)
        # first order in rows moved by at most sqrt(3) eps r0: the remainder is within
        # (sqrt(3) eps)^2 relative (r0 = a ~ half the spacing)
        assert np.max(np.abs(out.volume - ref.volumes) / ref.volumes) <= 3 * eps**2
        if s == 0:
            assert tracked.counters["selections"] == len(x)
    c = tracked.counters
    assert c["approximate"] > 0 and c["selections"] >= len(x)
    assert exact.counters["selections"] == 0 and exact.counters["mode_exact"] == 6 * len(x)
