"""Reading the model folders back: each model's force curve, the local solid fractions of
its cells at several bulk solid fractions, and the quantities of the report."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ... import _lammps
from .runner import D_PARTICLE, MODELS, RHO_SOLID

BOUNDED = 0                    # the fix's status of a bounded cell
SNAPSHOT_FRACTIONS = (0.6, 0.7, 0.8, 0.9, 0.95)   # bulk solid fractions of the distributions
SNAPSHOT_SLACK = 0.03          # a frame within this of a snapshot fraction stands for it


def read_results(out: Path) -> dict[str, dict]:
    """Every model folder's result.json in ``out``, in the order of MODELS."""
    found = {}
    for f in Path(out).glob("*/result.json"):
        r = json.loads(f.read_text())
        found[r["model"]] = r
    return {m: found[m] for m in MODELS if m in found}


def mixed_settings(results: dict[str, dict], out: Path, want: dict | None = None) -> str | None:
    """None when every model folder (and ``want``) has the same settings, else a message
    naming the folders of each setting."""
    groups: dict[str, list[str]] = {}
    if want is not None:
        groups.setdefault(json.dumps(want, sort_keys=True), []).append("this run")
    for name, r in results.items():
        groups.setdefault(json.dumps(r.get("settings"), sort_keys=True), []).append(str(Path(out) / name))
    if len(groups) <= 1:
        return None
    parts = [f"{', '.join(folders)}: {what}" for what, folders in groups.items()]
    return ("one report holds runs of one setting, but " + "; ".join(parts) +
            f".  Use another --out, or remove the other model folders of {out}")


def thermo(out: Path, model: str) -> dict[str, np.ndarray]:
    """A model's thermo rows as columns."""
    rows = json.loads((Path(out) / model / "thermo.json").read_text())
    return {k: np.array([r[k] for r in rows]) for k in rows[0]} if rows else {}


def frames(out: Path, model: str) -> list[_lammps.DumpFrame]:
    """A model's dump frames, then the frame of the step the run stopped at."""
    found = []
    for name in ("models.dump", "models_final.dump"):
        path = Path(out) / model / name
        if path.exists():
            found += _lammps.read_dump_frames(path)
    return found


def local_solid_fractions(frame: _lammps.DumpFrame, volume_key: str, status_key: str) -> np.ndarray:
    """phi_i = (m_i / rho_s) / V_i of the bounded cells: the true solid volume (from the mass,
    which MDR keeps while it enlarges the radius) over the Voronoi cell's volume."""
    ok = frame.column(status_key) == BOUNDED
    return (frame.column("mass")[ok] / RHO_SOLID) / frame.column(volume_key)[ok]


def summary(out: Path, model: str, result: dict, volume_key: str, status_key: str) -> dict:
    """The report's quantities of one model."""
    th = thermo(out, model)
    fr = frames(out, model)
    last = fr[-1] if fr else None
    phi_last = local_solid_fractions(last, volume_key, status_key) if last is not None else np.array([])
    step_phi = dict(zip(th["Step"].astype(int), th["v_phibulk"])) if th else {}
    snaps = []
    for target in SNAPSHOT_FRACTIONS:
        best = min(fr, key=lambda f: abs(step_phi.get(f.step, math.inf) - target), default=None)
        if best is not None and abs(step_phi.get(best.step, math.inf) - target) <= SNAPSHOT_SLACK:
            snaps.append({"target": target, "step": best.step, "phi_bulk": float(step_phi[best.step]),
                          "phi_local": local_solid_fractions(best, volume_key, status_key).tolist()})
    r0 = D_PARTICLE / 2
    radius_growth = float(last.column("radius").max() / r0 - 1.0) if last is not None else math.nan
    return {
        "model": model,
        "steps": result["steps"], "dt": result["dt"], "simulated_s": result["steps"] * result["dt"],
        "us_per_step": result["us_per_step"],
        "density_reached": float(th["v_phibulk"][-1]) if th else math.nan,
        "final_punch_force_N": float(th["v_fpunch"][-1]) if th else math.nan,
        "bounded_cells_final": int(phi_last.size),
        "share_phi_above_1": float(np.mean(phi_last > 1.0)) if phi_last.size else math.nan,
        "max_local_phi": float(phi_last.max()) if phi_last.size else math.nan,
        "mean_local_phi": float(phi_last.mean()) if phi_last.size else math.nan,
        "max_radius_growth": radius_growth,
        "snapshots": snaps,
    }
