"""The fix builds its rows with the core's row policy and cell search, like ParticleCells:
on one snapshot (neighbors cutoff, mode exact) the fix's rows (its `cell_rows` output:
every cell's keys, rows and face areas) are the rows `vorotrack.ParticleCells(rows=True)`
selects -- the same neighbours in the same order, only the planes that cut the cell --
within 1e-14 relative, and are the rows of the closed forms (bisector d/2, radical plane
lambda d, SPEC E46) from the dumped positions within 1e-14 relative; their face keys,
areas and volumes are ParticleCells' (areas and volumes within 1e-12), monodisperse and
radical, on 1 and 2 ranks."""
from __future__ import annotations

import numpy as np
import pytest

import vorotrack
from _geometry import cell_vertices, keep_bound
from _lmp import read_dump, run_lmp

L = 7.0
DECK = """
units lj
atom_style sphere
boundary p p p
region box block 0 7 0 7 0 7
create_box 1 box
create_atoms 1 random 300 8812 NULL overlap 0.6 maxtry 2000
set type 1 diameter 1.0
variable d atom 0.7+0.6*random(0,1,4477)
${radii}
pair_style zero 1.0
pair_coeff * *
neighbor 0.3 bin
comm_modify cutoff 3.4
fix vt all voronoi/track neighbors cutoff 2.8 mode exact cell_rows rows.txt
dump d all custom 1 vt.dump id x y z radius f_vt[1] f_vt[2]
dump_modify d format float %.17g sort id
run 0
"""


def read_cell_rows(path):
    """{atom id: (keys, R, f, tied, area)} of step 0."""
    data = np.loadtxt(path, comments="#", ndmin=2)
    assert np.all(data[:, 0] == 0)
    cells = {}
    ids = data[:, 1].astype(np.int64)
    for i in np.unique(ids):
        rows = data[ids == i]
        cells[int(i)] = (rows[:, 2].astype(np.int64), rows[:, 3:6], rows[:, 6], rows[:, 7] == 1,
                         rows[:, 8])
    return cells


def closed_form_row(d, a_i, a_j, radical):
    """The tied row of neighbour d (SPEC E46; lambda = 1/2 for equal radii or bisectors)."""
    lam = 0.5 + (0.5 * (a_i - a_j) * (a_i + a_j) / (d @ d) if radical else 0.0)
    return lam * d


@pytest.mark.parametrize("np_", [1, 2])
@pytest.mark.parametrize("radii", ["equal", "polydisperse"])
def test_fix_rows_are_the_policy_rows_of_particle_cells(lammps_plugin, tmp_path, np_, radii):
    setting = "set group all diameter v_d" if radii == "polydisperse" else ""
    run_lmp(DECK.replace("${radii}", setting), tmp_path, np_=np_)
    (_, cols, d), = read_dump(tmp_path / "vt.dump")
    ids, x, a, V, status = d[:, 0].astype(np.int64), d[:, 1:4], d[:, 4], d[:, 5], d[:, 6]
    assert np.all(status == 0)
    radical = radii == "polydisperse"
    cells = read_cell_rows(tmp_path / "rows.txt")
    assert sorted(cells) == ids.tolist()
    ref = vorotrack.ParticleCells(x, a, box=vorotrack.Box(L), radical=True, derivatives=False,
                                  rows=True, cutoff=2.8)
    assert (np.abs(V - ref.volumes) / ref.volumes).max() <= 1e-12
    faces = ref.faces
    worst_row = worst_ref = worst_area = 0.0
    n_rows = []
    for c, i in enumerate(ids):
        keys, R, f, tied, area = cells[int(i)]
        # ParticleCells' rows of this cell: the same neighbours in the same order (its keys
        # are input indices with the image code; the fix's are atom IDs of the minimum
        # image, as the box is larger than twice the neighbour cutoff)
        R_ref, f_ref, tied_ref, key_ref = ref.rows.cell(c)
        assert np.all(key_ref >= 0)
        assert keys.tolist() == ids[key_ref & 0xFFFFFFFF].tolist(), f"atom {i}: rows differ"
        assert np.all(tied) and np.all(tied_ref)
        worst_ref = max(worst_ref, (np.abs(R - R_ref).max(axis=1) / np.linalg.norm(R_ref, axis=1)).max())
        n_rows.append(len(keys))
        dd = x - x[c]
        dd -= L * np.round(dd / L)
        for k, key in enumerate(keys):
            j = int(np.searchsorted(ids, key))
            want = closed_form_row(dd[j], a[c], a[j], radical)
            worst_row = max(worst_row, np.abs(R[k] - want).max() / np.linalg.norm(want))
            assert f[k] == R[k] @ R[k]
        # the faces: the same keys and areas as ParticleCells'
        lo, hi = faces.offsets[c], faces.offsets[c + 1]
        total = faces.area[lo:hi].sum()
        theirs = {int(ids[j]): A for j, A in zip(faces.neighbor[lo:hi], faces.area[lo:hi])
                  if A > 1e-9 * total}
        ours = {int(kk): A for kk, A in zip(keys, area) if A > 1e-9 * total}
        assert sorted(ours) == sorted(theirs), f"atom {i}: face keys differ"
        for kk, A in ours.items():
            worst_area = max(worst_area, abs(A - theirs[kk]) / total)
    assert worst_row <= 1e-14, f"max relative row difference {worst_row:.3e}"
    assert worst_ref <= 1e-14, f"max relative row difference to ParticleCells {worst_ref:.3e}"
    # only the planes that cut: far fewer rows than the ~80 candidates within the cutoff
    assert max(n_rows) < 60
    assert worst_area <= 1e-12, f"max face-area difference {worst_area:.3e} of the cell's area"


EPSILON = 1e-3                 # the paper rule's default eps
# a clearance this close (relative to rho) to the keep bound is decided by rounding: not checked
BORDERLINE = 1e-10


@pytest.mark.parametrize("radii", ["equal", "polydisperse"])
def test_tracked_selection_adds_the_candidates_near_the_cell(lammps_plugin, tmp_path, radii):
    """mode approx, at the first step (every cell new, selected by the search): a cell's
    tracked rows are ParticleCells' rows, in their order, then every other neighbour whose
    clearance -- how far its plane lies beyond the cell, h_j - max_v n_j . v over the cell's
    vertices v -- is below certificate_keep_margin b (+ the certificates' margin 1e-9 rho;
    b = sqrt(3) eps r0, the paper rule's bound on a row's motion, r0 the radius, eps 1e-3).
    The vertices are enumerated here from the closed-form planes of ParticleCells' rows
    (checked against its farthest vertex rho)."""
    setting = "set group all diameter v_d" if radii == "polydisperse" else ""
    run_lmp(DECK.replace("${radii}", setting).replace("mode exact", "mode approx"), tmp_path)
    (_, cols, d), = read_dump(tmp_path / "vt.dump")
    ids, x, a = d[:, 0].astype(np.int64), d[:, 1:4], d[:, 4]
    radical = radii == "polydisperse"
    cells = read_cell_rows(tmp_path / "rows.txt")
    ref = vorotrack.ParticleCells(x, a, box=vorotrack.Box(L), radical=True, faces=False,
                                  derivatives=False, rows=True, cutoff=2.8)
    extra_total = borderline = 0
    for c, i in enumerate(ids):
        keys = cells[int(i)][0]
        key_ref = ref.rows.cell(c)[3]
        n = len(key_ref)
        assert keys[:n].tolist() == ids[key_ref & 0xFFFFFFFF].tolist(), f"atom {i}"
        dd = x - x[c]
        dd -= L * np.round(dd / L)
        dist2 = np.einsum("ij,ij->i", dd, dd)
        dist = np.sqrt(np.where(dist2 > 0, dist2, 1.0))
        lam = 0.5 + (0.5 * (a[c] - a) * (a[c] + a) / np.where(dist2 > 0, dist2, 1.0) if radical else 0.0)
        lam = np.broadcast_to(lam, dist2.shape)
        u = dd / dist[:, None]           # the planes u_j . x <= h_j (SPEC E46)
        h = lam * dist
        rows = key_ref & 0xFFFFFFFF
        rho = ref.max_vertex_distance[c]
        v = cell_vertices(u[rows], h[rows], rho)
        assert abs(np.linalg.norm(v, axis=1).max() - rho) <= 1e-12 * rho, f"atom {i}: vertices"
        clearance = h - (v @ u.T).max(axis=0)
        keep = keep_bound(EPSILON, a[c], rho)
        others = (dist2 > 0) & (dist2 < 2.8 ** 2)
        others[rows] = False
        assert np.all(lam[others] > 1e-3) and np.all(lam[others] < 1e3)  # tied rows
        near = others & (clearance < keep - BORDERLINE * rho)
        unsure = others & (np.abs(clearance - keep) <= BORDERLINE * rho)
        borderline += int(unsure.sum())
        extra = set(keys[n:].tolist())
        assert len(keys[n:]) == len(extra), f"atom {i}: an extra row repeats"
        assert set(ids[near].tolist()) <= extra <= set(ids[near | unsure].tolist()), f"atom {i}: extra rows"
        extra_total += len(extra)
    assert extra_total > 0, "some other candidates lie within the keep margin of their cell"
    assert borderline == 0, f"{borderline} candidates at the keep bound to rounding"
