"""Every bad argument of fix voronoi/track ends with a clear error->all message."""
from __future__ import annotations

import pytest

from _lmp import run_lmp

BASE = """
units lj
atom_style ${style}
boundary p p p
region box block 0 5 0 5 0 5
create_box 1 box
create_atoms 1 random 100 5511 NULL overlap 0.7 maxtry 2000
${setd}
pair_style zero 1.0
pair_coeff * *
comm_modify cutoff ${comm}
${extra}
fix vt all voronoi/track ${args}
run 0
"""
SPHERE = {"style": "sphere", "setd": "set type 1 diameter 1.0", "comm": "3.2", "extra": ""}

CASES = {
    "unknown keyword": ({"args": "epsilon 1e-3 bogus 7"},
                        "Unknown fix voronoi/track keyword: bogus"),
    "epsilon zero": ({"args": "epsilon 0"}, "Fix voronoi/track epsilon must be > 0, got 0"),
    "epsilon negative": ({"args": "epsilon -1e-3"},
                         "Fix voronoi/track epsilon must be > 0, got -1e-3"),
    "epsilon missing value": ({"args": "epsilon"},
                              "Fix voronoi/track keyword epsilon needs 1 value(s)"),
    "missing region": ({"args": "wall region nowhere"},
                       "Region nowhere for fix voronoi/track wall does not exist"),
    "missing wall fix": ({"args": "wall fix nowhere"},
                         "Fix nowhere for fix voronoi/track wall does not exist"),
    "wall fix of another style": ({"args": "wall fix other", "extra": "fix other all nve"},
                                  "must be a fix wall/gran or wall/gran/region"),
    "bad mode": ({"args": "mode fast"}, "Fix voronoi/track mode must be approx or exact, got fast"),
    "bad neighbors": ({"args": "neighbors all"},
                      "Fix voronoi/track neighbors must be contact or cutoff D, got all"),
    "cutoff not positive": ({"args": "neighbors cutoff -2"},
                            "Fix voronoi/track neighbors cutoff must be > 0, got -2"),
    "r0 not positive": ({"args": "r0 0"}, "Fix voronoi/track r0 must be > 0 or 'radius', got 0"),
    "bad unbounded": ({"args": "unbounded huge"},
                      "Fix voronoi/track unbounded must be zero, inf or nan, got huge"),
    "ghost cutoff too small": ({"args": "neighbors cutoff 3.0"},
                               "needs ghost atoms up to 3.6"),
    "atom style without radius": ({"style": "atomic", "setd": "", "args": "epsilon 1e-3"},
                                  "Fix voronoi/track requires atom attribute radius"),
    "rule bogus": ({"args": "rule bogus"},
                   "Fix voronoi/track rule must be paper or tolerance TOL, got bogus"),
    "rule missing value": ({"args": "rule"}, "Fix voronoi/track keyword rule needs 1 value(s)"),
    "rule tolerance missing TOL": ({"args": "rule tolerance"},
                                   "Fix voronoi/track rule tolerance needs a value TOL"),
    "rule tolerance zero": ({"args": "rule tolerance 0"},
                            "Fix voronoi/track rule tolerance TOL must be > 0 and < 1, got 0"),
    "rule tolerance negative": ({"args": "rule tolerance -1e-5"},
                                "Fix voronoi/track rule tolerance TOL must be > 0 and < 1, got -1e-5"),
    "rule tolerance one": ({"args": "rule tolerance 1"},
                           "Fix voronoi/track rule tolerance TOL must be > 0 and < 1, got 1"),
    "rule tolerance above one": ({"args": "rule tolerance 2.5"},
                                 "Fix voronoi/track rule tolerance TOL must be > 0 and < 1, got 2.5"),
    "rule tolerance not a number": ({"args": "rule tolerance small"}, "small"),
    "epsilon with rule tolerance": ({"args": "epsilon 1e-3 rule tolerance 1e-5"},
                                    "Fix voronoi/track: epsilon 0.001 cannot be given with rule "
                                    "tolerance 1e-05"),
    "rule tolerance with epsilon after it": ({"args": "rule tolerance 1e-5 epsilon 1e-2"},
                                             "cannot be given with rule tolerance"),
    "check negative": ({"args": "check -5"},
                       "Fix voronoi/track check must be >= 0 (steps between checks, 0: off), got -5"),
    "check not an integer": ({"args": "check 2.5"}, "2.5"),
    "check missing value": ({"args": "check"}, "Fix voronoi/track keyword check needs 1 value(s)"),
    "records file cannot be opened": ({"args": "records no/such/dir/records.txt"},
                                      "Fix voronoi/track cannot open records file "
                                      "no/such/dir/records.txt"),
    "run_style respa": ({"args": "epsilon 1e-3", "extra": "run_style respa 2 2"},
                        "Fix voronoi/track does not support run_style respa"),
    "cell_rows missing value": ({"args": "cell_rows"},
                                "Fix voronoi/track keyword cell_rows needs 1 value(s)"),
    "cell_rows file cannot be opened": ({"args": "cell_rows no/such/dir/rows.txt"},
                                        "Fix voronoi/track cannot open cell_rows file "
                                        "no/such/dir/rows.txt"),
    "pressure missing values": ({"args": "pressure 10.0"},
                                "Fix voronoi/track keyword pressure needs 2 values: K phi_c"),
    "pressure K zero": ({"args": "pressure 0 0.5"},
                        "Fix voronoi/track pressure K must be finite and > 0, got 0"),
    "pressure K negative": ({"args": "pressure -2 0.5"},
                            "Fix voronoi/track pressure K must be finite and > 0, got -2"),
    "pressure K not a number": ({"args": "pressure stiff 0.5"}, "stiff"),
    "pressure phi_c zero": ({"args": "pressure 10 0"},
                            "Fix voronoi/track pressure phi_c must be > 0 and <= 1 (a critical "
                            "solid fraction), got 0"),
    "pressure phi_c above one": ({"args": "pressure 10 1.5"},
                                 "Fix voronoi/track pressure phi_c must be > 0 and <= 1"),
    "pressure phi_c not a number": ({"args": "pressure 10 dense"}, "dense"),
    "pressure with newton on and no atom map": (
        {"args": "pressure 10 0.5"},
        "Fix voronoi/track pressure with newton pair on needs an atom map"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_argument_is_a_clear_error(lammps_plugin, tmp_path, case):
    variables, message = CASES[case]
    v = dict(SPHERE)
    v.update(variables)
    res = run_lmp(BASE, tmp_path, variables=v, check=False)
    assert res.returncode != 0
    err = res.error_message()
    assert err is not None, res.output[-2000:]
    assert message in err, err


# One sphere of diameter 5 among 600 of diameter 1 (about 200 of them overlap it; the pair
# cutoff makes the neighbour list reach them): in contact mode its cell has a row per
# contact, more than the core's 128.  (In cutoff mode
# only planes that cut are rows, and a cell has far fewer faces than that.)
CROWD = """
units lj
atom_style sphere
boundary p p p
region box block 0 7 0 7 0 7
create_box 1 box
create_atoms 1 random 600 5511 NULL overlap 0.5 maxtry 2000
create_atoms 1 single 3.5 3.5 3.5
set type 1 diameter 1.0
set atom 601 diameter 5.0
pair_style zero 3.5
pair_coeff * *
comm_modify cutoff 4.0
fix vt all voronoi/track neighbors contact
run 0
"""


@pytest.mark.parametrize("np_", [1, 2])
def test_capacity_error_is_clear_and_collective(lammps_plugin, tmp_path, np_):
    # error->all after a collective check: every rank stops, no hang, one clear message
    res = run_lmp(CROWD, tmp_path, np_=np_, check=False, timeout=120)
    assert res.returncode != 0
    err = res.error_message() or ""
    assert "1 cell(s) have more than 128 rows, the capacity of the vorotrack core" in err, err
    assert "more contacts and wall contacts than that" in err, err


WALLS = """
units lj
atom_style sphere
boundary p p f
region box block 0 5 0 5 0 5
create_box 1 box
create_atoms 1 random 60 5511 NULL overlap 0.9 maxtry 2000
set type 1 diameter 1.0
pair_style granular
pair_coeff * * hooke 100.0 0.5 tangential linear_nohistory 1.0 0.5
${walls}
fix vt all voronoi/track ${args}
run 0
"""
WALL_CASES = {
    "wall fix without contacts": (
        "fix floor all wall/gran granular hooke 100.0 0.5 tangential linear_nohistory 1.0 0.5 "
        "zplane 0.0 NULL", "wall floor",
        "Fix floor for fix voronoi/track wall must be given the 'contacts' keyword"),
    "wall fix defined after the fix": (
        "", "wall floor",
        "Fix floor for fix voronoi/track wall does not exist (define it before fix vt)"),
}


@pytest.mark.parametrize("case", sorted(WALL_CASES))
def test_bad_wall_fix_is_a_clear_error(lammps_plugin, tmp_path, case):
    walls, args, message = WALL_CASES[case]
    res = run_lmp(WALLS, tmp_path, variables={"walls": walls, "args": args.replace("wall ", "wall fix ")},
                  check=False)
    assert res.returncode != 0
    err = res.error_message()
    assert err is not None and message in err, err or res.output[-2000:]
