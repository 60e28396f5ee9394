"""No bare floating-point literal in the core headers that take their tolerances and
constants from tolerance.hpp: each such number there is named, with one line on why.

Allowed bare: the exact coefficients of closed-form formulas and of initial values.
0.0, 1.0 (zero and unit: sums, identities, unit vectors, signs), 0.5 and 2.0 (halves and
doubles: triangle areas, |x|^2 derivatives, Householder reflections), 3.0 (the pyramid
volume V = h A / 3, SPEC E5; sqrt 3 box corners) and 6.0 (first moments of triangles,
SPEC E25-E27)."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

INCLUDE = Path(__file__).resolve().parents[1] / "include" / "vorotrack"
HEADERS = ["cell.hpp", "lasserre.hpp", "chebyshev.hpp", "domain.hpp", "clip.hpp"]
ALLOWED = {0.0, 0.5, 1.0, 2.0, 3.0, 6.0}

# A C++ floating literal: digits with a point or an exponent, or a hex float (0x1p-480).
FLOAT = re.compile(r"(?<![\w.])(0[xX][0-9a-fA-F.]+[pP][-+]?\d+|(?:\d+\.\d*|\.\d+)(?:[eE][-+]?\d+)?|\d+[eE][-+]?\d+)"
                   r"[fFlL]?(?![\w.])")


def code_only(text: str) -> str:
    """The text without comments and string literals (which may quote numbers)."""
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    text = re.sub(r'"(?:\\.|[^"\\])*"', '""', text)
    return re.sub(r"//[^\n]*", "", text)


def bare_literals(text: str) -> list[tuple[int, str]]:
    """(line, literal) of every floating literal outside ALLOWED in the code of `text`."""
    out = []
    for number, line in enumerate(code_only(text).splitlines(), 1):
        for m in FLOAT.finditer(line):
            lit = m.group(1)
            value = float.fromhex(lit) if lit.lower().startswith("0x") else float(lit)
            if value not in ALLOWED:
                out.append((number, lit))
    return out


def test_the_scanner_finds_what_it_should():
    sample = ("if (std::fabs(dot) < 0.99) continue;  // 0.25 in a comment\n"
              "double a = 0.5 * b + 1e-12, c = 0x1p-480, d = 3.0 / 6.0;\n"
              'const char* s = "1.5"; int n = 128; double e = x2.5;\n'
              "/* 7.5 */ double f = .25f;\n")
    assert bare_literals(sample) == [(1, "0.99"), (2, "1e-12"), (2, "0x1p-480"), (4, ".25")]


@pytest.mark.parametrize("header", HEADERS)
def test_no_bare_float_literal(header):
    found = bare_literals((INCLUDE / header).read_text())
    assert not found, (f"{header}: bare floating literals {found} (line, literal): name each in "
                       "tolerance.hpp with one line on why")


def test_tolerance_header_defines_what_it_names():
    """tolerance.hpp itself is where the literals live: each is a named constexpr."""
    text = code_only((INCLUDE / "tolerance.hpp").read_text())
    for number, line in enumerate(text.splitlines(), 1):
        for m in FLOAT.finditer(line):
            value = float.fromhex(m.group(1)) if m.group(1).lower().startswith("0x") else float(m.group(1))
            assert value in ALLOWED or re.search(r"constexpr (double|int) \w+ = ", line), (number, line)
