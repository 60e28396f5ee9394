"""Gradients against central finite differences of the volume, against the face
geometry from qhull (SPEC E20, E21), and the identities of SPEC §4.7."""
from __future__ import annotations

import numpy as np
import pytest

import vorotrack as vt
from _reference import geometric_gradient, qhull_faces, random_cell, tied

FD_STEP = 1e-6      # relative to the cell scale
FD_TOL = 1e-6       # relative to max |G|


def _fd_rows(R, f, h, tie):
    """Central differences of V w.r.t. every R_kl (f fixed, or tied to R when tie),
    evaluated with one batch call."""
    n = len(R)
    plus = np.repeat(R[None], 3 * n, axis=0)
    minus = plus.copy()
    idx = np.arange(3 * n)
    plus[idx, idx // 3, idx % 3] += h
    minus[idx, idx // 3, idx % 3] -= h
    stack = np.concatenate([plus, minus]).reshape(-1, 3)
    offsets = np.arange(0, len(stack) + 1, n)
    ff = None if tie else np.tile(f, 6 * n)
    v = vt.cell_volumes(stack, offsets, ff)
    return ((v[:3 * n] - v[3 * n:]) / (2 * h)).reshape(n, 3)


def _fd_f(R, f, h):
    n = len(R)
    plus = np.repeat(f[None], n, axis=0) + h * np.eye(n)
    minus = plus - 2 * h * np.eye(n)
    fs = np.concatenate([plus, minus]).ravel()
    stack = np.tile(R, (2 * n, 1))
    v = vt.cell_volumes(stack, np.arange(0, len(stack) + 1, n), fs)
    return (v[:n] - v[n:]) / (2 * h)


def _general_f_cells(count, seed):
    """Cells with untied f: arbitrary row lengths, distances U[0.5, 1.5], and half of
    them translated so that the origin is outside (f' = f + R t)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        n = 4 + i % 27
        R = random_cell(rng, n, rmin=1.0, rmax=1.0) * rng.uniform(0.2, 5.0, size=(n, 1))
        f = np.linalg.norm(R, axis=1) * rng.uniform(0.5, 1.5, size=n)
        if i % 2:
            t = rng.normal(size=3)
            f = f + R @ (2.5 * t / np.linalg.norm(t))
        out.append((R, f))
    return out


def test_tied_gradient_vs_finite_differences(random_cells, gradient_cells):
    worst = 0.0
    for R in random_cells + gradient_cells:
        scale = np.max(np.linalg.norm(R, axis=1))
        G = vt.cell_geometry(R).gradient
        fd = _fd_rows(R, None, FD_STEP * scale, tie=True)
        err = np.max(np.abs(G - fd)) / np.max(np.abs(G))
        worst = max(worst, err)
    print(f"largest tied-f gradient error vs central differences: {worst:.3e} of max|G|")
    assert worst <= FD_TOL


def test_general_f_gradients_vs_finite_differences():
    worst_R = worst_f = 0.0
    for R, f in _general_f_cells(54, 3):
        g = vt.cell_geometry(R, f)
        assert g.status == "bounded"
        hR = FD_STEP * np.max(np.linalg.norm(R, axis=1))
        fdR = _fd_rows(R, f, hR, tie=False)
        worst_R = max(worst_R, np.max(np.abs(g.gradient_R - fdR)) / np.max(np.abs(g.gradient_R)))
        hf = FD_STEP * np.max(np.abs(f))
        fdf = _fd_f(R, f, hf)
        worst_f = max(worst_f, np.max(np.abs(g.gradient_f - fdf)) / np.max(np.abs(g.gradient_f)))
        # SPEC (E21): G = G^R + 2 diag(G^f) R
        np.testing.assert_allclose(g.gradient, g.gradient_R + 2 * g.gradient_f[:, None] * R,
                                   rtol=0, atol=1e-13 * np.max(np.abs(g.gradient)))
    print(f"largest general-f gradient errors vs central differences: dV/dR {worst_R:.3e}, dV/df {worst_f:.3e}")
    assert worst_R <= FD_TOL
    assert worst_f <= FD_TOL


def test_tied_partials_vs_finite_differences(gradient_cells):
    """With tied f, gradient_R and gradient_f are the partials at f = |r|^2."""
    for R in gradient_cells[::4]:
        f = tied(R)
        g = vt.cell_geometry(R)
        scale = np.max(np.linalg.norm(R, axis=1))
        fdR = _fd_rows(R, f, FD_STEP * scale, tie=False)
        fdf = _fd_f(R, f, FD_STEP * scale**2)
        assert np.max(np.abs(g.gradient_R - fdR)) <= FD_TOL * np.max(np.abs(g.gradient_R))
        assert np.max(np.abs(g.gradient_f - fdf)) <= FD_TOL * np.max(np.abs(g.gradient_f))
        np.testing.assert_allclose(g.gradient, g.gradient_R + 2 * g.gradient_f[:, None] * R,
                                   rtol=0, atol=1e-13 * np.max(np.abs(g.gradient)))


def test_gradient_vs_qhull_face_geometry(random_cells):
    """SPEC (E20)/(E21) evaluated on qhull's faces: G^f = A/|r|, G^R = -A c/|r|."""
    for R in random_cells[::6]:
        areas, cents = qhull_faces(R)
        G, gR, gf = geometric_gradient(R, areas, cents)
        g = vt.cell_geometry(R)
        m = np.max(np.abs(G))
        np.testing.assert_allclose(g.gradient, G, rtol=0, atol=1e-9 * m)
        np.testing.assert_allclose(g.gradient_R, gR, rtol=0, atol=1e-9 * m)
        np.testing.assert_allclose(g.gradient_f, gf, rtol=0, atol=1e-9 * np.max(gf))


def test_euler_identity_tied(random_cells):
    """SPEC (E30): V is homogeneous of degree 3 in R, so G:R = 3V."""
    worst = 0.0
    for R in random_cells:
        g = vt.cell_geometry(R)
        worst = max(worst, abs(np.sum(g.gradient * R) - 3 * g.volume) / g.volume)
    assert worst <= 1e-12


def test_euler_identities_general_f():
    """V(R, s f) = s^3 V and V(s R, f) = V / s^3: G^f.f = 3V and G^R:R = -3V."""
    for R, f in _general_f_cells(40, 8):
        g = vt.cell_geometry(R, f)
        assert np.dot(g.gradient_f, f) == pytest.approx(3 * g.volume, rel=1e-11)
        assert np.sum(g.gradient_R * R) == pytest.approx(-3 * g.volume, rel=1e-11)


def test_rotation_identity(random_cells):
    """SPEC (E31): sum_k r_k x G_k = 0 (tied), and the same for G^R at fixed f."""
    for R in random_cells:
        g = vt.cell_geometry(R)
        scale = np.max(np.abs(R)) * np.max(np.abs(g.gradient))
        assert np.max(np.abs(np.cross(R, g.gradient).sum(axis=0))) <= 1e-12 * len(R) * scale
    for R, f in _general_f_cells(27, 9):
        g = vt.cell_geometry(R, f)
        scale = np.max(np.abs(R)) * np.max(np.abs(g.gradient_R))
        assert np.max(np.abs(np.cross(R, g.gradient_R).sum(axis=0))) <= 1e-12 * len(R) * scale


def test_plane_moment_identity(random_cells):
    """SPEC (E32): r_k . int_F x dA = f_k A_k, i.e. r_k . c_k = f_k on every face."""
    for R in random_cells[::2]:
        g = vt.cell_geometry(R)
        faces = g.face_areas > 0
        assert faces.sum() == g.n_faces >= 4
        lhs = np.einsum("ij,ij->i", R, g.face_centroids)[faces]
        np.testing.assert_allclose(lhs, tied(R)[faces], rtol=1e-11)
        # non-faces carry no gradient
        assert np.all(g.gradient[~faces] == 0) and np.all(g.gradient_f[~faces] == 0)
    for R, f in _general_f_cells(27, 10):
        g = vt.cell_geometry(R, f)
        faces = g.face_areas > 0
        lhs = np.einsum("ij,ij->i", R, g.face_centroids)[faces]
        np.testing.assert_allclose(lhs, f[faces], rtol=0, atol=1e-11 * np.max(np.abs(f)))


def test_normal_component_is_face_area(random_cells):
    """SPEC (E20): G_k . r_hat_k = A_k (a pure outward push adds A_k d|r_k|)."""
    for R in random_cells[::3]:
        g = vt.cell_geometry(R)
        rhat = R / np.linalg.norm(R, axis=1)[:, None]
        np.testing.assert_allclose(np.einsum("ij,ij->i", g.gradient, rhat), g.face_areas,
                                   rtol=0, atol=1e-12 * np.max(g.face_areas))
