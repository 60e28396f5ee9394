"""LAMMPS input decks shared by the fix voronoi/track tests."""

from vorotrack._lammps_decks import granular_motion, granular_packing

# A periodic box of random equal spheres (no forces): the comparison with voronoi/atom.
PERIODIC_RANDOM = """
units lj
atom_style sphere
boundary p p p
newton ${newton}
region box block 0 7 0 7 0 7
create_box 1 box
create_atoms 1 random 300 8812 NULL overlap 0.6 maxtry 2000
set type 1 diameter 1.0
pair_style zero 1.0
pair_coeff * *
neighbor 0.3 bin
comm_modify cutoff 3.4
fix vt all voronoi/track neighbors cutoff 2.8 mode exact
compute va all voronoi/atom
variable vsum equal f_vt[15]
thermo_style custom step f_vt[1] f_vt[8] f_vt[12] f_vt[15]
thermo_modify norm no
dump d all custom 1 vt.dump id f_vt[1] c_va[1] f_vt[2] f_vt[3] f_vt[8]
dump_modify d format float %.17g sort id
run 0
"""

# A dense periodic granular packing (jittered fcc, overlapping spheres of d = 1) that
# moves: contacts form and break, so every kind of exact update happens (the one text of
# it, shared with bench/pressure_cost.py, is vorotrack._lammps_decks).
GRANULAR_SETUP = granular_packing()

# The same packing with contact forces without tangential history, so that a run restarted
# from a restart file follows the same trajectory as the uninterrupted one.
RESTARTABLE_SETUP = granular_packing(history=False)


def read_restart_deck(restart_file: str) -> str:
    """Read a restart file of RESTARTABLE_SETUP and give back what it does not store (the
    pair style's settings, neighbour settings, time step); the fixes follow."""
    return f"""
read_restart {restart_file}
comm_modify vel yes
""" + granular_motion(history=False)


GRANULAR_DUMP = GRANULAR_SETUP + """
fix nve all nve/sphere
dump d all custom 40 traj.dump id x y z radius
dump_modify d format float %.17g sort id
run ${nsteps}
"""

# rerun of traj.dump with the fix (contact or cutoff neighbours)
GRANULAR_RERUN = GRANULAR_SETUP + """
comm_modify cutoff 2.5
fix vt all voronoi/track epsilon 1e-3 ${nbr}
thermo_style custom step f_vt[1] f_vt[2] f_vt[3] f_vt[4] f_vt[5] f_vt[7] f_vt[8] f_vt[10] f_vt[11] f_vt[15] f_vt[16]
thermo_modify norm no format float %.17g
thermo 40
dump v all custom 40 vol.dump id f_vt[1] f_vt[2] f_vt[3] f_vt[7]
dump_modify v format float %.17g sort id
rerun traj.dump dump x y z
"""


def sphere_box(bounds: str, boundary: str = "p p p", lattice: str = "") -> str:
    """The start of a deck of spheres in LJ units (atoms mapped by an array): the box
    ``region box block <bounds>`` (in lattice units after ``lattice <lattice>``, if given)
    with ``boundary <boundary>``, one atom type."""
    lattice_line = f"lattice {lattice}\n" if lattice else ""
    return f"""
units lj
atom_style sphere
atom_modify map array
boundary {boundary}
{lattice_line}region box block {bounds}
create_box 1 box
"""


# no forces: the atoms stay where the deck puts them
NO_FORCES = """
pair_style zero 1.0
pair_coeff * *
"""

# A dense periodic packing of spheres (solid fraction 0.60 for diameter 1: an fcc lattice
# of 256 atoms, every atom displaced at random by up to 0.2 along each axis), diameter 1
# or (${diameters}) polydisperse from 0.8 to 1.2; no forces.  ${vt} is the fix line.
DENSE_PACKING = sphere_box("0 4 0 4 0 4", lattice="fcc 1.1459") + """create_atoms 1 box
displace_atoms all random 0.2 0.2 0.2 5119 units box
variable d atom 0.8+0.4*random(0,1,3313)
set type 1 diameter 1.0
${diameters}
variable r atom radius
""" + NO_FORCES + """
neighbor 0.3 bin
comm_modify cutoff ${ghost}
${vt}
compute va all voronoi/atom ${va}
dump d all custom 1 vt.dump id f_vt[1] c_va[1] f_vt[2] f_vt[3] f_vt[8]
dump_modify d format float %.17g sort id
thermo_style custom step f_vt[1] f_vt[6] f_vt[12] f_vt[15]
thermo_modify norm no
run 0
"""


# A jittered simple-cubic block of unit spheres between two plane walls (z = 0 and z = 5,
# a box with "p p f" boundaries): the layers on the walls keep their centres exactly on the
# walls (jittered along them only), so their wall rows are untied.
SC_LAYERS_ON_WALLS = sphere_box("0 5 0 5 -1 6", "p p f") + """
lattice sc 1.0
region layers block INF INF INF INF -0.01 5.01 units box
create_atoms 1 region layers
region middle block INF INF INF INF 0.5 4.5 units box
group middle region middle
group faces subtract all middle
displace_atoms middle random 0.1 0.1 0.1 7171 units box
displace_atoms faces random 0.1 0.1 0.0 7272 units box
set type 1 diameter 1.0
"""
