"""Bad input at the Python API gives a clear TypeError/ValueError naming the argument, never a
silently converted number: complex, bool, str and object arrays, floats where ids are
needed, integers beyond int64, Python indexing of CellGeometries.cell, and the box's
periodicity strings.  Real numbers in any layout (non-contiguous, Fortran order,
big-endian, float32, integers) must work and give the same result as float64.

Expected values: the unit cube (volume 1, faces 1) and the double cube (volume 8) are
closed forms; layout variants are compared with the plain float64 call of the same cell.
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest

import vorotrack as vt
from vorotrack.voronoi_cli import _periodic as cli_periodic

CUBE = np.array([[.5, 0, 0], [-.5, 0, 0], [0, .5, 0], [0, -.5, 0], [0, 0, .5], [0, 0, -.5]])
TWO_CELLS = np.vstack([CUBE, 2 * CUBE])  # volumes 1 and 8
TWO_OFFSETS = np.array([0, 6, 12])


@pytest.fixture(autouse=True)
def _warnings_are_errors():
    """A ComplexWarning (or any other) would mean numpy converted something silently."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


def _raises_naming(exc_types, name, fn, *args, **kw):
    with pytest.raises(exc_types) as info:
        fn(*args, **kw)
    assert name in str(info.value), f"{info.value!r} does not name {name!r}"
    assert "\n" not in str(info.value)
    return info.value


# ------------------------------------------------------------------ float arrays

NOT_REAL = {
    "complex": lambda a: a + 1j,
    "complex, zero imaginary part": lambda a: a.astype(complex),
    "bool": lambda a: a != 0,
    "str": lambda a: a.astype(str),
    "object": lambda a: a.astype(object),
    "bytes": lambda a: a.astype("S8"),
    "datetime": lambda a: np.zeros(a.shape, dtype="datetime64[s]"),
}


@pytest.mark.parametrize("kind", list(NOT_REAL))
@pytest.mark.parametrize("fn", [vt.cell_volume, vt.cell_geometry], ids=["cell_volume", "cell_geometry"])
def test_single_cell_rows_must_be_real(fn, kind):
    err = _raises_naming(TypeError, "R", fn, NOT_REAL[kind](CUBE))
    assert isinstance(err, ValueError)  # callers that catch bad input as ValueError still do


@pytest.mark.parametrize("kind", list(NOT_REAL))
def test_offsets_f_must_be_real(kind):
    f = np.sum(CUBE**2, axis=1)
    _raises_naming(TypeError, "f", vt.cell_volume, CUBE, NOT_REAL[kind](f))
    _raises_naming(TypeError, "R", vt.cell_volumes, NOT_REAL[kind](TWO_CELLS), TWO_OFFSETS)
    _raises_naming(TypeError, "f", vt.cell_geometries, TWO_CELLS, TWO_OFFSETS, NOT_REAL[kind](np.ones(12)))


@pytest.mark.parametrize("offsets", [TWO_OFFSETS + 0j, TWO_OFFSETS.astype(bool), TWO_OFFSETS.astype(str),
                                     np.array([0, 6, 12.0], dtype=object), np.array([0, 6.5, 12]),
                                     np.array([0.0, 6.0, 1e300]), np.array([0, 6, np.nan])],
                         ids=["complex", "bool", "str", "object", "fraction", "huge float", "nan"])
def test_csr_offsets_must_be_integers(offsets):
    _raises_naming(ValueError, "offsets", vt.cell_volumes, TWO_CELLS, offsets)


def test_offsets_beyond_int64():
    _raises_naming(ValueError, "offsets", vt.cell_volumes, TWO_CELLS, np.array([0, 6, 2**63], dtype=np.uint64))
    _raises_naming(ValueError, "offsets", vt.cell_volumes, TWO_CELLS, [0, 6, 2**64])


def test_ragged_rows_name_the_argument():
    _raises_naming(ValueError, "R", vt.cell_volume, [[1, 0, 0], [0, 1]])
    _raises_naming(ValueError, "offsets", vt.cell_volumes, TWO_CELLS, [[0, 6], [12]])


LAYOUTS = {
    "big-endian": lambda a: a.astype(">f8"),
    "fortran": np.asfortranarray,
    "strided": lambda a: np.repeat(a, 2, axis=0)[::2],
    "interleaved view": lambda a: np.stack([a, -a], axis=-1)[..., 0],  # every element 16 bytes apart
    "transposed view": lambda a: np.ascontiguousarray(a.T).T,
    "float32": lambda a: a.astype(np.float32),
    "longdouble": lambda a: a.astype(np.longdouble),
    "int (scaled)": lambda a: (2 * a).astype(np.int64),
    "list": lambda a: a.tolist(),
}


@pytest.mark.parametrize("layout", list(LAYOUTS))
def test_any_real_layout_works(layout):
    R = LAYOUTS[layout](CUBE)
    want = 8.0 if layout == "int (scaled)" else 1.0
    assert vt.cell_volume(R) == want
    g = vt.cell_geometry(R)
    assert g.volume == want and np.allclose(g.face_areas, want ** (2 / 3), rtol=1e-15, atol=0)
    stacked = LAYOUTS[layout](TWO_CELLS)
    want2 = np.array([1.0, 8.0]) * (8.0 if layout == "int (scaled)" else 1.0)
    np.testing.assert_array_equal(vt.cell_volumes(stacked, TWO_OFFSETS), want2)
    f = np.sum(np.asarray(TWO_CELLS, float) ** 2, axis=1)
    if layout != "int (scaled)":
        np.testing.assert_array_equal(vt.cell_volumes(stacked, TWO_OFFSETS, LAYOUTS[layout](f)), want2)


def test_object_arrays_of_python_ints_are_integers():
    t = vt.VolumeTracker()
    v = t.step(np.arange(6).astype(object), CUBE, np.array([0, 6], dtype=object), cell_ids=np.array([9], dtype=object))
    assert v.tolist() == [1.0] and 9 in t
    _raises_naming(TypeError, "cell_ids", t.remove, np.array([9, 1.5], dtype=object))


def test_big_endian_offsets_and_keys():
    np.testing.assert_array_equal(vt.cell_volumes(TWO_CELLS, TWO_OFFSETS.astype(">i8")), [1.0, 8.0])
    t = vt.VolumeTracker()
    v = t.step(np.arange(12).astype(">i8"), TWO_CELLS.astype(">f8"), TWO_OFFSETS.astype(">i4"),
               cell_ids=np.array([3, 4], dtype=">u2"))
    np.testing.assert_array_equal(v, [1.0, 8.0])
    assert 3 in t and 4 in t


@pytest.mark.parametrize("threads", [2**70, 10**6, np.int64(2**40)])
def test_absurd_thread_counts(threads):
    _raises_naming(ValueError, "threads", vt.cell_volumes, TWO_CELLS, TWO_OFFSETS, threads=threads)


# ------------------------------------------------------------------ CellGeometries.cell

def test_cell_indexes_like_a_sequence():
    g = vt.cell_geometries(TWO_CELLS, TWO_OFFSETS)
    for c, want in ((0, 1.0), (1, 8.0), (-1, 8.0), (-2, 1.0), (np.int32(-1), 8.0)):
        one = g.cell(c)
        assert one.volume == want
        # every field from the same cell: compare with the cell computed alone
        alone = vt.cell_geometry(TWO_CELLS[:6] if want == 1.0 else TWO_CELLS[6:])
        np.testing.assert_array_equal(one.face_areas, alone.face_areas)
        np.testing.assert_array_equal(one.gradient, alone.gradient)
        assert one.n_faces == alone.n_faces == 6
    for c in (2, -3, 10**30):
        with pytest.raises((IndexError, ValueError), match="cell|c "):
            g.cell(c)
    with pytest.raises(IndexError, match="out of range"):
        g.cell(-3)
    for c in (1.0, True, "0", None, [0]):
        _raises_naming(TypeError, "c", g.cell, c)


# ------------------------------------------------------------------ the tracker

@pytest.fixture
def tracker():
    t = vt.VolumeTracker()
    t.step(np.arange(12), TWO_CELLS, TWO_OFFSETS, cell_ids=[1, 2])
    return t


@pytest.mark.parametrize("bad", [1.7, 1.0, np.float64(1.0), True, "1", None, 1 + 0j])
def test_tracker_ids_must_be_integers(tracker, bad):
    _raises_naming(TypeError, "cell_id", tracker.__contains__, bad)
    _raises_naming(TypeError, "cell_id", tracker.export_cell, bad)
    _raises_naming(TypeError, "cell_id", tracker.import_cell, bad, tracker.export_cell(1))
    if bad is not None:
        _raises_naming(TypeError, "cell_ids", tracker.remove, [bad])
        _raises_naming(TypeError, "cell_ids", tracker.step, np.arange(6), CUBE, [0, 6], cell_ids=[bad])
    assert len(tracker) == 2 and 1 in tracker and 2 in tracker


def test_remove_float_id_is_refused_not_truncated(tracker):
    with pytest.raises(TypeError, match="cell_ids"):
        tracker.remove([1.7])
    assert 1 in tracker
    with pytest.raises(TypeError, match="cell_id"):
        1.5 in tracker  # noqa: B015  (the test is that it raises)
    assert tracker.remove(np.int16(1)) == 1 and 1 not in tracker
    assert tracker.remove(np.array([2, 2, 99])) == 1 and len(tracker) == 0


@pytest.mark.parametrize("big", [2**63, -(2**63) - 1, 2**64, 10**30])
def test_tracker_ids_beyond_int64(tracker, big):
    _raises_naming(ValueError, "cell_id", tracker.__contains__, big)
    _raises_naming(ValueError, "cell_id", tracker.export_cell, big)
    _raises_naming(ValueError, "cell_ids", tracker.remove, [big])
    _raises_naming(ValueError, "cell_ids", tracker.step, np.arange(6), CUBE, [0, 6], cell_ids=[big])
    _raises_naming(ValueError, "keys", tracker.step, np.array([big] * 6, dtype=object), CUBE, [0, 6])
    assert (-(2**63)) not in tracker and (2**63 - 1) not in tracker  # the limits themselves are ids


@pytest.mark.parametrize("kind", ["complex", "bool", "str", "object"])
def test_tracker_rows_and_keys_must_be_real(kind):
    t = vt.VolumeTracker()
    _raises_naming(TypeError, "R", t.step, np.arange(6), NOT_REAL[kind](CUBE), [0, 6])
    _raises_naming(TypeError, "keys", t.step, NOT_REAL[kind](np.arange(6.0) + 1), CUBE, [0, 6])
    _raises_naming(TypeError, "r0", t.step, np.arange(6), CUBE, [0, 6], r0=NOT_REAL[kind](np.ones(1)))
    assert t.counters["steps"] == 0


@pytest.mark.parametrize("name, value", [
    ("epsilon", "1e-3"), ("epsilon", 1e-3 + 0j), ("epsilon", True), ("epsilon", [1e-3]),
    ("r0", "1"), ("r0", True), ("r0", np.ones(1)), ("r0", 1 + 0j),
])
def test_tracker_parameters_must_be_real_numbers(name, value):
    _raises_naming(TypeError, name, vt.VolumeTracker, **{name: value})


@pytest.mark.parametrize("value", ["1e-5", True, 1e-5 + 0j])
def test_tolerance_must_be_a_real_number(value):
    _raises_naming(TypeError, "tol", vt.VolumeTracker, rule="tolerance", tol=value)


@pytest.mark.parametrize("name, value", [("mode", ["approx"]), ("mode", 0), ("rule", {"paper"}), ("rule", None),
                                         ("engine", ["auto"]), ("mode", "APPROX")])
def test_tracker_choices_name_the_argument(name, value):
    _raises_naming(ValueError, name, vt.VolumeTracker, **{name: value})


def test_step_number_must_be_a_non_negative_integer():
    t = vt.VolumeTracker()
    _raises_naming(TypeError, "step_number", t.step, np.arange(6), CUBE, [0, 6], step_number=1.5)
    _raises_naming(ValueError, "step_number", t.step, np.arange(6), CUBE, [0, 6], step_number=-3)
    _raises_naming(ValueError, "step_number", t.step, np.arange(6), CUBE, [0, 6], step_number=2**63)
    t.step(np.arange(6), CUBE, [0, 6], step_number=np.int64(5))
    assert t.counters["steps"] == 1


def test_tracker_restore_input_types(tracker):
    saved = tracker.save()
    before = saved.tobytes()
    for bad in (saved + 0j, saved.astype(object), saved.astype(str)):
        _raises_naming(TypeError, "saved", tracker.restore, bad)
    _raises_naming(TypeError, "state", tracker.import_cell, 5, tracker.export_cell(1) + 0j)
    assert tracker.save().tobytes() == before
    tracker.restore(saved.astype(">f8"))  # a byte-swapped copy is the same save
    assert tracker.save().tobytes() == before


# ------------------------------------------------------------------ periodicity

@pytest.mark.parametrize("text, want", [("ppp", (True,) * 3), ("fff", (False,) * 3), ("ppf", (True, True, False)),
                                        ("fpf", (False, True, False)), ("PPF", (True, True, False)),
                                        ("p p f", (True, True, False))])
def test_periodic_strings(text, want):
    assert vt.Box(4, periodic=text).periodic == want
    assert vt.Box.from_bounds((0, 0, 0), (1, 2, 3), periodic=text).periodic == want
    assert cli_periodic(text) == want  # the CLI's --periodic is the same parser
    p = "".join("p" if v else "f" for v in want)
    assert f"periodic='{p}'" in repr(vt.Box(4, periodic=text))


@pytest.mark.parametrize("bad", ["abc", "pp", "pppp", "ppx", "", "pps", "ppm", [1, 1, 1], (True, True), None, 5,
                                 1.0, (True, True, "f"), np.array([1, 0, 1])])
def test_periodic_rejects_everything_else(bad):
    _raises_naming(ValueError, "periodic", vt.Box, 4, periodic=bad)
    if isinstance(bad, str):
        _raises_naming(ValueError, "--periodic", cli_periodic, bad)


def test_periodic_bools_and_numpy_bools():
    assert vt.Box(4, periodic=False).periodic == (False,) * 3
    assert vt.Box(4, periodic=np.bool_(True)).periodic == (True,) * 3
    assert vt.Box(4, periodic=np.array([True, False, True])).periodic == (True, False, True)
    assert vt.Box(4, periodic=[True, True, False]).periodic == (True, True, False)


def test_a_fixed_axis_string_changes_the_cells():
    """'ppf' is the box with walls at z = 0 and z = 4: the same cells as (True, True, False),
    other cells than 'ppp' (two particles near the z faces see each other through them only
    when z is periodic), and the volumes tile the box either way."""
    x = np.array([[1.0, 1.0, 0.3], [1.0, 1.0, 3.7], [3.0, 3.0, 2.0], [3.0, 1.0, 1.0]])
    ppf = vt.ParticleCells(x, 0.1, box=vt.Box(4.0, periodic="ppf"), radical=False)
    tup = vt.ParticleCells(x, 0.1, box=vt.Box(4.0, periodic=(True, True, False)), radical=False)
    ppp = vt.ParticleCells(x, 0.1, box=vt.Box(4.0, periodic="ppp"), radical=False)
    np.testing.assert_array_equal(ppf.volumes, tup.volumes)
    assert not np.allclose(ppf.volumes, ppp.volumes)
    for c in (ppf, ppp):
        assert abs(c.volumes.sum() - 64.0) <= 1e-12 * 64
