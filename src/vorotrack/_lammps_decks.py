"""LAMMPS deck pieces shared by the fix voronoi/track tests (tests/lammps/_decks.py) and the
benchmarks (bench/pressure_cost.py): one text of each, so a benchmark runs the system the
tests check."""
from __future__ import annotations

# The contact law of the moving granular packing: Hooke spring-dashpot with tangential
# friction, with (the tests' default) or without tangential history (a run restarted from
# a restart file then follows the uninterrupted one: the history is not in the file).
GRANULAR_TANGENTIAL = {True: "linear_history 1.0 1.0 0.5", False: "linear_nohistory 1.0 0.5"}


def granular_motion(history: bool = True) -> str:
    """The packing's pair style, neighbour settings and time step (what a restart file does
    not store)."""
    return f"""pair_style granular
pair_coeff * * hooke 200.0 0.5 tangential {GRANULAR_TANGENTIAL[history]} damping coeff_restitution
neighbor 0.3 bin
neigh_modify delay 0 every 1 check yes
timestep 0.002
"""


def granular_packing(cells: int = 4, newton: str = "${newton}", history: bool = True) -> str:
    """A dense periodic granular packing that moves: a jittered fcc lattice of ``cells``^3
    unit cells (4 cells^3 overlapping spheres of diameter 1), thermal velocities, so that
    contacts form and break and every kind of exact update happens.  ``newton``: the
    newton setting (default: the deck variable ``${newton}``)."""
    return f"""
units lj
atom_style sphere
atom_modify map array
boundary p p p
newton {newton}
comm_modify vel yes
lattice fcc 1.56
region box block 0 {cells} 0 {cells} 0 {cells}
create_box 1 box
create_atoms 1 box
displace_atoms all random 0.04 0.04 0.04 4711 units box
set type 1 diameter 1.0
set type 1 density 1.0
velocity all create 0.05 8123 dist gaussian mom yes rot yes
""" + granular_motion(history)
