"""The Python package's names, codes and tolerances are the C++ core's: each table equals
the enum it names, parsed here from the header itself (not from the binding), and the box
faces Python uses are the core's walls, checked against the box's corners."""
from __future__ import annotations

import itertools
import re
from pathlib import Path

import numpy as np
import pytest

import vorotrack as vt
from vorotrack import _names, _tracker

INCLUDE = Path(__file__).resolve().parents[1] / "include" / "vorotrack"


def _without_comments(text: str) -> str:
    return re.sub(r"//[^\n]*", "", text)


def header_enum(header: str, name: str) -> dict:
    """name -> value of `enum class NAME : type { a = 0, b = 1, ... }` in include/vorotrack/HEADER."""
    text = _without_comments((INCLUDE / header).read_text())
    m = re.search(rf"enum class {name}\s*:\s*\w+\s*\{{(.*?)\}};", text, re.S)
    assert m, f"enum class {name} not found in {header}"
    out = {}
    for entry in (e.strip() for e in m.group(1).split(",")):
        if entry:
            key, _, value = (t.strip() for t in entry.partition("="))
            out[key] = int(value)
    return out


def test_status_names_are_the_status_enum():
    enum = header_enum("cell.hpp", "Status")
    assert vt.STATUS_NAMES == tuple(sorted(enum, key=enum.get))
    assert sorted(enum.values()) == list(range(len(enum)))
    # the names users and tests know
    assert vt.STATUS_NAMES[:3] == ("bounded", "unbounded", "empty")


def test_engines_are_the_engine_enum():
    enum = header_enum("engine.hpp", "Engine")
    # the C++ enumerator `automatic` is spelled "auto" by engine_name and in Python
    assert vt.ENGINES == {("auto" if k == "automatic" else k): v for k, v in enum.items()}
    assert vt.ENGINES == {"auto": 0, "lasserre": 1, "clip": 2, "fast": 3}


@pytest.mark.parametrize("table,header,enum", [
    (_tracker.MODES, "tracker.hpp", "TrackMode"),
    (_tracker.RULES, "tracker.hpp", "UpdateRule"),
    (_names.NEIGHBOR_MODES, "particle_cells.hpp", "NeighborMode"),
])
def test_option_codes_are_the_enums(table, header, enum):
    assert table == header_enum(header, enum)


def test_evaluations_are_the_evaluation_enum():
    enum = header_enum("tracker.hpp", "Evaluation")
    assert vt.EVALUATIONS == {v: k for k, v in enum.items()}
    assert vt.EVALUATIONS[-1] == "invalid" and vt.EVALUATIONS[0] == "approximate"


def test_particle_errors_are_the_particle_error_enum():
    enum = header_enum("domain.hpp", "ParticleError")
    assert _names.PARTICLE_ERRORS == tuple(sorted(enum, key=enum.get))
    assert _names.PARTICLE_ERRORS[0] == "none"


def test_box_face_ids_follow_box_face_id():
    # box_face_id(axis, upper) = -1 - 2 axis - upper (domain.hpp); the user's walls follow
    expect = {f"{'xyz'[a]}{'+' if up else '-'}": -1 - 2 * a - up for a in range(3) for up in (0, 1)}
    assert vt.BOX_FACE_IDS == expect
    assert _names.FIRST_WALL_ID == min(expect.values()) - 1 == -7


def _number(text: str) -> float:
    return float.fromhex(text) if text.lower().startswith(("0x", "-0x")) else float(text)


def test_tolerances_are_the_headers():
    """Every constant TOLERANCES holds is the value tolerance.hpp writes for it (literal
    definitions compared with the header's text; derived ones by their definition)."""
    text = _without_comments((INCLUDE / "tolerance.hpp").read_text())
    literal = dict(re.findall(r"constexpr (?:double|int) (\w+) = (-?(?:0x[0-9a-fA-Fp.+-]+|[0-9.e+-]+));", text))
    tol = _names.TOLERANCES
    assert "tolerance" in literal and "clip_snap_tolerance" in literal
    for name, value in literal.items():
        if name in tol:
            assert tol[name] == _number(value), name
    assert tol["face_area_tolerance"] == tol["chebyshev_phase1_residual"] == tol["tolerance"] == vt.TOLERANCE
    assert set(literal) - set(tol) <= {"chebyshev_steps_per_row", "chebyshev_steps_base"}


BOXES = [
    vt.Box([2.0, 3.0, 5.0], lo=(-1.0, 0.5, 2.0), periodic="ffp"),
    vt.Box([2.0, 3.0, 4.0], lo=(0.25, -1.0, 0.0), tilt=(0.7, -0.4, 1.1), periodic=False),
    vt.Box([1.0, 1.0, 1.0], periodic=True),
]


@pytest.mark.parametrize("box", BOXES, ids=["orthorhombic ffp", "triclinic fff", "periodic"])
def test_box_face_walls_hold_their_corners(box):
    """Each face wall has a unit outward normal; the box's four corners on that face lie on
    its plane, the other four inside (the corners from lo + H s, s in {0, 1}^3)."""
    planes, ids = box.face_walls()
    axes = [a for a in range(3) if not box.periodic[a]]
    assert sorted(ids) == sorted(vt.BOX_FACE_IDS[f"{'xyz'[a]}{side}"] for a in axes for side in "-+")
    corners = np.array([box.lo + box.matrix @ np.array(s, float) for s in itertools.product((0, 1), repeat=3)])
    s = np.array(list(itertools.product((0, 1), repeat=3)))
    scale = np.abs(corners).max() + 1.0
    for (nx, ny, nz, h), wid in zip(planes, ids):
        n = np.array([nx, ny, nz])
        assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-15)
        a, upper = divmod(-1 - int(wid), 2)
        on = s[:, a] == upper
        gap = h - corners @ n
        assert np.all(np.abs(gap[on]) <= 1e-14 * scale), (wid, gap)
        assert np.all(gap[~on] > 0.1), (wid, gap)
    every, every_ids = box.face_walls(every_axis=True)
    assert len(every) == 6 and sorted(every_ids) == sorted(vt.BOX_FACE_IDS.values())
