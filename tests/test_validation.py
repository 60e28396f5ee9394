"""Bad input raises ValueError naming the cell and the row; the API's types and shapes."""
from __future__ import annotations

import re

import numpy as np
import pytest

import vorotrack as vt
from _reference import bcc, cube, fcc, tied

SINGLE = [
    lambda R, f=None: vt.cell_volume(R, f),
    lambda R, f=None: vt.cell_geometry(R, f),
]
BATCH = [
    lambda R, offsets, f=None, **kw: vt.cell_volumes(R, offsets, f, **kw),
    lambda R, offsets, f=None, **kw: vt.cell_geometries(R, offsets, f, **kw),
]
single_ids = ["cell_volume", "cell_geometry"]
batch_ids = ["cell_volumes", "cell_geometries"]


def _batch():
    """Cells of 6, 12, 0 and 14 rows."""
    cells = [cube(), fcc(), np.zeros((0, 3)), bcc()]
    R = np.vstack(cells)
    offsets = np.array([0, 6, 18, 18, 32])
    return R, offsets


# ----------------------------------------------------------------- non-finite values

@pytest.mark.parametrize("call", SINGLE, ids=single_ids)
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("row,col", [(0, 0), (3, 1), (5, 2)])
def test_non_finite_R_single(call, bad, row, col):
    R = cube()
    R[row, col] = bad
    with pytest.raises(ValueError, match=rf"cell 0, row {row}\b.*non-finite.*\bR\b"):
        call(R)


@pytest.mark.parametrize("call", SINGLE, ids=single_ids)
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("row", [0, 4])
def test_non_finite_f_single(call, bad, row):
    R = cube()
    f = tied(R)
    f[row] = bad
    with pytest.raises(ValueError, match=rf"cell 0, row {row}\b.*non-finite.*\bf\b"):
        call(R, f)


@pytest.mark.parametrize("call", BATCH, ids=batch_ids)
@pytest.mark.parametrize("stacked,cell,row", [(0, 0, 0), (5, 0, 5), (6, 1, 0), (17, 1, 11),
                                              (18, 3, 0), (25, 3, 7), (31, 3, 13)])
def test_non_finite_R_batch_names_cell_and_row(call, stacked, cell, row):
    R, offsets = _batch()
    R[stacked, 1] = np.nan
    with pytest.raises(ValueError, match=rf"cell {cell}, row {row}\b"):
        call(R, offsets)
    R[stacked, 1] = np.inf
    with pytest.raises(ValueError, match=rf"cell {cell}, row {row}\b"):
        call(R, offsets, threads=2)


@pytest.mark.parametrize("call", BATCH, ids=batch_ids)
@pytest.mark.parametrize("stacked,cell,row", [(2, 0, 2), (6, 1, 0), (20, 3, 2), (31, 3, 13)])
def test_non_finite_f_batch_names_cell_and_row(call, stacked, cell, row):
    R, offsets = _batch()
    f = tied(R)
    f[stacked] = np.nan
    with pytest.raises(ValueError, match=rf"cell {cell}, row {row}\b.*\bf\b"):
        call(R, offsets, f)


@pytest.mark.parametrize("engine", sorted(vt.ENGINES))
@pytest.mark.parametrize("where", ["R", "f"])
def test_non_finite_found_by_every_engine_names_cell_row_and_argument(engine, where):
    """The batch path leaves the finite test to the core: every engine must refuse the
    cell and name the row, and the message must say which argument holds the value."""
    R, offsets = _batch()
    f = tied(R)
    if where == "R":  # stacked row 20: cell 3, row 2
        R[20, 0] = np.nan
    else:
        f[20] = np.nan
    for call in (vt.cell_volumes, vt.cell_geometries):
        with pytest.raises(ValueError, match=rf"cell 3, row 2: non-finite value in {where}\b"):
            call(R, offsets, f, engine=engine)
    if where == "R":  # tied f too
        with pytest.raises(ValueError, match=r"cell 3, row 2: non-finite value in R\b"):
            vt.cell_volumes(R, offsets, engine=engine)


def test_first_bad_row_is_named():
    R, offsets = _batch()
    R[25, 0] = np.nan
    R[7, 2] = np.inf
    with pytest.raises(ValueError, match=r"cell 1, row 1\b"):
        vt.cell_volumes(R, offsets)


# ----------------------------------------------------------------- shapes

@pytest.mark.parametrize("call", SINGLE, ids=single_ids)
@pytest.mark.parametrize("R", [np.zeros((6, 2)), np.zeros((6, 4)), np.zeros(18), np.zeros((1, 6, 3)),
                               np.float64(1.0)], ids=["n2", "n4", "flat", "3d", "scalar"])
def test_R_wrong_shape(call, R):
    with pytest.raises(ValueError, match=r"shape \(n, 3\)"):
        call(R)


def test_R_wrong_shape_batch():
    with pytest.raises(ValueError, match=r"shape \(n, 3\)"):
        vt.cell_volumes(np.zeros((12, 2)), [0, 6, 12])
    with pytest.raises(ValueError, match=r"shape \(n, 3\)"):
        vt.cell_geometries(np.zeros(36), [0, 6, 12])


@pytest.mark.parametrize("R", [[["a", "b", "c"]], [[1, 2], [3]], object()], ids=["str", "ragged", "object"])
def test_R_not_numeric(R):
    with pytest.raises(ValueError, match=r"\bR\b"):
        vt.cell_volume(R)


@pytest.mark.parametrize("call", SINGLE, ids=single_ids)
@pytest.mark.parametrize("f", [np.ones(5), np.ones(7), np.ones((6, 1)), np.ones((1, 6)), np.float64(1.0)],
                         ids=["short", "long", "column", "row", "scalar"])
def test_f_wrong_length(call, f):
    with pytest.raises(ValueError, match=r"f must have shape \(6,\)"):
        call(cube(), f)


def test_f_wrong_length_batch():
    R, offsets = _batch()
    with pytest.raises(ValueError, match=rf"f must have shape \({len(R)},\)"):
        vt.cell_volumes(R, offsets, np.ones(len(R) - 1))
    with pytest.raises(ValueError, match=rf"f must have shape \({len(R)},\)"):
        vt.cell_geometries(R, offsets, np.ones(6))


# ----------------------------------------------------------------- offsets

@pytest.mark.parametrize("call", BATCH, ids=batch_ids)
def test_offsets_not_starting_at_zero(call):
    R, _ = _batch()
    with pytest.raises(ValueError, match=r"start at 0.*offsets\[0\] = 1"):
        call(R, [1, 6, 18, 32])
    with pytest.raises(ValueError, match=r"start at 0"):
        call(R, [-1, 6, 18, 32])


@pytest.mark.parametrize("call", BATCH, ids=batch_ids)
def test_offsets_decreasing(call):
    R, _ = _batch()
    with pytest.raises(ValueError, match=r"non-decreasing.*cell 1\b.*offsets\[1\] = 18 > offsets\[2\] = 6"):
        call(R, [0, 18, 6, 32])
    with pytest.raises(ValueError, match=r"non-decreasing.*cell 2\b"):
        call(R, [0, 6, 18, 10, 32])


@pytest.mark.parametrize("call", BATCH, ids=batch_ids)
@pytest.mark.parametrize("last", [31, 33, 0])
def test_offsets_not_ending_at_len_R(call, last):
    R, _ = _batch()
    with pytest.raises(ValueError, match=rf"end at len\(R\) = 32.*offsets\[-1\] = {last}\b"):
        call(R, [0, 6, 18, last] if last else [0])


@pytest.mark.parametrize("offsets", [[], [[0, 32]], np.zeros((2, 2), dtype=int), [0, 6.5, 32], ["0", "32"]],
                         ids=["empty", "2d", "2d-int", "fractional", "strings"])
def test_offsets_malformed(offsets):
    R, _ = _batch()
    with pytest.raises(ValueError, match=r"offsets"):
        vt.cell_volumes(R, offsets)


# ----------------------------------------------------------------- too many rows

def _too_many(n):
    rng = np.random.default_rng(n)
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1)[:, None]


def test_max_rows_is_at_least_64():
    assert isinstance(vt.MAX_ROWS, int) and vt.MAX_ROWS >= 64


@pytest.mark.parametrize("call", SINGLE, ids=single_ids)
def test_too_many_rows_single(call):
    M = vt.MAX_ROWS
    R = _too_many(M + 1)
    with pytest.raises(ValueError, match=rf"cell 0, row {M}\b.*{M + 1} rows.*at most {M}"):
        call(R)
    call(R[:M])  # exactly MAX_ROWS is fine


def test_max_rows_cell_is_computed():
    """A cell with exactly MAX_ROWS rows (many redundant) gives the right volume."""
    M = vt.MAX_ROWS
    dist = np.linspace(1.1, 4.0, M - 6)[:, None]  # beyond the cube's circumradius 0.866
    R = np.vstack([cube(), dist * _too_many(M - 6)])
    assert len(R) == M
    assert vt.cell_volume(R) == pytest.approx(1.0, rel=1e-13)
    assert vt.cell_geometry(R).n_faces == 6


@pytest.mark.parametrize("call", BATCH, ids=batch_ids)
def test_too_many_rows_batch_names_cell(call):
    M = vt.MAX_ROWS
    R, offsets = _batch()
    big = _too_many(M + 5)
    R2 = np.vstack([R, big, cube()])
    offs = np.concatenate([offsets, [32 + M + 5, 32 + M + 11]])
    with pytest.raises(ValueError, match=rf"cell 4, row {M}\b.*{M + 5} rows"):
        call(R2, offs)


# ----------------------------------------------------------------- engine and threads

@pytest.mark.parametrize("engine", ["qhull", "", "Lasserre", None, 1])
def test_bad_engine(engine):
    R, offsets = _batch()
    for call in (lambda: vt.cell_volume(cube(), engine=engine),
                 lambda: vt.cell_geometry(cube(), engine=engine),
                 lambda: vt.cell_volumes(R, offsets, engine=engine),
                 lambda: vt.cell_geometries(R, offsets, engine=engine)):
        with pytest.raises(ValueError, match=r"engine must be one of.*auto.*lasserre"):
            call()


@pytest.mark.parametrize("threads", [0, -1, 1.5, True, "2", np.float64(2.0)])
@pytest.mark.parametrize("call", BATCH, ids=batch_ids)
def test_bad_threads(call, threads):
    R, offsets = _batch()
    with pytest.raises(ValueError, match=r"threads must be a positive integer"):
        call(R, offsets, threads=threads)


@pytest.mark.parametrize("threads", [None, 1, 2, 3, 64, np.int32(2)])
def test_good_threads(threads):
    R, offsets = _batch()
    v = vt.cell_volumes(R, offsets, threads=threads)
    np.testing.assert_allclose(v[[0, 1, 3]], [1.0, 2.0, 4.0], rtol=1e-14)
    assert v[2] == np.inf


# ----------------------------------------------------------------- API shapes and types

def test_cell_geometry_fields():
    R = bcc()
    g = vt.cell_geometry(R)
    assert isinstance(g, vt.CellGeometry)
    assert isinstance(g.volume, float) and isinstance(g.status, str) and isinstance(g.n_faces, int)
    assert g.face_areas.shape == (14,) and g.gradient_f.shape == (14,)
    for name in ("face_centroids", "gradient", "gradient_R"):
        assert getattr(g, name).shape == (14, 3)
        assert getattr(g, name).dtype == np.float64
    assert isinstance(vt.cell_volume(R), float)


def test_cell_geometries_fields():
    R, offsets = _batch()
    geo = vt.cell_geometries(R, offsets)
    assert isinstance(geo, vt.CellGeometries) and len(geo) == 4
    assert geo.volumes.shape == (4,) and geo.n_faces.shape == (4,) and geo.status.shape == (4,)
    assert list(geo.status) == ["bounded", "bounded", "unbounded", "bounded"]
    assert list(geo.n_faces) == [6, 12, 0, 14]
    assert geo.face_areas.shape == (32,) and geo.gradient_f.shape == (32,)
    assert geo.face_centroids.shape == geo.gradient.shape == geo.gradient_R.shape == (32, 3)
    c = geo.cell(3)
    assert isinstance(c, vt.CellGeometry) and c.gradient.shape == (14, 3)
    assert c.volume == pytest.approx(4.0, rel=1e-14)
    e = geo.cell(2)
    assert e.status == "unbounded" and e.volume == np.inf and e.gradient.shape == (0, 3)
    v = vt.cell_volumes(R, offsets)
    assert v.shape == (4,) and v.dtype == np.float64


def test_module_constants():
    assert vt.STATUS_NAMES[:3] == ("bounded", "unbounded", "empty")
    assert set(vt.ENGINES) >= {"auto", "lasserre"}
    assert 1e-12 <= vt.TOLERANCE <= 1e-7


def test_public_functions_documented():
    for fn in (vt.cell_volume, vt.cell_geometry, vt.cell_volumes, vt.cell_geometries):
        doc = fn.__doc__ or ""
        assert re.search(r"shape", doc) or "Parameters as in" in doc, fn.__name__
