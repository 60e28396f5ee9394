"""What the file readers (``vorotrack.dump``, ``vorotrack.io``) share: an error that names
the file and line, strict text decoding, strict numeric fields and a checked ``.npy`` loader.

A reader either returns what the file says or raises :class:`FileFormatError` (a
``ValueError``) or an ``OSError`` (missing, unreadable, a directory), both naming the file.
Numbers are read strictly: plain decimal notation only (digits, ``.``, ``e``/``E``, signs),
finite.  Python's and numpy's own conversions would also take ``1_000``, non-ASCII digits,
``nan`` and ``inf``; a file holding those is more likely damaged than meant.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

#: Characters a numeric field may hold (anything else makes it non-numeric).
NUMBER_CHARS = frozenset("0123456789.eE+-")
_NOT_A_NUMBER_CHAR = re.compile(r"[^0-9.eE+\-]")
_NOT_IN_NUMBER_LINES = re.compile(r"[^0-9.eE+\- \t\r\n]")
#: Integers up to this magnitude are exact in a float64 (ids read as numbers).
MAX_EXACT_INTEGER = 2**53


class FileFormatError(ValueError):
    """A file that is not what its reader expects.

    ``str(error)`` is one line, ``"PATH, line N: what is wrong"`` (or ``"PATH: ..."`` when no
    single line is at fault); ``path``, ``line`` (1-based or None) and ``reason`` hold the
    parts.
    """

    def __init__(self, path, reason: str, line: int | None = None):
        self.path, self.line, self.reason = str(path), line, reason
        where = self.path if line is None else f"{self.path}, line {line}"
        super().__init__(f"{where}: {reason}")


def _existing_file(path) -> Path:
    p = Path(path)
    if not p.exists():
        raise FileFormatError(path, "no such file")
    if p.is_dir():
        raise FileFormatError(path, "is a directory, not a file")
    return p


def read_lines(path) -> list[str]:
    """The file's lines (split at '\\n' only, a trailing '\\r' dropped), UTF-8, or an error."""
    data = _existing_file(path).read_bytes()  # OSError naming the file when it cannot be read
    nul = data.find(b"\0")
    if nul >= 0:
        raise FileFormatError(path, f"not a text file (a NUL byte at offset {nul}; a binary file?)")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise FileFormatError(path, f"not a UTF-8 text file (byte {exc.start} cannot be decoded)") from None
    # str.splitlines() would also split at form feeds, \x1c..\x1e and U+2028, so line numbers
    # would stop matching what editors show.
    lines = text.split("\n")
    if lines[-1] == "":  # the newline that ends the last line starts no line
        lines.pop()
    if "\r" in text:
        lines = [line[:-1] if line.endswith("\r") else line for line in lines]
    return lines


def split_fields(line: str, path, lineno: int) -> list[str]:
    """The fields of a table line: comma-separated if it holds a comma, else whitespace-separated.
    An empty comma field (``1,,2``) is an error, not a separator to skip."""
    if "," not in line:
        return line.split()
    fields = [f.strip() for f in line.split(",")]
    if any(not f or len(f.split()) != 1 for f in fields):
        raise FileFormatError(path, f"an empty or space-separated field between commas in {line.strip()[:60]!r}",
                              lineno)
    return fields


def _is_number(token: str) -> bool:
    if not NUMBER_CHARS.issuperset(token):
        return False
    try:
        float(token)
    except ValueError:
        return False
    return True


def is_number_row(fields) -> bool:
    """Every field is a number in plain decimal notation (see the module doc)."""
    return bool(fields) and all(_is_number(f) for f in fields)


def is_name_row(fields) -> bool:
    """No field is a number: a line of column names (a row with one damaged number is not)."""
    return bool(fields) and not any(_is_number(f) for f in fields)


def number_lines(lines, first_lineno: int, width: int, path, what: str = "row") -> np.ndarray:
    """Lines of `width` whitespace-separated numbers (a dump's atom lines) as a finite float64
    table, like number_table but checked in a few passes over the text in C: a LAMMPS dump
    may have millions of lines.  Anything unusual goes through number_table, which names
    the first bad line."""
    n = len(lines)
    block = "\n".join(lines)
    if n and _NOT_IN_NUMBER_LINES.search(block) is None:
        text = np.frombuffer(block.encode("ascii"), dtype=np.uint8)
        space = (text == 32) | (text == 9) | (text == 13) | (text == 10)
        starts = np.flatnonzero(~space & np.concatenate([[True], space[:-1]]))
        fields = np.bincount(np.searchsorted(np.flatnonzero(text == 10), starts), minlength=n)
        if np.all(fields == width):
            try:
                table = np.array(list(map(float, block.split())), dtype=np.float64).reshape(n, width)
            except ValueError:
                pass
            else:
                if np.all(np.isfinite(table)):
                    return table
    return number_table([line.split() for line in lines], range(first_lineno, first_lineno + n), path, what,
                        width)


def number_table(rows, linenos, path, what: str = "row", width: int | None = None) -> np.ndarray:
    """rows (lists of fields, all of one length: `width`, default the first row's) as a
    finite float64 (len(rows), width) table.

    The first bad field is reported with its line (``linenos[i]`` for ``rows[i]``).
    """
    if width is None:
        width = len(rows[0]) if rows else 0
    for i, r in enumerate(rows):
        if len(r) != width:
            raise FileFormatError(path, f"{len(r)} fields in this {what}, expected {width}", linenos[i])
    flat = [f for r in rows for f in r]
    if _NOT_A_NUMBER_CHAR.search("".join(flat)):
        _raise_first_bad(rows, linenos, path)
    try:
        table = np.array(flat, dtype=np.float64).reshape(len(rows), width)
    except ValueError:
        _raise_first_bad(rows, linenos, path)
    bad = np.flatnonzero(~np.isfinite(table).all(axis=1))
    if bad.size:
        i = int(bad[0])
        j = int(np.flatnonzero(~np.isfinite(table[i]))[0])
        raise FileFormatError(path, f"field {j + 1} ({rows[i][j]!r}) is not a finite number", linenos[i])
    return table


def _raise_first_bad(rows, linenos, path):
    for i, r in enumerate(rows):
        for j, f in enumerate(r):
            if not _is_number(f):
                raise FileFormatError(path, f"field {j + 1} ({f[:40]!r}) is not a number", linenos[i])
    raise AssertionError("unreachable: a row failed to convert but every field is a number")


def integer_ids(values: np.ndarray, path, what: str, linenos=None) -> np.ndarray:
    """A float column that holds ids as int64: integral, exactly representable, unique."""
    lines = (lambda i: None) if linenos is None else (lambda i: linenos[i])
    bad = np.flatnonzero((values != np.round(values)) | (np.abs(values) > MAX_EXACT_INTEGER))
    if bad.size:
        i = int(bad[0])
        raise FileFormatError(path, f"{what} {values[i]!r} is not an integer (at most 2**53 in magnitude)",
                              lines(i))
    ids = values.astype(np.int64)
    order = np.argsort(ids, kind="stable")
    dup = np.flatnonzero(ids[order][1:] == ids[order][:-1])
    if dup.size:
        i = int(order[dup[0] + 1])
        raise FileFormatError(path, f"{what} {ids[i]} appears twice", lines(i))
    return ids


#: dtype kinds a numeric file column may have: signed, unsigned integers and floats.
_REAL_KINDS = "iuf"


def load_npy(path) -> np.ndarray:
    """A ``.npy`` file's array, after checking that its header is sound and that the file
    holds as many bytes as the header promises (so a damaged header cannot make numpy
    allocate without bound), and that every column is real (integer or float)."""
    with open(_existing_file(path), "rb") as fh:
        try:
            version = np.lib.format.read_magic(fh)
            shape, fortran, dtype = _read_npy_header(fh, version)
        except Exception as exc:  # numpy's header parser raises what its tokenizer raises, too
            raise FileFormatError(path, f"not a valid .npy file ({exc})") from None
        data_start = fh.tell()
        fh.seek(0, 2)
        size = fh.tell() - data_start
    kinds = [dtype[n] for n in dtype.names] if dtype.names else [dtype]
    for k, dt in enumerate(kinds):
        if dt.kind not in _REAL_KINDS or dt.shape != ():
            name = f"field {dtype.names[k]!r}" if dtype.names else "the array"
            raise FileFormatError(path, f"{name} has dtype {dt}; only real numbers (integer or float) are read")
    expected = int(np.prod(shape, dtype=object)) * dtype.itemsize
    if size != expected:
        raise FileFormatError(path, f".npy data is {size} bytes, the header's shape {shape} and dtype {dtype} "
                                    f"need {expected} (a truncated or damaged file)")
    try:
        return np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise FileFormatError(path, f"cannot read the .npy data ({exc})") from None


def _read_npy_header(fh, version):
    if version == (1, 0):
        return np.lib.format.read_array_header_1_0(fh)
    if version == (2, 0):
        return np.lib.format.read_array_header_2_0(fh)
    raise ValueError(f"unsupported .npy format version {version}")


def finite_columns(table: np.ndarray, names, path) -> None:
    """Every value of a float table read from a binary file is finite, or the error names the
    row and column."""
    bad = np.argwhere(~np.isfinite(table))
    if bad.size:
        i, j = (int(v) for v in bad[0])
        raise FileFormatError(path, f"row {i}, column {names[j]!r}: {table[i, j]} is not a finite number")


__all__ = ["FileFormatError", "read_lines", "split_fields", "is_number_row", "is_name_row", "number_lines",
           "number_table", "integer_ids", "load_npy", "finite_columns", "NUMBER_CHARS", "MAX_EXACT_INTEGER"]
