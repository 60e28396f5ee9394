"""The file readers (vorotrack.dump, vorotrack.io) on broken, damaged and random files: only
ValueError/OSError subclasses naming the file (and the line where one is at fault), never
another exception, never a hang, never a silent misread.  A damaged file that still
parses must parse to what it says.

"What it says" is read here independently of the readers, with plain string operations
and Python's float() (dumps: the values on the last frame's atom lines, its count, column
names and box lines; tables: the lines that are rows of numbers), or with numpy's own
np.load for .npy files.  Hang guards are generous alarms (seconds against milliseconds),
not timings.
"""
from __future__ import annotations

import contextlib
import signal

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vorotrack.cli import main
from vorotrack.dump import FileFormatError, read_lammps_dump, read_particles
from vorotrack.io import read_cells

HANG_GUARD_S = 20  # a read of these small files takes milliseconds


@contextlib.contextmanager
def hang_guard(seconds=HANG_GUARD_S):
    def _hang(signum, frame):
        raise AssertionError(f"a reader ran for more than {seconds} s: a hang")

    old = signal.signal(signal.SIGALRM, _hang)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _read_or_error(reader, path, **kw):
    """reader(path) -> its result, or None after checking that the error is one of ours."""
    try:
        with hang_guard():
            return reader(path, **kw)
    except (ValueError, OSError) as exc:
        assert str(path) in str(exc), f"{type(exc).__name__} does not name the file: {exc}"
        assert "\n" not in str(exc), f"not a one-line message: {exc!r}"
        return None


# ------------------------------------------------------------------ a valid dump, written here

POS = np.array([[0.5, 0.5, 0.5], [1.25, 0.75, 1.5], [1.75, 1.5, 0.25], [0.25, 1.75, 1.0]])
RAD = np.array([0.1, 0.2, 0.15, 0.05])


def _frame(step, pos, rad, ids=(3, 1, 4, 2), flags="pp pp ff", box="0 2\n0 2\n0 2"):
    atoms = "\n".join(f"{i} {x} {y} {z} {r}" for i, (x, y, z), r in zip(ids, pos.tolist(), rad.tolist()))
    return (f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{len(pos)}\nITEM: BOX BOUNDS {flags}\n{box}\n"
            f"ITEM: ATOMS id x y z radius\n{atoms}\n")


GOOD_DUMP = _frame(0, POS, RAD) + _frame(100, POS + 0.125, RAD * 2)


def _write(tmp_path, text, name="f.dump"):
    p = tmp_path / name
    p.write_bytes(text.encode() if isinstance(text, str) else text)
    return p


def test_the_valid_dump_reads_as_written(tmp_path):
    p = _write(tmp_path, GOOD_DUMP)
    order = np.argsort([3, 1, 4, 2])
    last, first = read_lammps_dump(p), read_lammps_dump(p, frame=0)
    assert last.timestep == 100 and first.timestep == 0
    np.testing.assert_array_equal(last.positions, (POS + 0.125)[order])
    np.testing.assert_array_equal(last.radii, (RAD * 2)[order])
    np.testing.assert_array_equal(first.ids, [1, 2, 3, 4])
    assert last.box.periodic == (True, True, False) and last.box.lengths.tolist() == [2.0, 2.0, 2.0]


# ------------------------------------------------------------------ the classes of broken dumps

NEG = "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n-5\nITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 1\nITEM: ATOMS id x y z\n"
F = _frame(0, POS, RAD)
BROKEN = {
    "negative count": (NEG, 4, "NUMBER OF ATOMS"),
    "only TIMESTEP": ("ITEM: TIMESTEP\n", 1, "no value"),
    "TIMESTEP without ATOMS": ("ITEM: TIMESTEP\n5\n", 1, "without 'ITEM: ATOMS'"),
    "count not a number": (F.replace("ATOMS\n4\n", "ATOMS\nfour\n"), 4, "whole number"),
    "count fractional": (F.replace("ATOMS\n4\n", "ATOMS\n4.0\n"), 4, "whole number"),
    "count with underscore": (F.replace("ATOMS\n4\n", "ATOMS\n0_4\n"), 4, "whole number"),
    "count too large": (F.replace("ATOMS\n4\n", "ATOMS\n5\n"), 9, "ends after 4 of the 5"),
    "count too small": (F.replace("ATOMS\n4\n", "ATOMS\n3\n"), 13, "expected an 'ITEM:' line"),
    "huge count": (F.replace("ATOMS\n4\n", "ATOMS\n99999999999999999999\n"), 9, "ends after"),
    "truncated atom line": (F[:F.rindex(" ")], 13, "fields"),
    "extra field": (F.replace("0.15\n", "0.15 7\n"), 12, "6 fields"),
    "missing field": (F.replace(" 0.15\n", "\n"), 12, "4 fields"),
    "every line a field short": (F.replace("id x y z radius", "id x y z radius type"), 10, "5 fields .* 6 columns"),
    "NaN position": (F.replace("1.75", "nan", 1), 12, "not a number"),
    "inf radius": (F.replace("0.05", "inf"), 13, "not a number"),
    "overflowing number": (F.replace("1.75", "1e999", 1), 12, "not a finite number"),
    "underscore in a number": (F.replace("1.75", "1_75", 1), 12, "not a number"),
    "non-ASCII digit": (F.replace("1.75", "1.\u0667", 1), 12, "not a number"),
    "hex number": (F.replace("1.75", "0x1", 1), 12, "not a number"),
    "negative radius": (F.replace("0.05", "-0.05"), 13, "negative radius"),
    "repeated id": (F.replace("\n4 1.75", "\n3 1.75"), 12, "appears twice"),
    "fractional id": (F.replace("\n4 1.75", "\n4.5 1.75"), 12, "not an integer"),
    "missing position column": (F.replace("id x y z radius", "id x y q radius"), 9, "no position columns"),
    "repeated column": (F.replace("id x y z radius", "id x y z x"), 9, "named twice"),
    "no columns": (F.replace("ITEM: ATOMS id x y z radius", "ITEM: ATOMS"), 9, "names no columns"),
    "tilt numbers on an orthogonal box": (F.replace("0 2\n0 2\n0 2", "0 2 0.1\n0 2 0\n0 2 0"), 6, "need 2 numbers"),
    "ragged box lines": (F.replace("0 2\n0 2\n0 2", "0 2 0.1\n0 2\n0 2"), 7, "fields"),
    "tilt box without tilts": (F.replace("BOX BOUNDS pp pp ff", "BOX BOUNDS xy xz yz pp pp ff"), 6, "need 3 numbers"),
    "box lo above hi": (F.replace("0 2\n0 2\n0 2", "0 2\n2 0\n0 2"), 5, "box lengths"),
    "NaN box": (F.replace("0 2\n0 2\n0 2", "0 2\nnan 2\n0 2"), 7, "not a number"),
    "box cut short": ("ITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp pp\n0 1\n", 3, "ends inside BOX BOUNDS"),
    "bad flag": (F.replace("pp pp ff", "pp pf ff"), 5, "boundary flag"),
    "two flags": (F.replace("pp pp ff", "pp pp"), 5, "3 boundary flags"),
    "general triclinic": (F.replace("BOX BOUNDS pp pp ff", "BOX BOUNDS abc origin pp pp ff"), 5, "general triclinic"),
    "unknown item": (F.replace("ITEM: TIMESTEP", "ITEM: TIMESTAMP"), 1, "unknown item"),
    "repeated item": (F.replace("ITEM: BOX", "ITEM: NUMBER OF ATOMS\n4\nITEM: BOX"), 5, "second"),
    "ATOMS before the count": (F.replace("ITEM: NUMBER OF ATOMS\n4\n", ""), 7, "without 'ITEM: NUMBER OF ATOMS'"),
    "ATOMS before the box": ("ITEM: NUMBER OF ATOMS\n0\nITEM: ATOMS id x y z\n", 3, "without 'ITEM: BOX BOUNDS'"),
    "TIME not a number": ("ITEM: TIME\nsoon\n" + F, 2, "TIME"),
    "UNITS without value": ("ITEM: UNITS\n" + F, 1, "no value"),
    "text between items": ("ITEM: UNITS\nlj\nhello\n" + F, 3, "expected an 'ITEM:' line"),
    "second frame cut": (F + F[:F.index("ITEM: ATOMS")], 14, "without 'ITEM: ATOMS'"),
    "form feed inside a number": (F.replace("1.75", "1.\x0c75", 1), 12, "6 fields"),  # not a line break
}


@pytest.mark.parametrize("name", list(BROKEN))
def test_broken_dump_names_file_and_line(tmp_path, name):
    text, line, match = BROKEN[name]
    p = _write(tmp_path, text)
    for reader in (read_lammps_dump, read_particles):
        with hang_guard(), pytest.raises(FileFormatError, match=match) as info:
            reader(p)
        err = info.value
        assert isinstance(err, ValueError) and err.path == str(p) and err.line == line, (err.line, str(err))
        assert str(err).startswith(f"{p}, line {line}: ") and "\n" not in str(err)


def test_the_cli_ends_with_one_line_naming_the_file(tmp_path, capsys):
    """The original hang: 'vorotrack voronoi neg.dump' looped forever."""
    p = _write(tmp_path, NEG, "neg.dump")
    with hang_guard():
        assert main(["voronoi", str(p), "--no-plot", "--radius", "0.1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and f"{p}, line 4" in err


@pytest.mark.parametrize("data, match", [(b"\x00\x01binary", "not a text file"), (b"ITEM: \xff\xfe", "UTF-8")])
def test_binary_files_are_named(tmp_path, data, match):
    p = _write(tmp_path, data)
    for reader in (read_particles, read_cells):
        with pytest.raises(FileFormatError, match=match):
            reader(p)


def test_missing_file_and_directory(tmp_path):
    for reader in (read_particles, read_lammps_dump, read_cells):
        for path in (tmp_path / "nothing.csv", tmp_path, tmp_path / "nothing.npy"):
            with pytest.raises((ValueError, OSError)) as info:
                reader(path)
            assert str(path) in str(info.value)


def test_bad_frame_argument(tmp_path):
    p = _write(tmp_path, GOOD_DUMP)
    for frame in (2, -3):
        with pytest.raises(ValueError, match="frame .* out of range"):
            read_lammps_dump(p, frame=frame)
    for frame in (1.0, "0", None, True):
        with pytest.raises(TypeError, match="frame"):
            read_particles(p, frame=frame)
    assert read_particles(p, frame=np.int64(-2)).timestep == 0


# ------------------------------------------------------------------ tables

CSV_BROKEN = {
    "empty field": ("x,y,z,radius\n1,,2,3\n", 2, "empty"),
    "NaN": ("x y z\n1 2 nan\n", 2, "not a number"),
    "inf": ("x y z\n1 2 -inf\n", 2, "not a number"),
    "width changes": ("1 2 3\n1 2 3 4\n", 2, "4 fields"),
    "damaged first row": ("0 0 1_0\n1 1 1\n", 1, "not a number"),
    "repeated id": ("id x y z r\n1 0 0 0 1\n1 1 1 1 1\n", 3, "appears twice"),
    "negative radius": ("x y z r\n0 0 0 1\n1 1 1 -1\n", 3, "negative r"),
    "repeated column": ("x y z x\n0 0 0 1\n", None, "named twice"),
    "no rows": ("# x y z\n\n", None, "no particles"),
    "header and data disagree": ("x y z radius\n0 0 0\n", None, "column names"),
    "six columns": ("1 2 3 4 5 6\n", None, "6 columns without a header"),
}


@pytest.mark.parametrize("name", list(CSV_BROKEN))
def test_broken_particle_tables(tmp_path, name):
    text, line, match = CSV_BROKEN[name]
    p = _write(tmp_path, text, "t.csv")
    with pytest.raises(FileFormatError, match=match) as info:
        read_particles(p)
    assert info.value.line == line and str(p) in str(info.value)


CELLS_BROKEN = {
    "NaN f": ("cell x y z f\n0 1 0 0 nan\n", 2, "not a number"),
    "fractional cell id": ("cell x y z f\n0.5 1 0 0 1\n", 2, "integers"),
    "huge cell id": ("cell x y z f\n1e300 1 0 0 1\n", 2, "integers"),
    "ambiguous width": ("1 0 0 1\n", None, "ambiguous"),
    "width changes": ("1 0 0\n0 1 0 1\n", 2, "4 fields"),
    "repeated header column": ("# x y z x\n1 0 0 1\n", 1, "each once"),
    "not numbers": ("1 0 zero\n", 1, "not a number"),
    "empty comma field": ("1,0,,\n", 1, "empty"),
}


@pytest.mark.parametrize("name", list(CELLS_BROKEN))
def test_broken_cell_files(tmp_path, name):
    text, line, match = CELLS_BROKEN[name]
    p = _write(tmp_path, text, "c.txt")
    with pytest.raises(FileFormatError, match=match) as info:
        read_cells(p)
    assert info.value.line == line and str(p) in str(info.value)


def test_bad_columns_option_is_named(tmp_path):
    p = _write(tmp_path, "1 0 0\n0 1 0\n", "c.txt")
    for columns in ("x y q", "x x y z", 5):
        with pytest.raises(ValueError, match="columns"):
            read_cells(p, columns=columns)


def _npy(tmp_path, arr, name="a.npy"):
    p = tmp_path / name
    np.save(p, arr)
    return p


@pytest.mark.parametrize("make, match", [
    (lambda: np.ones((4, 3)) + 1j, "only real numbers"),
    (lambda: np.ones((4, 3), dtype=bool), "only real numbers"),
    (lambda: np.array([["1", "2", "3"]]), "only real numbers"),
    (lambda: np.zeros(4, dtype=[("x", float), ("y", complex), ("z", float)]), "field 'y'"),
    (lambda: np.zeros(4, dtype=[("x", float), ("y", float), ("z", float, (2,))]), "field 'z'"),
    (lambda: np.array([[0, 0, np.nan]]), "not a finite number"),
    (lambda: np.ones(3), "2-D"),
])
def test_bad_npy_arrays(tmp_path, make, match):
    p = _npy(tmp_path, make())
    for reader in (read_particles, read_cells):
        with pytest.raises(FileFormatError, match=match):
            reader(p)


def test_npy_header_that_promises_more_than_the_file_holds(tmp_path):
    """A damaged shape in the header must not make numpy allocate for it (nor hang)."""
    p = _npy(tmp_path, np.ones((5, 3)))
    raw = p.read_bytes()
    for fake in (b"(5000000000000, 3)", b"(6, 3)", b"(4, 3)", b"(-5, 3)"):
        q = tmp_path / "damaged.npy"
        q.write_bytes(raw.replace(b"(5, 3)", fake.ljust(len(b"(5, 3)")) if len(fake) <= 6 else fake))
        for reader in (read_particles, read_cells):
            with hang_guard(), pytest.raises(FileFormatError):
                reader(q)
    q.write_bytes(raw[:-8])  # the last value cut off
    with pytest.raises(FileFormatError, match="truncated"):
        read_particles(q)
    q.write_bytes(raw[:20])
    with pytest.raises(FileFormatError, match=".npy"):
        read_cells(q)


# ------------------------------------------------------------------ what a file says (independent reading)

def _floats(line):
    return tuple(float(t) for t in line.replace(",", " ").split())


def _check_dump_says(text, snap):
    """The snapshot is the last frame as its lines say: count, columns, values, box, timestep."""
    lines = [" ".join(ln.split()) for ln in text.split("\n")]  # "ITEM:  ATOMS" is "ITEM: ATOMS"
    a = max(i for i, ln in enumerate(lines) if ln.strip().startswith("ITEM: ATOMS"))
    names = lines[a].split()[2:]
    head = [i for i in range(a) if lines[i].strip().startswith("ITEM:")]
    count = max(i for i in head if lines[i].split()[1:] == ["NUMBER", "OF", "ATOMS"])
    n = int(lines[count + 1])
    assert len(snap.ids) == n and list(snap.columns) == names
    rows = sorted(_floats(ln) for ln in lines[a + 1:a + 1 + n])
    got = sorted(tuple(float(snap.columns[c][i]) for c in names) for i in range(n))
    assert got == rows
    if all(c in names for c in "xyz"):
        np.testing.assert_array_equal(snap.positions, np.column_stack([snap.columns[c] for c in "xyz"]))
    if "radius" in names:
        np.testing.assert_array_equal(snap.radii, snap.columns["radius"])
    box_line = max(i for i in head if lines[i].split()[1:3] == ["BOX", "BOUNDS"])
    flags = lines[box_line].split()[3:]
    bounds = [_floats(lines[box_line + 1 + k]) for k in range(3)]
    if len(bounds[0]) == 2:  # orthogonal: lo and hi as written
        np.testing.assert_array_equal(snap.box.lo, [b[0] for b in bounds])
        np.testing.assert_array_equal(snap.box.hi, [b[1] for b in bounds])
    if len(flags) == 3:
        assert snap.box.periodic == tuple(f == "pp" for f in flags)
    steps = [i for i in head if lines[i].strip() == "ITEM: TIMESTEP"]
    if steps and steps[-1] > (max([i for i in range(a) if lines[i].strip().startswith("ITEM: ATOMS")] or [-1])):
        assert snap.timestep == int(lines[steps[-1] + 1])


def _number_lines(text):
    """The lines of a table that are rows of numbers (not blank, comments or a header)."""
    out = []
    for ln in text.split("\n"):
        s = ln.strip()
        if not s or s.startswith("#"):
            continue
        try:
            out.append(_floats(s))
        except ValueError:
            pass
    return out


def _check_table_says(text, snap):
    names = list(snap.columns)
    got = sorted(tuple(float(snap.columns[c][i]) for c in names) for i in range(len(snap.ids)))
    assert got == sorted(_number_lines(text))


def _check_cells_say(text, cells):
    rows = _number_lines(text)
    assert len(cells.R) == len(rows) == cells.offsets[-1]
    # every (x, y, z) read is on some line, as many times as it is there
    want = sorted(tuple(r[-4:-1]) if cells.f is not None else tuple(r[-3:]) for r in rows)
    assert sorted(map(tuple, cells.R.tolist())) == want


# ------------------------------------------------------------------ truncation, every prefix

def test_every_line_prefix_of_a_dump(tmp_path):
    lines = GOOD_DUMP.split("\n")
    frame_ends = {len(F.split("\n")) - 1, len(lines) - 1}  # complete frames end before these
    for k in range(len(lines) + 1):
        text = "\n".join(lines[:k])
        snap = _read_or_error(read_particles, _write(tmp_path, text))
        if snap is not None:
            assert k in frame_ends or k - 1 in frame_ends, f"a cut at line {k} read as a frame"
            _check_dump_says(text, snap)


def test_every_byte_prefix_of_a_dump(tmp_path):
    for k in range(0, len(GOOD_DUMP) + 1):
        text = GOOD_DUMP[:k]
        snap = _read_or_error(read_particles, _write(tmp_path, text))
        if snap is not None:
            _check_dump_says(text, snap)  # a cut inside the last number is that shorter number


# ------------------------------------------------------------------ fuzzing

GOOD_CSV = "# id x y z radius\n" + "".join(f"{i},{x},{y},{z},{r}\n" for i, (x, y, z), r
                                          in zip(range(1, 5), POS.tolist(), RAD.tolist()))
GOOD_CELLS = "# cell x y z\n" + "".join(f"{c} {s * 0.5} {t * 0.5} {u * 0.5}\n" for c in (7, 8)
                                        for s, t, u in ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0),
                                                        (0, 0, 1), (0, 0, -1)))
ALPHABET = "0123456789.-+eE ,\t\n#xnaif_\r\x0c\x00\u00e9\u0661"


def _mutate(text, edits):
    for kind, pos, arg in edits:
        if not text:
            break
        pos %= len(text)
        if kind == "replace":
            text = text[:pos] + ALPHABET[arg % len(ALPHABET)] + text[pos + 1:]
        elif kind == "insert":
            text = text[:pos] + ALPHABET[arg % len(ALPHABET)] + text[pos:]
        elif kind == "delete":
            text = text[:pos] + text[pos + 1 + arg % 12:]
        else:  # move a line
            lines = text.split("\n")
            i, j = pos % len(lines), arg % len(lines)
            lines.insert(j, lines.pop(i)) if kind == "move" else lines.insert(j, lines[i])
            text = "\n".join(lines)
    return text


_edits = st.lists(st.tuples(st.sampled_from(["replace", "insert", "delete", "move", "copy"]),
                            st.integers(0, 10**5), st.integers(0, 10**5)), min_size=1, max_size=4)


@settings(max_examples=200)
@given(edits=_edits)
def test_mutated_dumps(tmp_path_factory, edits):
    text = _mutate(GOOD_DUMP, edits)
    path = _write(tmp_path_factory.mktemp("d"), text.encode("utf-8", "surrogatepass"))
    snap = _read_or_error(read_particles, path)
    if snap is not None:
        _check_dump_says(text, snap)


@settings(max_examples=150)
@given(edits=_edits)
def test_mutated_tables(tmp_path_factory, edits):
    text = _mutate(GOOD_CSV, edits)
    path = _write(tmp_path_factory.mktemp("t"), text, "p.csv")
    snap = _read_or_error(read_particles, path)
    if snap is not None:
        _check_table_says(text, snap)


@settings(max_examples=150)
@given(edits=_edits)
def test_mutated_cell_files(tmp_path_factory, edits):
    text = _mutate(GOOD_CELLS, edits)
    path = _write(tmp_path_factory.mktemp("c"), text, "c.txt")
    cells = _read_or_error(read_cells, path)
    if cells is not None:
        _check_cells_say(text, cells)


@settings(max_examples=150)
@given(data=st.binary(max_size=400), suffix=st.sampled_from([".dump", ".csv", ".txt", ".npy", ""]),
       prefix=st.sampled_from([b"", b"ITEM: ", b"\x93NUMPY\x01\x00", b"# x y z\n"]))
def test_random_bytes(tmp_path_factory, data, suffix, prefix):
    path = tmp_path_factory.mktemp("r") / f"random{suffix}"
    path.write_bytes(prefix + data)
    _read_or_error(read_particles, path)
    _read_or_error(read_cells, path)


@settings(max_examples=150)
@given(pos=st.integers(0, 10**4), byte=st.integers(0, 255), cut=st.one_of(st.none(), st.integers(0, 300)))
def test_mutated_npy(tmp_path_factory, pos, byte, cut):
    """A damaged .npy file reads as numpy itself reads it, or is refused."""
    d = tmp_path_factory.mktemp("n")
    src = _npy(d, np.column_stack([POS, RAD]), "good.npy")
    raw = bytearray(src.read_bytes())
    raw[pos % len(raw)] = byte
    raw = bytes(raw if cut is None else raw[:cut])
    path = d / "damaged.npy"
    path.write_bytes(raw)
    snap = _read_or_error(read_particles, path)
    cells = _read_or_error(read_cells, path)
    if snap is None and cells is None:
        return
    with hang_guard():
        arr = np.load(path, allow_pickle=False)  # numpy's own reading of what the file says
    if snap is not None:
        np.testing.assert_array_equal(snap.positions, np.asarray(arr, float)[:, :3])
    if cells is not None:
        np.testing.assert_array_equal(cells.R, np.asarray(arr, float)[:, :3])


def test_damage_that_still_says_something_valid_is_read_as_it_says(tmp_path):
    """The fuzz tests accept errors; here damage that leaves a valid file must be read, and
    read as the damaged text says (so the readers do not simply refuse everything)."""
    edits = {
        "a digit changed": GOOD_DUMP.replace("1.875", "1.375"),
        "spaces doubled": GOOD_DUMP.replace(" ", "  "),
        "CRLF line ends": GOOD_DUMP.replace("\n", "\r\n"),
        "blank lines between items": GOOD_DUMP.replace("ITEM:", "\nITEM:"),
        "an exponent": GOOD_DUMP.replace(" 0.375 ", " 3.75e-1 "),
        "the second frame cut off": GOOD_DUMP[:len(F)],
        "units added": "ITEM: UNITS\nlj\n" + GOOD_DUMP,
    }
    for name, text in edits.items():
        snap = _read_or_error(read_particles, _write(tmp_path, text))
        assert snap is not None, name
        _check_dump_says(text, snap)
    snap = read_particles(_write(tmp_path, edits["a digit changed"]))
    assert 1.375 in snap.positions and 1.875 not in snap.positions
    table = _read_or_error(read_particles, _write(tmp_path, GOOD_CSV.replace("0.15", "0.25"), "p.csv"))
    assert table is not None and 0.25 in table.radii
    cells = _read_or_error(read_cells, _write(tmp_path, GOOD_CELLS.replace("-0.5", "-0.75", 1), "c.txt"))
    assert cells is not None and -0.75 in cells.R
