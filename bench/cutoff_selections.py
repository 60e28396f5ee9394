"""Cutoff mode's tracked rows: selections per cell-step, exact updates and errors on a dense
random packing moving in small steps.

    python bench/cutoff_selections.py [--n 1000] [--steps 300] [--baseline PATH] [--json FILE]

The packing: N random points in a periodic cube, radii U[0.45, 0.55], relaxed by soft-sphere
repulsion until no two overlap by more than 1 % (phi = 0.6).  The trajectory: every particle
drifts with its own constant velocity (normal, 1e-4 per component per step), so the rows
move by ~1e-4 per step.  TrackedParticles(neighbors="cutoff", cutoff=D, epsilon=1e-3)
tracks it; the script prints selections per cell-step, the selections that gained a row
(candidate_faces), the exact updates by cause, and max |eps_V| against ParticleCells (the
complete cells of the same positions) every --check steps.

With --baseline PATH (a directory holding another build of the package, e.g.
`pip install --no-deps --target PATH .` at an earlier revision) the same trajectory (same
seed, same numpy) also runs there, in a subprocess, and both are printed side by side.  The
counts are deterministic; the seconds (time in TrackedParticles.step, one run each) are
not: the machine is shared and noisy."""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np


def packing(n, phi, seed):
    """Relaxed random packing: positions (n x 3), radii, box length."""
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
    a = rng.uniform(0.45, 0.55, n)
    L = float((np.sum(4.0 / 3.0 * np.pi * a**3) / phi) ** (1.0 / 3.0))
    x = rng.uniform(0.0, L, (n, 3))
    for _ in range(2000):
        tree = cKDTree(np.mod(x, L), boxsize=L)
        pairs = tree.query_pairs(2.0 * a.max(), output_type="ndarray")
        d = x[pairs[:, 1]] - x[pairs[:, 0]]
        d -= L * np.round(d / L)
        dist = np.linalg.norm(d, axis=1)
        overlap = a[pairs[:, 0]] + a[pairs[:, 1]] - dist
        hit = overlap > 0.0
        if not np.any(overlap > 0.01 * (a[pairs[:, 0]] + a[pairs[:, 1]])):
            break
        push = (0.5 * overlap[hit] / dist[hit])[:, None] * d[hit]
        np.add.at(x, pairs[hit, 0], -push)
        np.add.at(x, pairs[hit, 1], push)
    return np.mod(x, L), a, L


def run(args):
    import vorotrack as vt

    x0, a, L = packing(args.n, args.phi, args.seed)
    v = np.random.default_rng(args.seed + 1).normal(0.0, args.drift, x0.shape)
    box = vt.Box(L)
    tp = vt.TrackedParticles(neighbors="cutoff", cutoff=args.cutoff, epsilon=args.epsilon)
    worst, spent, incomplete = 0.0, 0.0, 0
    for s in range(args.steps):
        x = np.mod(x0 + s * v, L)
        t0 = time.perf_counter()
        out = tp.step(x, a, box=box, step=s)
        spent += time.perf_counter() - t0
        incomplete += int(np.sum(out.status == 5))
        if s % args.check == args.check - 1:
            ref = vt.ParticleCells(x, a, box=box, faces=False, derivatives=False).volumes
            ok = out.status == 0
            worst = max(worst, float(np.max(np.abs(out.volume[ok] - ref[ok]) / ref[ok])))
    c = tp.counters
    cell_steps = args.n * args.steps
    return {"version": getattr(vt, "__file__", "?"), "cell_steps": cell_steps,
            "selections": c["selections"], "candidate_faces": c.get("candidate_faces", float("nan")),
            "new_cell": c["new_cell"], "contact_change": c["contact_change"],
            "threshold_updates": c["threshold_updates"], "open_reference": c["open_reference"],
            "approximate": c["approximate"], "incomplete_cell_steps": incomplete,
            "max_eps_v_vs_exact": worst, "seconds_in_step": spent}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=1000)
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--phi", type=float, default=0.6)
    p.add_argument("--cutoff", type=float, default=2.0)
    p.add_argument("--epsilon", type=float, default=1e-3)
    p.add_argument("--drift", type=float, default=1e-4)
    p.add_argument("--check", type=int, default=50)
    p.add_argument("--seed", type=int, default=4)
    p.add_argument("--baseline", help="a directory holding another build of vorotrack (run beside)")
    p.add_argument("--json", help="write the results here")
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.worker:
        print(json.dumps(run(args)))
        return
    results = {"this": run(args)}
    if args.baseline:
        argv = [sys.executable, __file__, "--worker"] + [f"--{k}={getattr(args, k)}" for k in
                                                        ("n", "steps", "phi", "cutoff", "epsilon", "drift",
                                                         "check", "seed")]
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([args.baseline, os.environ.get("PYTHONPATH", "")]))
        out = subprocess.run(argv, env=env, capture_output=True, text=True, check=True)
        results["baseline"] = json.loads(out.stdout.strip().splitlines()[-1])
    names = list(results)
    print(f"dense random packing: N = {args.n}, phi = {args.phi}, {args.steps} steps, drift {args.drift}/step, "
          f"cutoff {args.cutoff}, epsilon {args.epsilon}")
    print(f"{'':28s}" + "".join(f"{n:>16s}" for n in names))
    for key in results["this"]:
        if key == "version":
            continue
        row = [results[n][key] for n in names]
        fmt = (lambda v: f"{v:16.3g}") if isinstance(row[0], float) else (lambda v: f"{v:16,d}" if isinstance(v, int) else f"{v:16.6g}")
        print(f"{key:28s}" + "".join(fmt(v) for v in row))
    per = [results[n]["selections"] / results[n]["cell_steps"] for n in names]
    print(f"{'selections per cell-step':28s}" + "".join(f"{v:16.4f}" for v in per))
    exact = [sum(results[n][k] for k in ("new_cell", "contact_change", "threshold_updates", "open_reference"))
             / results[n]["cell_steps"] for n in names]
    print(f"{'exact updates per cell-step':28s}" + "".join(f"{v:16.4f}" for v in exact))
    for n in names:
        print(f"  {n}: {results[n]['version']}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=1)


if __name__ == "__main__":
    main()
