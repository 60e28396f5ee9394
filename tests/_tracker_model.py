"""An independent numpy model of the tracker's update rules (SPEC §5, and the tolerance
rule) and the helpers that drive a tracker and the model side by side: shared by
test_tracker.py and test_tolerance_rule.py.

The model keeps, per cell, the exact volume and the gradient G0 of vorotrack.cell_geometry
at the last update and evaluates V0 + G0:(R - R0) with numpy; at exact updates the tracker
calls the same engine as cell_geometry, so its volume must be bitwise equal, and
approximate volumes differ only by the summation order (relative tolerance APPROX_RTOL).
"""
from __future__ import annotations

import math

import numpy as np

import vorotrack as vt
from _reference import cube, random_cell

APPROX_RTOL = 1e-14
CODE = {name: code for code, name in vt.EVALUATIONS.items()}
EXACT_CAUSES = ("new_cell", "contact_change", "threshold", "unbounded_reference", "every_step")
# evaluation name -> counter name
COUNTER_OF = {"new_cell": "new_cell", "contact_change": "contact_change", "threshold": "threshold",
              "unbounded": "unbounded_reference", "every_step": "every_step", "approximate": "approximate"}


# --------------------------------------------------------------------------- helpers

def stack(cells):
    """[(keys, R), ...] -> keys (N,), R (N, 3), offsets (m + 1,)."""
    if not cells:
        return np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros(1, np.int64)
    keys = np.concatenate([np.asarray(k, np.int64) for k, _ in cells])
    R = np.vstack([np.asarray(r, float) for _, r in cells])
    offsets = np.concatenate([[0], np.cumsum([len(k) for k, _ in cells])]).astype(np.int64)
    return keys, R, offsets


def one(tracker, keys, R, cell_id=0, **kw):
    """Step a single cell; returns (volume, evaluation name)."""
    v = tracker.step(np.asarray(keys, np.int64), R, [0, len(R)], cell_ids=[cell_id], **kw)
    return float(v[0]), vt.EVALUATIONS[int(tracker.last_evaluations[0])]


def unbounded_cell():
    """The unit cube without its -z face: every normal has n_z >= 0, so -z is a ray."""
    return cube()[:5].copy()


def same(a, b) -> bool:
    """Bitwise-equal float arrays (NaN == NaN, inf == inf)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and bool(np.all(a.view(np.int64) == b.view(np.int64)))


class Model:
    """SPEC §5 bookkeeping written independently: the reference of each cell is a map
    key -> (R0 row, G0 row) with V0 and the status, from cell_geometry at the update."""

    # The tolerance rule's limits (tracker.hpp, ToleranceRuleLimits), written out here.
    MIN_FACTOR, MAX_FACTOR, MAX_THRESHOLD, VOLUME_GUARD = 0.2, 2.0, 0.1, 2.0
    # An open cell has a recession direction when its cone's margin exceeds this
    # (tracker.hpp, OpenCellLimits::min_margin).
    OPEN_MARGIN = 1e-6

    def __init__(self, epsilon, r0, mode="approx", rule="paper", tol=None):
        self.eps, self.r0, self.mode, self.rule, self.tol = epsilon, r0, mode, rule, tol
        self.thresholds = []  # per cell of the last step: the rule's threshold after it
        self.guard_updates = 0  # tolerance rule: updates by |G0:dR| / V0 alone
        self.ref = {}
        self.records = []  # (step, cell_id, V0, V_exact, V_approx)
        self.counts = {name: 0 for name in COUNTER_OF.values()}
        self.counts["unbounded"] = 0
        self.steps = 0

    def remove(self, cell_id):
        self.ref.pop(cell_id, None)

    @staticmethod
    def recession_margin(R) -> float:
        """The largest rho with n_k . u + rho <= 0 for the unit normals of R's rows and
        +-u_l + rho <= 1 (a ball of radius rho around a recession direction u, inside the
        box): scipy's LP solver, independent of the tracker's simplex."""
        from scipy.optimize import linprog

        R = np.asarray(R, float)
        norms = np.linalg.norm(R, axis=1)
        n = R[norms > 0] / norms[norms > 0, None]
        box = np.vstack([np.eye(3), -np.eye(3)])
        A = np.hstack([np.vstack([n, box]), np.ones((len(n) + 6, 1))])
        b = np.concatenate([np.zeros(len(n)), np.ones(6)])
        res = linprog([0, 0, 0, -1], A_ub=A, b_ub=b, bounds=[(-1, 1)] * 3 + [(None, None)], method="highs")
        return -res.fun if res.status == 0 else 0.0

    def step(self, cells, ids, r0=None, observed=None):
        """Returns the expected volumes and evaluation names of one tracker step.

        An open reference with a recession direction (margin > OPEN_MARGIN) is recomputed
        when the direction fails; which direction the tracker keeps is its own choice (the
        LP has many optima), so there the model takes the tracker's `observed` evaluation
        name, and checks it: "approximate" (still open, not recomputed) only while the cell
        is open, "unbounded" (recomputed) whenever it has closed."""
        vols, whys = [], []
        self.thresholds = []
        for c, (keys, R) in enumerate(cells):
            cid = int(ids[c])
            rr = self.r0 if r0 is None else float(np.broadcast_to(r0, (len(cells),))[c])
            ref = self.ref.get(cid)
            V_approx = None
            if ref is None:
                why = "new_cell"
            elif self.mode == "exact":
                why = "every_step"
            elif len(keys) != len(ref["pos"]) or set(int(k) for k in keys) != set(ref["pos"]):
                why = "contact_change"
            elif ref["status"] == "unbounded" and ref["recession"]:
                still_open = not math.isfinite(vt.cell_geometry(R).volume)
                seen = observed[c] if observed is not None else "approximate"
                why = (seen if seen in ("approximate", "unbounded") else "approximate") if still_open else "unbounded"
                V_approx = ref["V0"]
                if why == "approximate":
                    self.counts["unbounded"] += 1
            elif ref["status"] != "bounded":
                # an open reference stays open while the rows move less than eps r0 (E34)
                idx = [ref["pos"][int(k)] for k in keys]
                moved = self._passed(R - ref["R0"][idx], ref, rr)
                why = "unbounded" if moved else "approximate"
                V_approx = ref["V0"]
                if not moved and not math.isfinite(V_approx):
                    self.counts["unbounded"] += 1
            else:
                idx = [ref["pos"][int(k)] for k in keys]
                dR = R - ref["R0"][idx]
                V_approx = ref["V0"] + float(np.sum(ref["G0"][idx] * dR))  # SPEC (E33)
                volume_moved = self.rule == "tolerance" and \
                    abs(V_approx - ref["V0"]) > self.VOLUME_GUARD * math.sqrt(self.tol) * ref["V0"]
                moved = self._passed(dR, ref, rr)                     # (E34), or ||dR||_F > Delta
                self.guard_updates += volume_moved and not moved
                why = "threshold" if moved or volume_moved else "approximate"
            if why == "approximate":
                vols.append(V_approx)
            else:
                geo = vt.cell_geometry(R)
                if why == "threshold":
                    self.records.append((self.steps, cid, ref["V0"], geo.volume, V_approx))
                delta = self._next_threshold(why, R, ref, geo, keys, rr) if self.rule == "tolerance" else None
                self.ref[cid] = ref = {"pos": {int(k): i for i, k in enumerate(keys)}, "R0": R.copy(),
                                       "G0": geo.gradient.copy(), "V0": geo.volume, "status": geo.status,
                                       "delta": delta,
                                       "recession": geo.status == "unbounded" and
                                       self.recession_margin(R) > self.OPEN_MARGIN}
                if not math.isfinite(geo.volume):
                    self.counts["unbounded"] += 1
                vols.append(geo.volume)
            whys.append(why)
            self.thresholds.append(self.eps * rr if self.rule == "paper" else ref["delta"])
            self.counts[COUNTER_OF[why]] += 1
        self.steps += 1
        return np.array(vols), whys

    def _passed(self, dR, ref, rr) -> bool:
        if self.rule == "paper":
            return np.max(np.abs(dR)) > self.eps * rr              # SPEC (E34)
        return np.linalg.norm(dR) > ref["delta"]                   # ||dR||_F > Delta

    def _next_threshold(self, why, R, ref, geo, keys, rr) -> float:
        """Delta after an exact update (the tolerance rule): r0 sqrt(tol) unless a bounded threshold
        update, then d clip(sqrt(tol / e), 0.2, 2) with e = d |G1 - G0| / (2 V1), <= 0.1 r0."""
        if why != "threshold" or geo.status != "bounded" or not geo.volume > 0:
            return rr * math.sqrt(self.tol)
        idx = [ref["pos"][int(k)] for k in keys]
        d = float(np.linalg.norm(R - ref["R0"][idx]))
        e = d * float(np.linalg.norm(geo.gradient - ref["G0"][idx])) / (2 * geo.volume)
        factor = self.MAX_FACTOR if e == 0 else min(self.MAX_FACTOR, max(self.MIN_FACTOR, math.sqrt(self.tol / e)))
        return min(d * factor, self.MAX_THRESHOLD * rr)


def check_step(tracker, model, cells, ids, r0=None, **kw):
    """Step tracker and model on the same cells and compare volume by volume."""
    keys, R, offsets = stack(cells)
    got = tracker.step(keys, R, offsets, cell_ids=ids, r0=r0, **kw)
    names = [vt.EVALUATIONS[int(e)] for e in tracker.last_evaluations]
    want, whys = model.step(cells, ids, r0, observed=names)
    assert names == whys
    for c, why in enumerate(whys):
        if why == "approximate" and not math.isfinite(want[c]):  # an open cell stays open
            assert same(got[c], want[c]), f"cell {ids[c]}: {got[c]!r} != {want[c]!r}"
        elif why == "approximate":
            assert abs(got[c] - want[c]) <= APPROX_RTOL * abs(want[c]), \
                f"cell {ids[c]}: approximate volume {got[c]!r}, numpy V0 + G0:dR = {want[c]!r}"
        else:
            assert same(got[c], want[c]), \
                f"cell {ids[c]} ({why}): tracker {got[c]!r} != cell_geometry {want[c]!r}"
    return got, whys


def check_records(tracker, model):
    rec = tracker.update_errors
    assert len(rec) == len(model.records)
    if not model.records:
        return
    step, cid, V0, Ve, Va = (np.array(col) for col in zip(*model.records))
    np.testing.assert_array_equal(rec.step, step)
    np.testing.assert_array_equal(rec.cell_id, cid)
    assert same(rec.V0, V0) and same(rec.V_exact, Ve)
    np.testing.assert_allclose(rec.V_approx, Va, rtol=APPROX_RTOL, atol=0)


def check_counters(tracker, model):
    c = tracker.counters
    for name, value in model.counts.items():
        assert c[name] == value, f"counter {name}: {c[name]} != {value}"
    assert c["exact"] == sum(c[k] for k in EXACT_CAUSES)
    assert c["steps"] == model.steps


def _cell_id(cid):
    """Mix small ids (flat table), negative and huge ids (hash map)."""
    return (cid, -1 - cid, 2**40 + cid)[cid % 3]


def trajectory(seed, m, steps, unbounded_fraction=0.04, jitter=(1e-4, 3e-4, 7e-4), new_per_step=3,
               skip_fraction=0.1):
    """A DEM-like sequence of steps: random walks of the rows, contacts added, removed and
    replaced, rows reordered, cells skipped for a step, new cells appearing; the cells of a
    step come in random order.  Returns a list of (cells [(keys, R)], ids)."""
    rng = np.random.default_rng(seed)
    state = {}
    fresh = iter(range(10**6, 10**7))

    def new_cell(cid):
        n = int(rng.integers(6, 17))
        R = random_cell(rng, n)
        if rng.random() < unbounded_fraction:
            # open: a cone (a recession direction with a margin) or a prism open along z
            # (none: followed by the threshold)
            R[:, 2] = np.abs(R[:, 2]) if rng.random() < 0.5 else 0.0
        state[cid] = (rng.permutation(10 * n)[:n].astype(np.int64), R)

    for cid in range(m):
        new_cell(cid)
    out = []
    for s in range(steps):
        if s:
            for cid in list(state):
                keys, R = state[cid]
                u = rng.random()
                if u < 0.72:
                    R = R + rng.uniform(-1, 1, R.shape) * jitter[rng.integers(len(jitter))]
                elif u < 0.78:
                    d = rng.normal(size=3)
                    keys = np.append(keys, next(fresh))
                    R = np.vstack([R, d / np.linalg.norm(d) * rng.uniform(0.5, 1.5)])
                elif u < 0.84 and len(keys) > 5:
                    j = rng.integers(len(keys))
                    keys, R = np.delete(keys, j), np.delete(R, j, axis=0)
                elif u < 0.90:
                    keys = keys.copy()
                    keys[rng.integers(len(keys))] = next(fresh)
                else:
                    p = rng.permutation(len(keys))
                    keys, R = keys[p], R[p] + rng.uniform(-1e-4, 1e-4, R.shape)
                state[cid] = (keys, R)
            for _ in range(new_per_step):
                new_cell(max(state) + 1)
        cids = [c for c in rng.permutation(sorted(state)) if s == 0 or rng.random() >= skip_fraction]
        out.append(([state[c] for c in cids], np.array([_cell_id(int(c)) for c in cids], np.int64)))
    return out



def run_steps(tracker, steps, threads=1):
    vols, evals = [], []
    for cells, ids in steps:
        vols.append(tracker.step(*stack(cells), cell_ids=ids, threads=threads))
        evals.append(tracker.last_evaluations.copy())
    return vols, evals


