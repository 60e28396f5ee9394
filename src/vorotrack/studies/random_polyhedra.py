"""The paper's random-polyhedra study (its Figs. 3 and 4), protocol of SPEC §6.

Cells of n rows r_k = |r_k| n_k with directions at least phi_min apart (SPEC E38),
|r_k| ~ U[r0 - delta_max/2, r0] (E39), kept when bounded with V <= 1.5 V_p (E40), are
perturbed by Delta R_kl ~ U[-rho, rho] (E41); the relative error of the linear
approximation, eps = (V0 + G0:dR - V)/V (E35), is summarised per n and rho and fitted
by C(rho)/n^1.5 with C = c (rho/r0)^2 (E42).  Lengths are in units of d0 = 1 (r0 = 1/2).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .. import cell_geometries, cell_volumes
from .._tracker import VolumeTracker

R0 = 0.5  # particle radius (d0 = 1)
#: A paper-rule threshold no perturbation of the study reaches (eps r0 >> |dR|): the timed
#: tracker steps are all approximate.
NEVER_UPDATE_EPSILON = 1e9


def phi_min(delta_ratio: float) -> float:
    """Smallest angle between two contact vectors, SPEC (E38), in radians."""
    return 2.0 * math.asin((1.0 - delta_ratio) / 2.0)


@dataclass
class Generator:
    """Random polyhedra of SPEC §6 (directions by random sequential addition).

    ``uniform_directions=False`` follows the paper's wording (normalised U[-1,1]^3 draws,
    which crowd toward the cube diagonals); ``True`` draws uniformly on the sphere.  A
    direction set that cannot take another direction after ``max_tries`` consecutive
    rejections is jammed and restarted from scratch (SPEC §6, our choice).
    """

    n: int
    rng: np.random.Generator
    delta_ratio: float = 0.2
    uniform_directions: bool = False
    max_tries: int = 2000
    max_restarts: int = 100000
    candidates: int = 0      # complete direction sets tried (bounded or not)
    restarts: int = 0        # jammed sets thrown away
    accepted: int = 0        # candidates that passed the filter (E40)

    def __post_init__(self):
        self.cos_min = math.cos(phi_min(self.delta_ratio))
        self.delta_max = self.delta_ratio * 2 * R0

    def _proposals(self, count: int) -> np.ndarray:
        if self.uniform_directions:
            v = self.rng.normal(size=(count, 3))
        else:
            v = self.rng.uniform(-1.0, 1.0, size=(count, 3))
        norm = np.linalg.norm(v, axis=1)
        v = v[norm > 0]
        return v / norm[norm > 0, None]

    def directions(self) -> np.ndarray:
        """n unit vectors, pairwise at least phi_min apart."""
        while True:
            accepted = np.empty((self.n, 3))
            count, tries = 0, 0
            pool = self._proposals(256)
            ok = np.ones(len(pool), bool)
            while count < self.n and tries <= self.max_tries:
                hits = np.flatnonzero(ok)
                if hits.size == 0:
                    tries += len(pool)
                    pool = self._proposals(256)
                    ok = (pool @ accepted[:count].T <= self.cos_min).all(axis=1) if count else np.ones(len(pool), bool)
                    continue
                i = int(hits[0])
                tries += i
                if tries > self.max_tries:
                    break
                accepted[count] = pool[i]
                count += 1
                tries = 0
                pool, ok = pool[i + 1:], ok[i + 1:] & (pool[i + 1:] @ pool[i] <= self.cos_min)
            if count == self.n:
                return accepted
            self.restarts += 1
            if self.restarts > self.max_restarts:
                raise RuntimeError(f"n = {self.n}: random sequential addition jammed {self.restarts} times; "
                                   f"{self.n} directions at least {math.degrees(math.acos(self.cos_min)):.2f} deg apart "
                                   "are (nearly) impossible")

    def polyhedra(self, count: int, batch: int = 256) -> np.ndarray:
        """``count`` accepted polyhedra as an array (count, n, 3), SPEC (E39), (E40)."""
        vp = 4.0 / 3.0 * math.pi * R0**3
        out = []
        while len(out) < count:
            dirs = np.stack([self.directions() for _ in range(batch)])
            mags = self.rng.uniform(R0 - self.delta_max / 2, R0, size=(batch, self.n, 1))
            R = dirs * mags
            vols = cell_volumes(R.reshape(-1, 3), np.arange(batch + 1) * self.n)
            keep = np.isfinite(vols) & (vols <= 1.5 * vp)
            self.candidates += batch
            self.accepted += int(keep.sum())
            out.extend(R[keep])
        return np.stack(out[:count])


@dataclass
class StudyConfig:
    n_values: tuple = tuple(range(6, 15))
    polyhedra: int = 1000
    perturbations: int = 1000
    rho_ratios: tuple = (0.01, 0.02, 0.03, 0.04, 0.05)
    delta_ratio: float = 0.2
    uniform_directions: bool = False
    seed: int = 2024
    threads: int | None = None
    engine: str = "auto"                  # computes the error statistics
    engines: tuple = ("lasserre", "clip")  # timed for Fig. 4
    timing_cells: int = 20000
    timing_repeats: int = 5


@dataclass
class StudyResult:
    config: StudyConfig
    rows: list = field(default_factory=list)        # one dict per (n, rho)
    acceptance: dict = field(default_factory=dict)  # n -> dict
    timing: list = field(default_factory=list)      # one dict per (engine, n)
    fits: dict = field(default_factory=dict)
    seconds: float = 0.0


def _errors(R: np.ndarray, rho: float, perturbations: int, rng, threads, engine: str):
    """|eps| of every perturbation of every polyhedron in R (p, n, 3) at one rho."""
    p, n, _ = R.shape
    geo = cell_geometries(R.reshape(-1, 3), np.arange(p + 1) * n, engine=engine, threads=threads)
    V0, G0 = geo.volumes, geo.gradient.reshape(p, n, 3)
    out = np.empty((p, perturbations))
    chunk = max(1, 20000 // (n * perturbations) or 1)
    for a in range(0, p, chunk):
        b = min(p, a + chunk)
        dR = rng.uniform(-rho, rho, size=(b - a, perturbations, n, 3))
        Rp = R[a:b, None] + dR
        V = cell_volumes(Rp.reshape(-1, 3), np.arange((b - a) * perturbations + 1) * n,
                         engine=engine, threads=threads).reshape(b - a, perturbations)
        Vapprox = V0[a:b, None] + np.einsum("pkl,pqkl->pq", G0[a:b], dR)
        out[a:b] = np.abs(Vapprox - V) / V  # SPEC (E35)
    return out


def _median_time(fn, repeats: int) -> float:
    """Median thread-CPU seconds of fn() (the timed calls run single-threaded in this
    thread, so other load on a shared machine does not count)."""
    times = []
    for _ in range(repeats):
        t0 = time.thread_time()
        fn()
        times.append(time.thread_time() - t0)
    return float(np.median(times))


def time_engines(R: np.ndarray, rho: float, engine: str, cells: int, repeats: int, rng) -> dict:
    """Seconds per cell, single-threaded, inside one C++ batch call each: exact volume,
    exact volume + gradient, and the tracker's approximate update (SPEC E33)."""
    p, n, _ = R.shape
    reps = max(1, -(-cells // p))
    base = np.tile(R, (reps, 1, 1))[:cells]
    m = len(base)
    Rp = (base + rng.uniform(-rho, rho, size=base.shape)).reshape(-1, 3)
    offsets = np.arange(m + 1) * n
    keys = np.tile(np.arange(n, dtype=np.int64), m)
    t_exact = _median_time(lambda: cell_volumes(Rp, offsets, engine=engine, threads=1), repeats)
    t_full = _median_time(lambda: cell_geometries(Rp, offsets, engine=engine, threads=1), repeats)
    tracker = VolumeTracker(epsilon=NEVER_UPDATE_EPSILON, r0=R0, engine=engine)  # every later step approximate
    tracker.step(keys, base.reshape(-1, 3), offsets)
    t_approx = _median_time(lambda: tracker.step(keys, Rp, offsets, threads=1), repeats)
    assert tracker.counters["exact"] == m, "timing of the approximate path hit exact updates"
    return {"engine": engine, "n": n, "cells": m, "exact_s": t_exact / m, "full_s": t_full / m,
            "approx_s": t_approx / m}


def fit_results(rows: list, rho_ratios) -> dict:
    """SPEC (E42): mean|eps| = C(rho)/n^1.5 per rho (and the free exponent), then
    C = c (rho/r0)^2 (and the free exponent of C)."""
    fits = {"per_rho": {}}
    Cs, rhos = [], []
    for rr in rho_ratios:
        sel = [r for r in rows if r["rho_ratio"] == rr]
        n = np.array([r["n"] for r in sel], float)
        mean = np.array([r["mean_abs_eps"] for r in sel])
        logC = float(np.mean(np.log(mean) + 1.5 * np.log(n)))
        if len(set(n)) > 1:
            slope, intercept = np.polyfit(np.log(n), np.log(mean), 1)
        else:  # one n: no exponent can be fitted
            slope, intercept = float("nan"), float("nan")
        fits["per_rho"][str(rr)] = {"C": math.exp(logC), "free_exponent": float(-slope),
                                    "free_C": float(math.exp(intercept))}
        Cs.append(math.exp(logC))
        rhos.append(rr)
    Cs, rhos = np.array(Cs), np.array(rhos)
    x = rhos**2
    c = float(np.sum(Cs * x) / np.sum(x * x))  # least squares through the origin
    if len(rhos) > 1:
        expo, _ = np.polyfit(np.log(rhos), np.log(Cs), 1)
    else:
        expo = float("nan")
    fits["c"] = c
    fits["C_exponent_in_rho"] = float(expo)
    if rows:
        n_all = np.array([r["n"] for r in rows], float)
        scaled = np.array([r["mean_abs_eps"] / r["rho_ratio"] ** 2 for r in rows])
        slope, _ = np.polyfit(np.log(n_all), np.log(scaled), 1) if len(set(n_all)) > 1 else (float("nan"), 0)
        fits["n_exponent"] = float(-slope)
    return fits


def run_study(config: StudyConfig, progress=None) -> StudyResult:
    """Run the study; ``progress`` is an optional callable(advance: int) for a progress bar."""
    t0 = time.perf_counter()
    root = np.random.default_rng(config.seed)
    result = StudyResult(config)
    for n in config.n_values:
        gen_rng, pert_rng = (np.random.default_rng(s) for s in root.integers(0, 2**63, size=2))
        gen = Generator(n, gen_rng, config.delta_ratio, config.uniform_directions)
        R = gen.polyhedra(config.polyhedra)
        result.acceptance[n] = {"n": n, "polyhedra": len(R), "accepted": gen.accepted, "candidates": gen.candidates,
                                "acceptance_rate": gen.accepted / gen.candidates if gen.candidates else float("nan"),
                                "jam_restarts": gen.restarts}
        for rr in config.rho_ratios:
            rho = rr * R0
            eps = _errors(R, rho, config.perturbations, pert_rng, config.threads, config.engine)
            flat = eps.ravel()
            # Perturbations of one polyhedron are correlated: the standard error of the mean
            # comes from the per-polyhedron means (clustered by polyhedron).
            per_polyhedron = eps.mean(axis=1)
            sem = per_polyhedron.std(ddof=1) / math.sqrt(len(per_polyhedron)) if len(per_polyhedron) > 1 else float("nan")
            result.rows.append({"n": n, "rho_ratio": rr, "samples": flat.size,
                                "mean_abs_eps": float(flat.mean()), "sem_abs_eps": float(sem),
                                "max_abs_eps": float(flat.max())})
            if progress:
                progress(1)
        for engine in config.engines:
            result.timing.append(time_engines(R, config.rho_ratios[0] * R0, engine, config.timing_cells,
                                              config.timing_repeats, pert_rng))
    result.fits = fit_results(result.rows, config.rho_ratios)
    result.seconds = time.perf_counter() - t0
    return result
