"""Running the paper's die to full density with each contact model on LAMMPS
(``data/compact/in.die_models``), one model per folder with a record of what made it."""
from __future__ import annotations

import json
import math
import shutil
import time
from pathlib import Path

from ... import __version__
from ... import _lammps

DATA = Path(__file__).resolve().parents[2] / "data" / "compact"
DECK = DATA / "in.die_models"
MODELS = ("linear", "pressure", "mdr")
DESCRIBE = {
    "linear": "the paper's linear spring-dashpot contacts",
    "pressure": "the same contacts plus the cell-pressure term of fix voronoi/track",
    "mdr": "LAMMPS's mechanically derived contact model (MDR)",
}

# The die (the paper's case): 100 spheres of d = 1 mm and 1450 kg/m^3, die radius 2.5 mm.
N_PARTICLES = 100
D_PARTICLE = 1.0e-3
RHO_SOLID = 1450.0
R_DIE = 2.5e-3
# The linear model's contact stiffness (die_contacts.lmp): 100 N/mm.
K_CONTACT = 1.0e5
DT_LINEAR = 1.38e-7            # the paper's time step
PUNCH_WALL = 2                 # the upper punch's place among the fix's walls (die, floor, punch)

# The cell-pressure term: K with the stiffness of a contact, K d = k_n (a cell of size d
# pressed by delta V = d^2 delta x gains p d^2 = K d delta x), and phi_c where contacts stop
# being independent (relative density ~0.85).
DEFAULT_K = K_CONTACT / D_PARTICLE
DEFAULT_PHI_C = 0.85

# MDR: E so that its elastic contact stiffness 2 E* a (E* = E / (2 (1 - nu^2)), contact
# radius a = sqrt(R* delta), R* = d / 4) equals 100 N/mm at an overlap of 1 % of d; nu of
# a typical pharmaceutical solid; the yield stress is not set by the paper's material (the
# linear model has none): 20 MPa, the punch pressure the linear model needs for a solid
# fraction of 0.95 (450 N on the 19.6 mm^2 punch), so that both flow in one pressure range.
MDR_NU = 0.3
MDR_OVERLAP = 0.01             # overlap (in d) at which the stiffnesses are matched
MDR_YIELD = 2.0e7
MDR_SURFACE_ENERGY = 0.0       # no adhesion: the linear model has none
MDR_PSI_B = 0.5                # LAMMPS's documented example value
MDR_RESTITUTION = 0.3723       # the linear model's coefficient of restitution
MDR_DT_FACTOR = 0.08           # LAMMPS's conservative MDR time step: 0.08 sqrt(m / (kappa R))


def mdr_modulus(nu: float = MDR_NU) -> float:
    """Young's modulus whose MDR elastic contact stiffness equals the linear model's at an
    overlap of MDR_OVERLAP d."""
    a = math.sqrt(D_PARTICLE / 4 * MDR_OVERLAP * D_PARTICLE)
    return K_CONTACT * (1 - nu * nu) / a


def mdr_time_step(E: float, nu: float) -> float:
    """LAMMPS's conservative MDR time step 0.08 sqrt(m / (kappa R)), kappa = E / (3 (1 - 2 nu)),
    capped at the paper's step."""
    m = RHO_SOLID * math.pi * D_PARTICLE ** 3 / 6
    kappa = E / (3 * (1 - 2 * nu)) if nu < 0.5 else math.inf
    return min(DT_LINEAR, MDR_DT_FACTOR * math.sqrt(m / (kappa * D_PARTICLE / 2)))


# The stroke: the paper's 5 mm/s; --quick presses 100 times faster (0.5 m/s: the punch
# crosses a particle in 2 ms, still slow beside the contacts' ~10 us period, but the bed
# is no longer quasi-static: the report says so).
SPEED = 5e-3
QUICK_SPEED = 0.5
TARGET = 0.95
THERMO_ROWS = 400              # thermo rows per run (the force curve)
DUMP_FRAMES = 40               # dump frames per run (solid-fraction distributions)
HALT_CHECKS = 4000             # how often per run the stop condition is tested


STROKE_MARGIN = 1.2            # steps planned beyond the target's (the run stops at the target)


def punch_start(bed: Path = DATA / "die_bed.data") -> float:
    """The upper punch's start height over the shipped bed (in.die_models: the highest
    sphere's top), from the bed's Atoms section (id type diameter density x y z)."""
    lines = bed.read_text().splitlines()
    k = next(i for i, line in enumerate(lines) if line.startswith("Atoms"))
    top = -math.inf
    for line in lines[k + 1:]:
        f = line.split()
        if not f:
            if top > -math.inf:
                break
            continue
        top = max(top, float(f[6]) + float(f[2]) / 2)
    return top


def stroke_steps(speed: float, dt: float, target: float) -> int:
    """Steps for the punch to bring the shipped bed's bulk solid fraction to `target`
    (STROKE_MARGIN to spare; the run stops at the target)."""
    solid = N_PARTICLES * math.pi * D_PARTICLE ** 3 / 6
    z_target = solid / (math.pi * R_DIE ** 2 * target)
    return int(math.ceil(STROKE_MARGIN * max(punch_start() - z_target, 0.0) / (speed * dt)))


def model_variables(model: str, speed: float, target: float, K: float, phi_c: float,
                    mdr: dict) -> dict:
    """The -var values of in.die_models for one model."""
    if model not in MODELS:
        raise ValueError(f"unknown model {model!r} (one of {', '.join(MODELS)})")
    from vorotrack_lammps import reference

    dt = mdr_time_step(mdr["E"], mdr["nu"]) if model == "mdr" else DT_LINEAR
    n = stroke_steps(speed, dt, target)
    thermo_every = max(1, n // THERMO_ROWS)
    v = {"model": model, "datadir": str(DATA), "dt": repr(dt), "speed": repr(speed), "maxsteps": n,
         "target": repr(target), "thermoevery": thermo_every,
         "haltevery": max(1, n // HALT_CHECKS),
         "dumpevery": thermo_every * max(1, THERMO_ROWS // DUMP_FRAMES),
         "K": repr(K), "phic": repr(phi_c), "rhos": repr(RHO_SOLID),
         "vtthermo": " ".join(reference("vt", k) for k in ("exact_updates", "open_cells")),
         "vtdump": " ".join(reference("vt", k) for k in ("volume", "status"))}
    if model == "pressure":
        # the term's reaction on the upper punch: z of wall 2 (the deck's walls: die, floor, punch)
        from vorotrack_lammps import wall_reaction_reference

        v["fpressure"] = wall_reaction_reference("vt", PUNCH_WALL, 2)
    if model == "mdr":
        v.update({"E": repr(mdr["E"]), "nu": repr(mdr["nu"]), "Y": repr(mdr["Y"]),
                  "gamma": repr(MDR_SURFACE_ENERGY), "psib": repr(MDR_PSI_B),
                  "cor": repr(MDR_RESTITUTION)})
    return v


def settings(models, speed: float, target: float, K: float, phi_c: float, mdr: dict, np_: int,
             quick: bool) -> dict:
    """What every model folder of one report must share (recorded in each result.json)."""
    return {"speed": speed, "target": target, "K": K, "phi_c": phi_c, "mdr": dict(mdr), "np": np_,
            "quick": bool(quick), "version": __version__}


def run_model(out: Path, model: str, common: dict) -> dict:
    """Run one model in ``out/model/`` (emptied first); write result.json; return it."""
    mdir = out / model
    if mdir.exists():
        shutil.rmtree(mdir)
    mdir.mkdir(parents=True)
    variables = model_variables(model, common["speed"], common["target"], common["K"], common["phi_c"],
                                common["mdr"])
    t0 = time.perf_counter()
    lmp = _lammps.run(DECK, mdir, variables, common["np"], log="lammps.out",
                      progress_steps=int(variables["maxsteps"]), desc=model)
    wall = time.perf_counter() - t0
    # the stroke's run, not the closing `run 0` (in.die_models)
    loop, steps = max(_lammps.loop_times(lmp.stdout), key=lambda ts: ts[1], default=(0.0, 0))
    if steps == 0:
        raise _lammps.LammpsError(f"{mdir}: the stroke ran no step (see {mdir / 'lammps.out'})")
    rows = lmp.thermo()
    (mdir / "thermo.json").write_text(json.dumps(rows))
    res = {"model": model, "settings": common, "variables": variables, "steps": steps,
           "dt": float(variables["dt"]), "loop_time_s": loop, "process_time_s": wall,
           "us_per_step": 1e6 * loop / max(steps, 1)}
    (mdir / "result.json").write_text(json.dumps(res, indent=1))
    return res
