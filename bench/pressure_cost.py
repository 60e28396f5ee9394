#!/usr/bin/env python3
"""What the cell-pressure term costs fix voronoi/track: ns per particle-step it adds.

Each configuration runs twice side by side on 1 rank, the fix without and with `pressure
K phi_c`, repeated (interleaved; the order reversed every other repeat).  K is tiny and
phi_c low, so that every bounded cell carries pressure (the term's full work: every row's
force, the reverse communication, the per-atom columns) while the trajectory stays that of
the run without it.  In `mode approx` the term also switches on the paper rule's volume
guard (a cell whose predicted relative volume change passes 6 epsilon is updated), so the
run with it may make more exact updates: part of its cost (the printout shows both counts).

Beds (--beds):
  die    the paper's die case as `vorotrack compact` runs it (vorotrack/data/compact/
         in.compact with the study's variables, 100 spheres, SI units, walls: the die and
         the lower punch as `wall fix`, the upper punch as `wall region`), from the shipped
         restart part-way down the stroke (die_quick.restart), `mode approx` and `mode exact`
         (contact cells);
  scale  bench/lammps_scale.py's jammed periodic bed (>= 10,000 unit spheres, LJ units,
         compressed by fix deform; made once and cached in --scale-workdir), its modes
         contact (epsilon 1e-3), cutoff (neighbors cutoff 2.0 epsilon 1e-3) and exact
         (neighbors cutoff 2.0 mode exact, --steps / 10 steps);
  fcc    the tests' moving granular packing (vorotrack._lammps_decks, 4 x --cells^3
         spheres), contact and cutoff 1.8 cells, mode approx and exact.

The figure is the fix's own wall-clock timer (global entry fix_time) over the run's steps
(its value at the last thermo row minus that after setup), median over the repeats; added
ns per particle-step = (median with - median without) / (particles x steps).  The same
from the CPU time of the whole LAMMPS process (getrusage: user + system; on a shared
machine the wall clock also counts other jobs' time slices) is printed beside it.  The
machine may be shared and noisy: only differences and ratios of one run mean something.

--plugin-dirs LABEL=DIR,LABEL=DIR,...: the same for two or more builds of the plugin (each
DIR holds a voronoitrackplugin.so; bench/lammps_plugins.py shows how to build one from a
checkout), every configuration of every build in each repeat, side by side, so that their
figures share the machine's state; the table has one row per build and configuration.

--perf (Linux perf on PATH): each repeat also runs the configuration with the term once
more, untimed, under `perf record -F PERF_HZ`, and the term's own functions (PERF_SYMBOLS: the force pass, its reverse
communication, the energy's logarithm) are counted by their CPU-time samples: ns per
particle-step of CPU time spent in the term itself, not a difference of two noisy totals.
Inlined code is counted with the function it is inlined into; the zeroing of the force
array (memset) is not counted.

    python bench/pressure_cost.py [--beds die,scale,fcc] [--steps 2000] [--scale-steps 100]
        [--repeats 3] [--cells 5] [--scale-workdir DIR] [--plugin-dir DIR | --plugin-dirs L=DIR,...]
        [--perf]
"""
from __future__ import annotations

import argparse
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import vorotrack_lammps
from vorotrack import _lammps
from vorotrack._lammps_decks import granular_packing
from vorotrack.studies.compaction.runner import (DATA, QUICK_START, deck_variables, quick_start_info,
                                                 restart_start)

sys.path.insert(0, str(Path(__file__).resolve().parent))
import lammps_die  # noqa: E402  (bench/: its lmp launcher with a plugin directory)
import lammps_scale  # noqa: E402  (bench/: the scale bed and its run decks)

GV = dict(vorotrack_lammps.GLOBAL_VECTOR)
TIMER, EXACT, WITH_P = (f"f_vt[{GV[n]}]" for n in ("fix_time", "exact_updates", "pressure_cells"))

# every bounded cell under pressure (phi_c far below any packing's), forces far too weak to
# change the trajectory: LJ units (forces ~ K d^2, contacts ~ 1) and the die's SI units
# (contact forces ~ 0.1 N, K d^2 ~ 1e-12 N)
PRESSURE_LJ = "pressure 1e-12 0.05"
PRESSURE_SI = "pressure 1e-6 0.05"

FCC_MODES = {
    "contact approx": ("neighbors contact", "approx", 1.0),
    "contact exact": ("neighbors contact", "exact", 0.2),
    "cutoff approx": ("neighbors cutoff 1.8", "approx", 1.0),
    "cutoff exact": ("neighbors cutoff 1.8", "exact", 0.2),
}
FCC_TAIL = """comm_modify cutoff 2.6
fix integrate all nve/sphere
fix vt all voronoi/track {nbr} mode {mode} {pressure}
thermo_style custom step atoms {columns}
thermo {steps}
run {steps}
"""
# --perf: sampling rate (CPU-time samples per second) and the term's functions
PERF_HZ = 4000
PERF_SYMBOLS = re.compile(r"FixVoronoiTrack::(compute_pressure|pressure_cell|apply_pressure|pack_pressure_reverse|"
                          r"unpack_pressure_reverse|region_wall_dn)|__log1p|__w_log1p|__ieee754_log|__log_fma|"
                          r"\blog@plt")

# the die deck's fix line ends with the records option; the term goes after it
DIE_FIX_END = '${recopt}" &'
DIE_MODES = {"approx": 1.0, "exact": 0.5}
SCALE_MODES = ("contact", "cutoff", "exact")
COLUMNS = f"{TIMER} {EXACT} {WITH_P}"    # after "atoms" (die, fcc; the scale deck has it)


def perf_seconds(data: Path) -> float:
    """CPU seconds of the term's functions in a perf.data file (their samples / PERF_HZ)."""
    out = subprocess.run(["perf", "report", "-i", str(data), "--no-children", "--sort", "symbol", "-n",
                          "--stdio"], capture_output=True, text=True, check=True).stdout
    samples = 0
    for line in out.splitlines():
        m = re.match(r"\s*[0-9.]+%\s+(\d+)\s+\[.\]\s+(.*)", line)
        if m and PERF_SYMBOLS.search(m.group(2)):
            samples += int(m.group(1))
    return samples / PERF_HZ


class Config:
    """One configuration: ``run(with_pressure)`` -> (LAMMPS Run, steps); particles."""

    def __init__(self, bed, name, steps, particles, run):
        self.bed, self.name, self.steps, self.particles, self.run = bed, name, steps, particles, run


def launchers(launcher, perf_file):
    """{False: the timed runs' launcher, True: the same under perf record (--perf)}."""
    if perf_file is None:
        return {False: launcher}
    return {False: launcher, True: ["perf", "record", "-q", "-F", str(PERF_HZ), "-o", str(perf_file), "--"]
            + list(launcher or _lammps.command())}


def fcc_configs(args, env, launcher, work):
    lw = launchers(launcher, args.perf_file)
    natoms = 4 * args.cells ** 3
    out = []
    for name, (nbr, mode, frac) in FCC_MODES.items():
        steps = max(1, round(args.steps * frac))

        def run(with_p, perf=False, nbr=nbr, mode=mode, steps=steps, name=name):
            text = granular_packing(args.cells, newton="on", history=False) + FCC_TAIL.format(
                nbr=nbr, mode=mode, pressure=PRESSURE_LJ if with_p else "", columns=COLUMNS, steps=steps)
            return _lammps.run(text, work / f"fcc_{name.replace(' ', '_')}_{with_p}", env=env, launcher=lw[perf])
        out.append(Config("fcc", name, steps, natoms, run))
    return out


def die_configs(args, env, launcher, work):
    lw = launchers(launcher, args.perf_file)
    deck = (DATA / "in.compact").read_text()
    if deck.count(DIE_FIX_END) != 1:
        raise SystemExit(f"bench/pressure_cost.py: the fix line of {DATA / 'in.compact'} no longer ends "
                         f"with {DIE_FIX_END!r}")
    decks = {False: work / "in.compact", True: work / "in.compact_pressure"}
    decks[False].write_text(deck)
    decks[True].write_text(deck.replace(DIE_FIX_END, f'${{recopt}} {PRESSURE_SI}" &'))
    start = restart_start(QUICK_START, quick_start_info())
    out = []
    for mode, frac in DIE_MODES.items():
        steps = max(1, round(args.steps * frac))
        variables = deck_variables(mode, 1e-3 if mode == "approx" else None, None, steps, start,
                                   thermo_every=steps, voronoi_every=1, check_every=0)
        variables.update(faces="no", records=0, vtthermo="atoms " + COLUMNS)

        def run(with_p, perf=False, variables=variables, mode=mode):
            return _lammps.run(decks[with_p], work / f"die_{mode}_{with_p}", variables, env=env,
                               launcher=lw[perf])
        out.append(Config("die", f"die {mode}", steps, 0, run))
    return out


def scale_configs(args, env, launcher, work):
    lw = launchers(launcher, args.perf_file)
    bed = lammps_scale.Bed("jammed", args.scale_particles + 100, 0.675, 10000, 3000)
    info = lammps_scale.make_bed(bed, args.scale_workdir)
    out = []
    for mode in SCALE_MODES:
        spec = lammps_scale.MODES[mode]
        steps = max(1, args.scale_steps // (lammps_scale.EXACT_STEP_DIVISOR if spec.get("short") else 1))
        base = lammps_scale.run_deck(bed, args.scale_workdir / bed.file, mode, steps)
        line = f"fix vt all voronoi/track {spec['fix']}\n"
        if base.count(line) != 1:
            raise SystemExit(f"bench/pressure_cost.py: no line {line!r} in bench/lammps_scale.py's deck")
        texts = {False: base, True: base.replace(line, f"fix vt all voronoi/track {spec['fix']} {PRESSURE_LJ}\n")}

        def run(with_p, perf=False, texts=texts, mode=mode):
            return _lammps.run(texts[with_p], work / f"scale_{mode}_{with_p}", env=env, launcher=lw[perf],
                               timeout=7200)
        out.append(Config("scale", f"scale {mode}", steps, info["n"], run))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--beds", default="die,scale,fcc")
    ap.add_argument("--steps", type=int, default=2000, help="steps of the die and fcc runs")
    ap.add_argument("--scale-steps", type=int, default=100, help="steps of the scale bed's runs")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cells", type=int, default=5, help="fcc cells per side (4 n^3 particles)")
    ap.add_argument("--scale-particles", type=int, default=10000,
                    help="the scale bed's size (lammps_scale.py --particles)")
    ap.add_argument("--scale-workdir", type=Path, default=Path.home() / ".cache" / "vorotrack" / "lammps_scale")
    ap.add_argument("--plugin-dir", default=None,
                    help="run the wheel's lmp with LAMMPS_PLUGIN_PATH=DIR only (e.g. a build of lammps/)")
    ap.add_argument("--plugin-dirs", default=None,
                    help="LABEL=DIR,LABEL=DIR,...: builds side by side (each DIR as --plugin-dir)")
    ap.add_argument("--perf", action="store_true", help="also count the term's own CPU time with perf record")
    args = ap.parse_args(argv)
    if args.plugin_dirs and args.plugin_dir:
        ap.error("--plugin-dir and --plugin-dirs exclude each other")
    builds = [(None, args.plugin_dir)]
    if args.plugin_dirs:
        try:
            builds = [tuple(item.split("=", 1)) for item in args.plugin_dirs.split(",")]
        except ValueError:
            builds = []
        if len(builds) < 2 or any(len(b) != 2 or not b[0] for b in builds):
            ap.error(f"--plugin-dirs: expected LABEL=DIR,LABEL=DIR,..., got {args.plugin_dirs!r}")
        for label, d in builds:
            if not (Path(d) / "voronoitrackplugin.so").is_file():
                ap.error(f"--plugin-dirs {label}={d}: no voronoitrackplugin.so in that directory")
    if args.perf and shutil.which("perf") is None:
        ap.error("--perf: no perf on PATH")
    makers = {"die": die_configs, "scale": scale_configs, "fcc": fcc_configs}
    beds = [b.strip() for b in args.beds.split(",") if b.strip()]
    unknown = [b for b in beds if b not in makers]
    if unknown:
        ap.error(f"--beds: unknown {', '.join(unknown)}; choose from {', '.join(makers)}")
    args.scale_workdir.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="pressure_cost_"))
    args.perf_file = work / "perf.data" if args.perf else None
    per_build = []
    for label, plugin_dir in builds:
        launcher, env = lammps_die.lmp_cmd(plugin_dir)
        where = work / label if label else work
        where.mkdir(exist_ok=True)
        made = [c for b in beds for c in makers[b](args, env, launcher, where)]
        for c in made:
            c.name = f"{label}: {c.name}" if label else c.name
        per_build.append(made)
        print(f"# work directory {where}; lmp: {' '.join(launcher or _lammps.command())}"
              + (f" with LAMMPS_PLUGIN_PATH={env['LAMMPS_PLUGIN_PATH']}" if plugin_dir else ""), flush=True)
    # each configuration's builds one after the other
    configs = [c for same in zip(*per_build) for c in same]

    width = max(16, *(len(c.name) for c in configs))
    fix_s: dict = {}
    term_s: dict = {}
    cpu: dict = {}
    counters: dict = {}
    for rep in range(args.repeats):
        for c in configs:
            for with_p in ((False, True) if rep % 2 == 0 else (True, False)):
                before = resource.getrusage(resource.RUSAGE_CHILDREN)
                res = c.run(with_p)
                after = resource.getrusage(resource.RUSAGE_CHILDREN)
                rows = res.thermo()
                first, last = rows[0], rows[-1]
                c.particles = int(last["Atoms"])
                fix_s.setdefault((c.name, with_p), []).append(last[TIMER] - first[TIMER])
                cpu.setdefault((c.name, with_p), []).append(
                    (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime))
                counters[(c.name, with_p)] = (last[EXACT] - first[EXACT], last[WITH_P])
                print(f"  repeat {rep + 1} {c.name:{width}s} {'with' if with_p else 'w/o ':4s} fix "
                      f"{1e6 * fix_s[(c.name, with_p)][-1] / c.steps:9.2f} us/step", flush=True)
            if args.perf_file:    # an extra, untimed run with the term under perf record
                c.run(True, perf=True)
                term_s.setdefault(c.name, []).append(perf_seconds(args.perf_file))
                print(f"  repeat {rep + 1} {c.name:{width}s} perf: the term "
                      f"{1e9 * term_s[c.name][-1] / (c.particles * c.steps):9.1f} ns/particle-step", flush=True)

    print()
    print(f"1 rank, {args.repeats} repeats, medians; fix = the fix's own timer (fix_time) per step; "
          "added = (with - without) / (particles x steps)")
    print(f"{'configuration':<{width}} {'particles':>9} {'steps':>6} {'fix us/step w/o':>15} {'with':>9} "
          f"{'added ns/p-step':>15} {'ratio':>6} {'CPU-added ns':>12} {'exact upd. w/o, with':>21} "
          f"{'cells with p':>12}" + (f" {'perf: term ns/p-step':>20}" if term_s else ""))
    for c in configs:
        n = c.particles * c.steps
        f0, f1 = (statistics.median(fix_s[(c.name, p)]) for p in (False, True))
        c0, c1 = (statistics.median(cpu[(c.name, p)]) for p in (False, True))
        e0, e1 = counters[(c.name, False)][0], counters[(c.name, True)][0]
        print(f"{c.name:<{width}} {c.particles:>9d} {c.steps:>6d} {1e6 * f0 / c.steps:>15.1f} "
              f"{1e6 * f1 / c.steps:>9.1f} {(f1 - f0) * 1e9 / n:>15.1f} {f1 / f0:>6.3f} "
              f"{(c1 - c0) * 1e9 / n:>12.1f} {f'{e0:.0f}, {e1:.0f}':>21} {counters[(c.name, True)][1]:>12.0f}"
              + (f" {statistics.median(term_s[c.name]) * 1e9 / n:>20.1f}" if term_s else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
