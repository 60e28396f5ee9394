"""The particle -> rows stage from Python: the row policy's rows and keys as ParticleCells
returns them (against rows recomputed here with numpy from the positions), radical rows
with large equal radii (exactly the bisector cells), a centre on a wall (the untied row
through the centre, exact half cells), and the distance-ordered search with a cutoff of 3
diameters on a dense packing (against voro++ and against a small cutoff).

The C++ side (tests/cpp/particle_rows_check.cpp, cell_search_check.cpp) checks the
Jacobians against finite differences and the search against brute force.
"""
from __future__ import annotations

import numpy as np
import pytest

import vorotrack as vt

from _voro import voro_volumes


def _rel(a, b):
    return np.abs(np.asarray(a) / np.asarray(b) - 1)


def _decode(key):
    """(j, image) of a neighbour key: j + ((code + 1) << 32), code the image in base 9."""
    j = key & ((1 << 32) - 1)
    code = (key >> 32) - 1
    image = np.zeros((len(key), 3), dtype=np.int64)
    shifted = code >= 0
    c = np.where(shifted, code, 0)
    for axis in (2, 1, 0):
        image[:, axis] = np.where(shifted, c % 9 - 4, 0)
        c = c // 9
    return j, image


def test_rows_and_keys_are_the_policy_rows():
    rng = np.random.default_rng(41)
    L = 3.0
    x = rng.uniform(0, L, (40, 3))
    a = rng.uniform(0.1, 0.35, 40)
    box = vt.Box(L)
    cells = vt.ParticleCells(x, a, box=box, rows=True, faces=False, derivatives=False, cutoff=1.5)
    rows = cells.rows
    assert rows is not None and len(rows.offsets) == 41 and rows.offsets[-1] == len(rows)
    owner = np.repeat(np.arange(40), np.diff(rows.offsets))
    nb = rows.key >= 0
    j, image = _decode(rows.key[nb])
    xi = cells.positions[owner[nb]]
    d = (cells.positions[j] + image @ box.matrix.T) - xi
    dd = np.einsum("ij,ij->i", d, d)
    lam = 0.5 * (1 + (a[owner[nb]] ** 2 - a[j] ** 2) / dd)
    tied = rows.tied[nb]
    assert np.array_equal(tied, (lam >= 1e-3) & (lam <= 1e3))
    want_R = np.where(tied[:, None], lam[:, None] * d, d)
    want_f = np.where(tied, np.einsum("ij,ij->i", want_R, want_R), lam * dd)
    scale = np.sqrt(dd)
    assert (np.abs(rows.R[nb] - want_R).max(axis=1) / scale).max() < 1e-14
    assert (np.abs(rows.f[nb] - want_f) / dd).max() < 1e-14
    # the rows alone give the cells' volumes back (the core, with their f)
    for i in range(40):
        R, f, _, key = rows.cell(i)
        assert len(set(key.tolist())) == len(key), "keys unique within a cell"
        assert vt.cell_volume(R, f) == pytest.approx(cells.volumes[i], rel=1e-13)
    assert rows.cell(-1)[0].shape == rows.cell(39)[0].shape
    with pytest.raises(IndexError):
        rows.cell(40)
    with pytest.raises(TypeError):
        rows.cell(1.5)


@pytest.mark.parametrize("radius", [1e3, 1e6, 1e7, 1e12])
def test_large_equal_radii_give_exactly_the_bisector_cells(radius):
    """The radical offset without cancellation: equal radii, however large, are bisectors."""
    rng = np.random.default_rng(42)
    x = rng.uniform(0, 4.0, (60, 3))
    radical = vt.ParticleCells(x, radius, box=vt.Box(4.0), cutoff=3.0, faces=False, derivatives=False)
    plain = vt.ParticleCells(x, radius, box=vt.Box(4.0), cutoff=3.0, radical=False, faces=False,
                             derivatives=False)
    assert np.array_equal(radical.volumes, plain.volumes)
    assert abs(radical.volumes.sum() / 64.0 - 1) < 1e-12


def test_centres_on_walls_keep_their_row():
    """A simple-cubic lattice in a box closed along z with layers at z = 0 and z = 4, on the
    box faces: the cells of those layers are exactly half cubes (the face's row passes
    through the centre and is kept, untied); the others unit cubes."""
    g = np.arange(4) + 0.5
    z = np.arange(5, dtype=float)
    x = np.array([[i, j, k] for i in g for j in g for k in z])
    box = vt.Box((4.0, 4.0, 4.0), periodic=(True, True, False))
    for neighbors in ("cutoff", "contact"):
        kw = {"cutoff": 2.5} if neighbors == "cutoff" else {}
        cells = vt.ParticleCells(x, 0.5, box=box, neighbors=neighbors, rows=True, **kw)
        on_face = (x[:, 2] == 0) | (x[:, 2] == 4)
        assert np.abs(cells.volumes[on_face] - 0.5).max() < 1e-14
        assert np.abs(cells.volumes[~on_face] - 1.0).max() < 1e-14
        i = int(np.flatnonzero(x[:, 2] == 0)[0])
        R, f, tied, key = cells.rows.cell(i)
        through = key == -5  # the lower face of axis 2
        assert through.sum() == 1 and not tied[through][0] and f[through][0] == 0.0
        # dV/dx_i of a half cube on its face: moving into the box grows it at rate 1 (area 1)
        assert np.all(np.isfinite(cells.dV_dx_self[i]))
        assert cells.dV_dx_self[i][2] == pytest.approx(1.0, abs=1e-12)


def test_cutoff_three_diameters_on_a_dense_packing(voro_bin):  # noqa: F811
    """More candidates than the row capacity: only the rows that cut reach the engine."""
    rng = np.random.default_rng(43)
    m = 5
    base = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    g = np.array([[i, j, k] for i in range(m) for j in range(m) for k in range(m)], dtype=float)
    cell = (4 * np.pi / 3 * 0.5 ** 3 * 4 / 0.6) ** (1 / 3)  # phi = 0.6 for unit spheres
    x = ((g[:, None, :] + base[None]).reshape(-1, 3) + 0.25) * cell
    x += rng.uniform(-0.1, 0.1, x.shape)
    L = m * cell
    x %= L
    a = rng.uniform(0.4, 0.5, len(x))
    for radical in (False, True):
        far = vt.ParticleCells(x, a, box=vt.Box(L), cutoff=3.0, radical=radical)
        near = vt.ParticleCells(x, a, box=vt.Box(L), cutoff=1.2, radical=radical)
        assert far.complete.all() and near.complete.all()
        # the same cells (the clipping box scales with the cutoff, so rounding differs)
        assert _rel(far.volumes, near.volumes).max() < 1e-13
        assert far.n_rows.max() < 40
        ref = voro_volumes(voro_bin, x, a, (0, 0, 0), (L, L, L), (1, 1, 1), radical=radical)
        assert _rel(far.volumes, ref).max() < 1e-10
