#!/usr/bin/env python3
"""Scale benchmark of fix voronoi/track: a jammed periodic bed of >= 10,000 spheres,
compressed quasi-statically, and a rattling packing of 3,200 spheres.

Beds (made once with LAMMPS and cached as data files in the work directory, default
~/.cache/vorotrack/lammps_scale; the file name holds every parameter of the recipe):

  jammed    10,100 unit spheres (diameter 1, density 1, LJ units) placed at random at
            solid fraction 0.25, compressed by fix deform to phi = 0.675 over 10,000 steps
            under fix viscous 1.0 with the contact model below, relaxed 3,000 steps; the
            few left without contact (compute contact/atom) are removed, so every particle
            of the bed is in contact (>= 10,000 remain; the printout gives the count).
  rattling  3,200 spheres made the same way to phi = 0.60 (below jamming; none removed);
            each run gives them a granular temperature 0.1 (velocity create, fix langevin
            0.1 0.1 1.0) and no compression, so contacts open and close all the time: not
            quasi-static.

Every run: pair granular hooke 2000 0.5 tangential linear_history 1.0 0.5 0.5 damping
viscoelastic, fix nve/sphere, dt 0.001, skin 0.3; the jammed bed also fix viscous 1.0 and
fix deform x/y/z erate -0.004 remap x (scale 0.996 per 1000 steps).  Modes, each its own
LAMMPS run of --steps steps, the fix evaluated every step:

  bare         LAMMPS alone
  contact      fix voronoi/track epsilon 1e-3               (the paper's rule, contact cells)
  contact_tol  fix voronoi/track rule tolerance 1e-5        (the tolerance rule)
  cutoff       fix voronoi/track neighbors cutoff 2.0 epsilon 1e-3   (true Voronoi cells)
  exact        fix voronoi/track neighbors cutoff 2.0 mode exact     (over steps/10 steps)
  voronoi      compute voronoi/atom, invoked every 100 steps (fix ave/atom); its cost per
               invocation is extrapolated to every step
  (exact_contact: mode exact with contact rows, only when asked for with --modes)

on 1 and 2 MPI ranks (mpiexec of the mpich wheel), --repeats times, interleaved (the order
of the modes reversed every other repeat), medians.  Cutoff-type modes set comm_modify
cutoff 2.0 + 2 skins (2.6); the others keep LAMMPS's default, as a user would.

Printed per bed, ranks and mode:
  ratio     median loop time per step / that of bare (voronoi: extrapolated to every step)
  modify    LAMMPS's Modify time (timing breakdown, max over ranks) / loop time; it holds
            every fix (nve/sphere, viscous, deform too, so bare has a share)
  fix       (Modify - Modify of bare) / loop time: the fix's share; when the installed
            plugin has a global-vector entry with the fix's own wall time ("...time..."),
            also that entry / loop time ("timer")
  ns/p-step the fix's time per particle-step, in core time (x ranks): the timer entry when
            there is one, else Modify - Modify of bare
  floor     bytes the fix must touch per particle-step / memory bandwidth, and ns/p-step
            over it.  Byte model, n = mean rows per cell (the fix's column "rows"):
              per row  128 B: neighbour-list index 4, the neighbour's position 24, radius 8
                       and ID 4 (the rows stage); the current row 24 and its key 8 (written,
                       read by the tracker); the stored reference R0 24, G0 24, key 8
                       (the tracker's state);
              per cell 124 B: the particle's position 24, radius 8, ID 4, stored V0 8, the
                       fix's per-atom array of 10 doubles 80.
            Each byte counted once; an exact update's own work is not in the model.
            Bandwidth: a numpy copy of a 64 MB array (read + write bytes / time), measured
            in this process at every repeat (median); one core, so it is an upper bound of
            what one rank gets when two share the memory bus.
  exact updates by cause: the fix's global-vector counters at the end of the run
            (new cell / contact change / threshold / open reference / mode exact), of all
            cell-steps; then any global-vector entry this script does not know (a newer
            plugin's counters, e.g. a face count), by name.
  The timer entry (e.g. fix_time) is read at the end of the run: it includes the setup
  evaluation (every cell exact once), divided here by the run's steps.

Then, from separate untimed runs on 1 rank (--check-steps steps, `check 50`): max and mean
|eps_V| of the tracked modes against exact volumes of the same rows (the fix's global
vector 17-22, "check"), and against the exact cells that vorotrack.ParticleCells computes
from dumped positions, radii and box (`dump_modify format float %.17g`; contact cells for
the contact modes, true cells for cutoff): "run", the run's last step (positions mapped
back through fix deform's remap, see check_run), and "setup", a `run 0` after the run
(LAMMPS re-exchanges atoms, re-communicates ghosts and rebuilds the lists first).

    python bench/lammps_scale.py [--quick] [--ranks 1,2] [--modes bare,contact,...]
        [--beds jammed,rattling] [--steps 1000] [--repeats 3] [--check-steps 300]
        [--particles 10000] [--rattle-particles 3200] [--workdir DIR] [--json FILE]

--quick: a 1,000-sphere bed (rattling 500), 200 steps, 1 repeat, check runs of 100 steps.
A bed is made only when its data file is missing; delete the work directory after changing
the recipe (the constants below).
The machine is shared: ratios from one run, side by side, are what the printout claims.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import statistics
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vorotrack import _lammps

# ----------------------------------------------------------------------------- the recipe

SKIN = 0.3                       # neighbour skin (d = 1): LAMMPS's usual granular value
CUTOFF = 2.0                     # neighbors cutoff D of the cutoff modes (2 diameters)
GHOST_CUTOFF = CUTOFF + 2 * SKIN  # comm_modify cutoff the fix requires for cutoff D
EPSILON = "1e-3"                 # the paper rule's epsilon
TOLERANCE = "1e-5"               # the tolerance rule's target |eps_V|
VORONOI_EVERY = 100              # compute voronoi/atom is invoked every this many steps
EXACT_STEP_DIVISOR = 10          # mode exact runs steps / this (it costs ~100x a bare step)
CHECK_EVERY = 50                 # the check runs' `check N`
DEFORM_ERATE = -0.004            # fix deform erate: scale 0.996 per 1000 steps of dt 0.001
TIMESTEP = 0.001                 # LJ time; a contact lasts ~35 steps at k = 2000, m = pi/6
INSERT_PHI = 0.25                # solid fraction at which the beds are placed at random
INSERT_TRIES = 10000             # create_atoms random maxtry at that solid fraction
PARTICLE_VOLUME = math.pi / 6    # unit spheres
BANDWIDTH_BYTES = 64 << 20       # array copied to measure the memory bandwidth (>> caches)
BANDWIDTH_COPIES = 5             # copies per measurement (median)
# The byte model of the streaming floor (module docstring): per row the list index, the
# neighbour's position, radius and ID; the row and its key; the stored R0, G0 and key.
ROW_BYTES = 4 + 24 + 8 + 4 + 24 + 8 + 24 + 24 + 8
# per cell: position, radius, ID, stored V0, the per-atom array (10 doubles)
CELL_BYTES = 24 + 8 + 4 + 8 + 80
CAUSES = ("new_cell", "contact_change", "threshold_updates", "open_reference", "mode_exact")
# global-vector entries printed elsewhere or not at all; any other entry of the installed
# plugin (a newer fix's counters) is printed after the exact updates, by its name
NOT_CAUSES = {"exact_updates", "approximate", "open_cells", "open_cell_steps", "eps_delta_max",
              "eps_delta_mean", "incomplete_cells", "invalid_cell_steps", "untied", "cells", "steps",
              "check_max_eps_v", "check_mean_eps_v", "check_cell_steps", "check_compact_max_eps_v",
              "check_compact_mean_eps_v", "check_compact_cell_steps", "coincident_cells"}

CONTACT_MODEL = ("hooke 2000 0.5 tangential linear_history 1.0 0.5 0.5 damping viscoelastic")

MODES = {
    "bare": {},
    "contact": {"fix": f"epsilon {EPSILON}"},
    "contact_tol": {"fix": f"rule tolerance {TOLERANCE}"},
    "cutoff": {"fix": f"neighbors cutoff {CUTOFF} epsilon {EPSILON}", "ghosts": True},
    "exact": {"fix": f"neighbors cutoff {CUTOFF} mode exact", "ghosts": True, "short": True},
    "voronoi": {"voronoi": True, "ghosts": True},
    "exact_contact": {"fix": "mode exact", "short": True},
}
DEFAULT_MODES = ("bare", "contact", "contact_tol", "cutoff", "exact", "voronoi")
TRACKED = ("contact", "contact_tol", "cutoff")


@dataclass(frozen=True)
class Bed:
    kind: str              # "jammed" or "rattling"
    n: int
    phi: float
    compress_steps: int
    relax_steps: int
    seed: int = 4711

    @property
    def file(self) -> str:
        return (f"bed_{self.kind}_n{self.n}_phi{self.phi}_c{self.compress_steps}_r{self.relax_steps}"
                f"_s{self.seed}.data")


RATTLE_TEMPERATURE = 0.1   # granular temperature of the rattling runs (v_rms ~ 0.8 d/time)
RATTLE_DAMP = 1.0          # fix langevin damping time


def common(ghosts: bool) -> str:
    return f"""units lj
atom_style sphere
atom_modify map array
boundary p p p
newton on
comm_modify vel yes{f' cutoff {GHOST_CUTOFF}' if ghosts else ''}
"""


def physics() -> str:
    return f"""pair_style granular
pair_coeff * * {CONTACT_MODEL}
neighbor {SKIN} bin
neigh_modify delay 0 every 1 check yes
timestep {TIMESTEP}
fix nve all nve/sphere
"""


def prepare_deck(bed: Bed, out: str) -> str:
    side0 = (bed.n * PARTICLE_VOLUME / INSERT_PHI) ** (1 / 3)
    scale = (INSERT_PHI / bed.phi) ** (1 / 3)
    return common(False) + f"""region box block 0 {side0!r} 0 {side0!r} 0 {side0!r}
create_box 1 box
create_atoms 1 random {bed.n} {bed.seed} NULL overlap 1.0 maxtry {INSERT_TRIES}
set type 1 diameter 1.0
set type 1 density 1.0
""" + physics() + f"""fix visc all viscous 1.0
compute nc all contact/atom
compute ncmin all reduce min c_nc
variable phi equal atoms*{PARTICLE_VOLUME!r}/vol
thermo_style custom step atoms v_phi c_ncmin press
thermo {max(1, bed.compress_steps // 4)}
fix squeeze all deform 1 x scale {scale!r} y scale {scale!r} z scale {scale!r} remap x
run {bed.compress_steps}
unfix squeeze
run {bed.relax_steps}
variable rattler atom c_nc<1
group rattlers variable rattler
variable nrattlers equal count(rattlers)
print "rattlers ${{nrattlers}}"
{"delete_atoms group rattlers" if bed.kind == "jammed" else ""}
print "final atoms $(atoms) phi $(v_phi:%.6f)"
write_data {out} nocoeff
"""


def run_deck(bed: Bed, data: Path, mode: str, steps: int, check: int = 0, dumps: tuple | None = None) -> str:
    """The deck of one run of ``mode`` on the bed in the data file ``data``.  ``dumps``: two
    file names, for the run's last two steps and for a `run 0` after it (see check_run)."""
    spec = MODES[mode]
    deck = common(bool(spec.get("ghosts"))) + f"read_data {data}\n" + physics()
    if bed.kind == "jammed":
        deck += ("fix visc all viscous 1.0\n"
                 f"fix def all deform 1 x erate {DEFORM_ERATE} y erate {DEFORM_ERATE} "
                 f"z erate {DEFORM_ERATE} remap x\n")
    else:
        deck += (f"velocity all create {RATTLE_TEMPERATURE} {bed.seed + 1} dist gaussian mom yes\n"
                 f"fix heat all langevin {RATTLE_TEMPERATURE} {RATTLE_TEMPERATURE} {RATTLE_DAMP} "
                 f"{bed.seed + 2}\n")
    columns = "step atoms"
    if "fix" in spec:
        args = spec["fix"] + (f" check {check}" if check else "")
        deck += f"fix vt all voronoi/track {args}\ncompute rows all reduce ave f_vt[3]\n"
        import vorotrack_lammps
        columns += " c_rows " + " ".join(f"f_vt[{k}]" for k in vorotrack_lammps.GLOBAL_VECTOR.values())
    elif spec.get("voronoi"):
        deck += ("compute va all voronoi/atom\n"
                 f"fix vav all ave/atom {VORONOI_EVERY} 1 {VORONOI_EVERY} c_va[1]\n")
    deck += f"thermo_style custom {columns}\nthermo_modify norm no\nthermo {steps}\n"
    fields = "id x y z radius f_vt[1] f_vt[2]"
    if dumps:
        deck += (f"dump last all custom 1 {dumps[0]} {fields}\n"
                 f"dump_modify last format float %.17g sort id delay {steps - 1}\n")
    deck += f"run {steps}\n"
    if dumps:
        deck += (f"undump last\ndump fin all custom 1 {dumps[1]} {fields}\n"
                 "dump_modify fin format float %.17g sort id\nrun 0\n")
    return deck


# ----------------------------------------------------------------------------- reading

def modify_max(out: str) -> float:
    """Max over ranks of the Modify line of LAMMPS's timing breakdown (seconds)."""
    m = re.findall(r"^Modify\s+\|\s*(\S+)\s*\|\s*(\S+)\s*\|\s*(\S+)\s*\|", out, re.M)
    if not m:
        raise _lammps.LammpsError("no Modify line in the timing breakdown of the LAMMPS output")
    return float(m[-1][2])


def gv_names() -> dict:
    import vorotrack_lammps
    return dict(vorotrack_lammps.GLOBAL_VECTOR)


def timer_entry() -> str | None:
    """The global-vector entry with the fix's own wall time, if the installed plugin has one."""
    names = [n for n in gv_names() if "time" in n]
    return names[0] if names else None


def cause_names() -> list:
    """The exact-update causes the installed plugin counts."""
    return [c for c in CAUSES if c in gv_names()]


def other_counters() -> list:
    """Global-vector entries of the installed plugin this script does not know by name."""
    return [n for n in gv_names() if n not in CAUSES and n not in NOT_CAUSES and n != timer_entry()]


def fix_vector(row: dict) -> dict:
    return {name: row.get(f"f_vt[{k}]", float("nan")) for name, k in gv_names().items()}


def measure_bandwidth() -> float:
    """Bytes per second of a numpy copy of a large array (read + write), median of copies."""
    src = np.ones(BANDWIDTH_BYTES // 8)
    dst = np.empty_like(src)
    times = []
    for _ in range(BANDWIDTH_COPIES):
        t0 = time.perf_counter()
        np.copyto(dst, src)
        times.append(time.perf_counter() - t0)
    return 2 * src.nbytes / statistics.median(times)


# ----------------------------------------------------------------------------- running

def make_bed(bed: Bed, work: Path) -> dict:
    """The bed's data file in ``work`` (made unless cached); its preparation summary."""
    path = work / bed.file
    info_path = work / (bed.file + ".json")
    if path.exists() and info_path.exists():
        return json.loads(info_path.read_text())
    print(f"# making the {bed.kind} bed ({bed.n} spheres, phi {bed.phi}, "
          f"{bed.compress_steps} + {bed.relax_steps} steps) ...", flush=True)
    t0 = time.time()
    tmp = bed.file + ".part"
    res = _lammps.run(prepare_deck(bed, tmp), work, timeout=7200)
    last = res.thermo()[-1]
    inserted = int(re.findall(r"Created (\d+) atoms", res.stdout, re.M)[-1])
    if inserted != bed.n:
        raise _lammps.LammpsError(f"create_atoms placed {inserted} of {bed.n} spheres in {work / 'in.deck'}")
    rattlers = int(re.findall(r"^rattlers (\d+)", res.stdout, re.M)[-1])
    final = re.findall(r"^final atoms (\d+) phi (\S+)", res.stdout, re.M)[-1]
    info = {"n": int(final[0]), "rattlers": rattlers, "phi": float(final[1]), "pressure": last["Press"],
            "seconds": time.time() - t0}
    os.replace(work / tmp, path)
    info_path.write_text(json.dumps(info))
    print(f"#   done in {info['seconds']:.0f} s: phi {info['phi']:.4f}, {rattlers} without contact",
          flush=True)
    return info


def one_run(bed: Bed, mode: str, steps: int, ranks: int, work: Path) -> dict:
    res = _lammps.run(run_deck(bed, work / bed.file, mode, steps), work / "runs", np_=ranks, timeout=7200)
    loop, n = res.loop_time()
    rows = res.thermo()
    last = rows[-1] if rows else {}
    return {"loop": loop, "steps": n, "modify": modify_max(res.stdout),
            "rows": last.get("c_rows", float("nan")),
            "vector": fix_vector(last) if "fix" in MODES[mode] else {}}


def check_run(bed: Bed, mode: str, steps: int, work: Path) -> dict:
    """Untimed: `check N` statistics, and the tracked volumes against ParticleCells at two
    configurations: the run's last step ("in run") and a `run 0` after it ("setup", where
    LAMMPS has exchanged atoms, re-communicated ghosts and rebuilt the lists).

    In the run, fix deform's `remap x` maps the atoms into the new box at the end of a step,
    after the fix has computed the step's volumes (lammps/README.md): the dump of the last
    step holds the remapped positions, so they are mapped back into the box of the step
    before (the previous frame's box), x = lo' + (x_dumped - lo) L'/L per axis, which gives
    the positions the fix saw up to rounding."""
    from vorotrack import ParticleCells
    from vorotrack.dump import read_lammps_dump

    cwd = work / "check"
    dumps = (f"last_{bed.kind}_{mode}.dump", f"setup_{bed.kind}_{mode}.dump")
    res = _lammps.run(run_deck(bed, work / bed.file, mode, steps, check=CHECK_EVERY, dumps=dumps), cwd,
                      timeout=7200)
    v = fix_vector(res.thermo()[-1])
    neighbors = "cutoff" if "cutoff" in MODES[mode]["fix"] else "contact"
    out = {"check_max": v["check_max_eps_v"], "check_mean": v["check_mean_eps_v"],
           "check_cell_steps": v["check_cell_steps"],
           "compact_max": v["check_compact_max_eps_v"], "compact_mean": v["check_compact_mean_eps_v"]}
    before, last = read_lammps_dump(cwd / dumps[0], frame=-2), read_lammps_dump(cwd / dumps[0], frame=-1)
    moved = not (np.array_equal(before.box.lo, last.box.lo) and np.array_equal(before.box.lengths, last.box.lengths))
    seen = (before.box.lo + (last.positions - last.box.lo) * (before.box.lengths / last.box.lengths)
            if moved else last.positions)
    setup = read_lammps_dump(cwd / dumps[1])
    for tag, snap, positions, box in (("run", last, seen, before.box), ("setup", setup, setup.positions, setup.box)):
        vol, status = snap.columns["f_vt[1]"], snap.columns["f_vt[2]"]
        pc = ParticleCells(positions, snap.radii, box=box, neighbors=neighbors,
                           cutoff=CUTOFF if neighbors == "cutoff" else None, faces=False,
                           derivatives=False, threads=1)
        both = (status == 0) & (pc.status == "bounded") & np.isfinite(pc.volumes)
        err = np.abs(vol[both] - pc.volumes[both]) / pc.volumes[both]
        out.update({f"{tag}_max": float(err.max()) if err.size else float("nan"),
                    f"{tag}_mean": float(err.mean()) if err.size else float("nan"),
                    f"{tag}_cells": int(both.sum())})
    out["cells"] = len(setup.positions)
    return out


# ----------------------------------------------------------------------------- summary

def summarise(runs: dict, bare: dict | None, mode: str, n: int, ranks: int, steps: int,
              bandwidth: float) -> dict:
    """Medians and derived figures of one mode's repeats (``bare``: the bare mode's summary)."""
    per = lambda key: statistics.median(r[key] / r["steps"] for r in runs)  # noqa: E731
    step, modify = per("loop"), per("modify")
    last = runs[-1]
    s = {"mode": mode, "ranks": ranks, "steps": last["steps"], "s_per_step": step,
         "s_per_step_runs": [r["loop"] / r["steps"] for r in runs], "modify_share": modify / step,
         "rows": last["rows"], "vector": last["vector"]}
    if bare is None:
        return s
    extra_modify = modify - bare["modify_per_step"]
    if MODES[mode].get("voronoi"):
        # Modify's extra time over bare comes from steps/VORONOI_EVERY invocations
        per_call = extra_modify * last["steps"] / max(1, last["steps"] // VORONOI_EVERY)
        step_every = bare["s_per_step"] + per_call
        s.update(ratio=step_every / bare["s_per_step"], fix_share=per_call / step_every,
                 ns_per_particle_step=1e9 * per_call * ranks / n, extrapolated=True)
        return s
    s.update(ratio=step / bare["s_per_step"], fix_share=extra_modify / step,
             ns_per_particle_step=1e9 * extra_modify * ranks / n)
    timer = timer_entry()
    if timer and timer in last["vector"] and math.isfinite(last["vector"][timer]):
        tps = statistics.median(r["vector"][timer] / r["steps"] for r in runs)
        s.update(timer_share=tps / step, ns_per_particle_step=1e9 * tps * ranks / n)
    if math.isfinite(s["rows"]):
        floor = (ROW_BYTES * s["rows"] + CELL_BYTES) / bandwidth
        s.update(floor_ns=1e9 * floor, over_floor=s["ns_per_particle_step"] / (1e9 * floor))
    v = last["vector"]
    if v:
        s["cell_steps"] = v["exact_updates"] + v["approximate"]
        s["causes"] = {c: v[c] for c in cause_names()}
        s["other_counters"] = {c: v[c] for c in other_counters()}
    return s


def fmt(x, spec=".3g") -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def print_table(bed: Bed, n: int, ranks: int, rows: list, steps: int) -> None:
    causes = cause_names()
    short = {"new_cell": "new", "contact_change": "contact", "threshold_updates": "threshold",
             "open_reference": "open", "mode_exact": "exact"}
    print(f"\n## {bed.kind} bed, {n} spheres, {ranks} rank{'s' if ranks > 1 else ''}, "
          f"{steps} steps (medians)")
    print(f"{'mode':12s} {'us/step':>9s} {'ratio':>7s} {'modify':>7s} {'fix':>7s} {'timer':>7s} "
          f"{'ns/p-step':>10s} {'floor ns':>9s} {'x floor':>8s} {'rows':>6s}  exact updates "
          f"({' / '.join(short.get(c, c) for c in causes)}) of cell-steps"
          + (f"; {', '.join(other_counters())}" if other_counters() else ""))
    for s in rows:
        ratio = fmt(s.get("ratio", 1.0 if s["mode"] == "bare" else None), ".3f")
        ex = " / ".join(f"{s['causes'][c]:.0f}" for c in causes) + f" of {s['cell_steps']:.0f}" \
            if "causes" in s else "-"
        if s.get("other_counters"):
            ex += "; " + ", ".join(f"{x:.0f}" for x in s["other_counters"].values())
        tag = " (extrapolated)" if s.get("extrapolated") else (f" ({s['steps']} steps)"
                                                               if s["steps"] != steps else "")
        print(f"{s['mode']:12s} {1e6 * s['s_per_step']:9.1f} {ratio:>7s} {fmt(s['modify_share'], '.3f'):>7s} "
              f"{fmt(s.get('fix_share'), '.3f'):>7s} {fmt(s.get('timer_share'), '.3f'):>7s} "
              f"{fmt(s.get('ns_per_particle_step'), '.4g'):>10s} {fmt(s.get('floor_ns'), '.4g'):>9s} "
              f"{fmt(s.get('over_floor'), '.2f'):>8s} {fmt(s['rows'], '.1f'):>6s}  {ex}{tag}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true",
                    help="development run: 1,000 spheres (rattling 500), 200 steps, 1 repeat")
    ap.add_argument("--ranks", default="1,2", help="comma-separated MPI rank counts (default 1,2)")
    ap.add_argument("--modes", default=",".join(DEFAULT_MODES),
                    help=f"comma-separated, from {', '.join(MODES)} (bare is always run)")
    ap.add_argument("--beds", default="jammed,rattling")
    ap.add_argument("--steps", type=int, default=None, help="steps per timed run (default 1000)")
    ap.add_argument("--repeats", type=int, default=None, help="interleaved repeats (default 3)")
    ap.add_argument("--check-steps", type=int, default=None, help="steps of the check runs (default 300)")
    ap.add_argument("--particles", type=int, default=None, help="spheres placed in the jammed bed, those left without contact are removed (default 10100)")
    ap.add_argument("--rattle-particles", type=int, default=None,
                    help="spheres of the rattling packing (default 3200)")
    ap.add_argument("--workdir", type=Path, default=Path.home() / ".cache" / "vorotrack" / "lammps_scale")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--checks-only", action="store_true", help="only the untimed check runs")
    args = ap.parse_args(argv)

    def pick(value, full, quick):
        return value if value is not None else (quick if args.quick else full)

    steps = pick(args.steps, 1000, 200)
    repeats = pick(args.repeats, 3, 1)
    check_steps = pick(args.check_steps, 300, 100)
    n_jam = pick(args.particles, 10100, 1000)
    n_rat = pick(args.rattle_particles, 3200, 500)
    compress, relax = (10000, 3000) if not args.quick else (3000, 1000)
    try:
        ranks_list = [int(r) for r in args.ranks.split(",") if r.strip()]
    except ValueError:
        ap.error(f"--ranks must be comma-separated integers, got {args.ranks!r}")
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    for m in modes:
        if m not in MODES:
            ap.error(f"--modes: unknown mode {m!r}; known: {', '.join(MODES)}")
    if "bare" not in modes:
        modes.insert(0, "bare")
    beds_all = {"jammed": Bed("jammed", n_jam, 0.675, compress, relax),
                "rattling": Bed("rattling", n_rat, 0.60, compress, relax)}
    beds = []
    for b in (x.strip() for x in args.beds.split(",") if x.strip()):
        if b not in beds_all:
            ap.error(f"--beds: unknown bed {b!r}; known: jammed, rattling")
        beds.append(beds_all[b])
    if not ranks_list or any(r < 1 for r in ranks_list):
        ap.error(f"--ranks: every rank count must be >= 1, got {args.ranks!r}")
    for name, value, least in (("--steps", steps, 1), ("--repeats", repeats, 1), ("--check-steps", check_steps, 0),
                               ("--particles", n_jam, 1), ("--rattle-particles", n_rat, 1)):
        if value < least:
            ap.error(f"{name} must be >= {least}, got {value}")
    if "voronoi" in modes and steps < VORONOI_EVERY:
        ap.error(f"--steps must be >= {VORONOI_EVERY} with the voronoi mode (one invocation every "
                 f"{VORONOI_EVERY} steps), got {steps}")
    _lammps.require_plugin()

    work = args.workdir
    work.mkdir(parents=True, exist_ok=True)
    print(f"# work directory {work}; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores "
          f"(a shared machine: only ratios from the same run mean something)")
    print(f"# lmp: {' '.join(_lammps.command())}; fix timer entry: {timer_entry() or 'none in this plugin'}")
    prep = {b.kind: make_bed(b, work) for b in beds}
    for b in beds:
        p = prep[b.kind]
        print(f"# {b.kind}: {p['n']} spheres ({b.n} placed, {p['rattlers']} without contact"
              f"{' removed' if b.kind == 'jammed' else ''}), phi {p['phi']:.4f}, pressure {p['pressure']:.3g}")

    if args.checks_only:
        repeats = 0
    runs = {(b.kind, r, m): [] for b in beds for r in ranks_list for m in modes}
    bandwidths = []
    for rep in range(repeats):
        bandwidths.append(measure_bandwidth())
        for b in beds:
            for r in ranks_list:
                order = modes if rep % 2 == 0 else list(reversed(modes))
                for m in order:
                    n_steps = max(1, steps // EXACT_STEP_DIVISOR) if MODES[m].get("short") else steps
                    res = one_run(b, m, n_steps, r, work)
                    runs[(b.kind, r, m)].append(res)
                    print(f"  repeat {rep + 1} {b.kind:8s} {r} rank {m:12s} "
                          f"{1e6 * res['loop'] / res['steps']:10.1f} us/step", flush=True)
    summary = {}
    bandwidth = statistics.median(bandwidths) if bandwidths else float("nan")
    if bandwidths:
        print(f"\n# memory bandwidth (numpy copy of {BANDWIDTH_BYTES >> 20} MB, read + write): "
              f"median {bandwidth / 1e9:.2f} GB/s, range {min(bandwidths) / 1e9:.2f}-{max(bandwidths) / 1e9:.2f}; "
              f"floor = ({ROW_BYTES} B x rows + {CELL_BYTES} B) / bandwidth")
    for b in (beds if repeats else ()):
        for r in ranks_list:
            n = prep[b.kind]["n"]
            bare = summarise(runs[(b.kind, r, "bare")], None, "bare", n, r, steps, bandwidth)
            bare["modify_per_step"] = statistics.median(x["modify"] / x["steps"] for x in runs[(b.kind, r, "bare")])
            rows = [bare] + [summarise(runs[(b.kind, r, m)], bare, m, n, r, steps, bandwidth)
                             for m in modes if m != "bare"]
            print_table(b, n, r, rows, steps)
            summary.setdefault(b.kind, {})[str(r)] = rows

    checks = {}
    tracked = [m for m in modes if m in TRACKED]
    if tracked and check_steps > 0:
        print(f"\n## |eps_V| from untimed runs of {check_steps} steps on 1 rank (check {CHECK_EVERY}), "
              f"and against ParticleCells on the final dumped configuration")
        print("# check: the fix's `check` against exact cells of its own rows; run / setup: against"
              " ParticleCells on the dumped\n# positions of the run's last step (mapped back through"
              " fix deform's remap) / of a run 0 after the run")
        print(f"{'bed':9s} {'mode':12s} {'check max':>10s} {'mean':>10s} {'compact max':>12s} "
              f"{'mean':>10s} {'checked':>9s} | {'run max':>10s} {'mean':>10s} {'cells':>7s} | "
              f"{'setup max':>10s} {'mean':>10s} {'cells':>7s}")
        for b in beds:
            for m in tracked:
                c = check_run(b, m, check_steps, work)
                checks.setdefault(b.kind, {})[m] = c
                print(f"{b.kind:9s} {m:12s} {fmt(c['check_max'], '.3g'):>10s} {fmt(c['check_mean'], '.3g'):>10s} "
                      f"{fmt(c['compact_max'], '.3g'):>12s} {fmt(c['compact_mean'], '.3g'):>10s} "
                      f"{c['check_cell_steps']:9.0f} | {fmt(c['run_max'], '.3g'):>10s} "
                      f"{fmt(c['run_mean'], '.3g'):>10s} {c['run_cells']:7d} | {fmt(c['setup_max'], '.3g'):>10s} "
                      f"{fmt(c['setup_mean'], '.3g'):>10s} {c['setup_cells']:7d}", flush=True)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({
            "steps": steps, "repeats": repeats, "check_steps": check_steps, "ranks": ranks_list,
            "beds": {b.kind: {"n": b.n, "phi_target": b.phi, **prep[b.kind]} for b in beds},
            "bandwidth_bytes_per_s": bandwidths, "row_bytes": ROW_BYTES, "cell_bytes": CELL_BYTES,
            "results": summary, "checks": checks}, indent=1))
        print(f"# wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
