"""Lattice cells with volumes, faces and gradients known from geometry (SPEC §4.7, §8),
in their own frame and under random rotations."""
from __future__ import annotations

import numpy as np
import pytest

import vorotrack as vt
from _reference import (BCC_HEX_AREA, BCC_SQUARE_AREA, HCP_VOLUME, SQRT2, bcc, cube, fcc,
                        hcp, rotation, sc26, sc_second_shell)

ROTATIONS = [None] + list(range(12))  # None: the lattice frame


def _rotate(R, seed):
    if seed is None:
        return R, np.eye(3)
    Q = rotation(seed)
    return R @ Q.T, Q


@pytest.mark.parametrize("seed", ROTATIONS)
def test_unit_cube(seed):
    R, _ = _rotate(cube(), seed)
    g = vt.cell_geometry(R)
    assert g.status == "bounded" and g.n_faces == 6
    assert g.volume == pytest.approx(1.0, rel=1e-14)
    assert vt.cell_volume(R) == pytest.approx(1.0, rel=1e-14)
    np.testing.assert_allclose(g.face_areas, 1.0, rtol=1e-14)
    np.testing.assert_allclose(g.face_centroids, R, rtol=0, atol=1e-14)
    # G_k = r_hat_k = 2 r_k; dV/df_k = A_k / |r_k| = 2
    np.testing.assert_allclose(g.gradient, 2 * R, rtol=0, atol=1e-14)
    np.testing.assert_allclose(g.gradient_f, 2.0, rtol=1e-14)
    np.testing.assert_allclose(g.gradient_R, -2 * R, rtol=0, atol=1e-14)


@pytest.mark.parametrize("seed", ROTATIONS)
def test_fcc_rhombic_dodecahedron(seed):
    R, _ = _rotate(fcc(), seed)
    assert len(R) == 12
    g = vt.cell_geometry(R)
    assert g.status == "bounded" and g.n_faces == 12
    assert g.volume == pytest.approx(2.0, rel=1e-14)
    np.testing.assert_allclose(g.face_areas, SQRT2 / 2, rtol=1e-14)
    np.testing.assert_allclose(g.face_centroids, R, rtol=0, atol=1e-14)
    np.testing.assert_allclose(g.gradient, R, rtol=0, atol=1e-14)   # G_k = r_k
    np.testing.assert_allclose(g.gradient_f, 1.0, rtol=1e-14)       # A/|r| = 1


@pytest.mark.parametrize("seed", ROTATIONS)
def test_bcc_truncated_octahedron(seed):
    R, _ = _rotate(bcc(), seed)
    g = vt.cell_geometry(R)
    hexagons, squares = slice(0, 8), slice(8, 14)
    assert g.status == "bounded" and g.n_faces == 14
    assert g.volume == pytest.approx(4.0, rel=1e-14)
    np.testing.assert_allclose(g.face_areas[hexagons], BCC_HEX_AREA, rtol=1e-14)
    np.testing.assert_allclose(g.face_areas[squares], BCC_SQUARE_AREA, rtol=1e-14)
    assert BCC_HEX_AREA == pytest.approx(1.299038105676658)
    np.testing.assert_allclose(g.face_centroids, R, rtol=0, atol=1e-14)
    # G_k = A_k / |r_k| r_k: 1.5 r_k on the hexagons (|r| = sqrt(3)/2), 0.5 r_k on squares
    np.testing.assert_allclose(g.gradient[hexagons], 1.5 * R[hexagons], rtol=0, atol=1e-14)
    np.testing.assert_allclose(g.gradient[squares], 0.5 * R[squares], rtol=0, atol=1e-14)


@pytest.mark.parametrize("seed", ROTATIONS)
def test_simple_cubic_26_neighbours(seed):
    """The 12 edge planes touch the cube along an edge, the 8 corner planes at a vertex:
    V = 1, only the 6 cube faces are faces, and the touching planes carry no gradient
    (V is C^1 there, SPEC §4.8)."""
    R0 = sc26()
    R, _ = _rotate(R0, seed)
    g = vt.cell_geometry(R)
    kind = np.count_nonzero(R0, axis=1)  # 1: face, 2: edge, 3: corner neighbour
    assert g.status == "bounded" and g.n_faces == 6
    assert g.volume == pytest.approx(1.0, rel=1e-12)
    assert vt.cell_volume(R) == pytest.approx(1.0, rel=1e-12)
    np.testing.assert_allclose(g.face_areas[kind == 1], 1.0, rtol=1e-12)
    np.testing.assert_allclose(g.face_areas[kind > 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(g.gradient[kind == 1], 2 * R[kind == 1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(g.gradient[kind > 1], 0.0, atol=1e-12)
    assert np.all(np.isfinite(g.face_centroids))


@pytest.mark.parametrize("seed", ROTATIONS)
def test_fcc_with_second_neighbours(seed):
    """The second shell +-e_i touches the dodecahedron at its six 4-fold vertices."""
    R, _ = _rotate(np.vstack([fcc(), sc_second_shell()]), seed)
    g = vt.cell_geometry(R)
    assert g.status == "bounded" and g.n_faces == 12
    assert g.volume == pytest.approx(2.0, rel=1e-12)
    np.testing.assert_allclose(g.face_areas[:12], SQRT2 / 2, rtol=1e-12)
    np.testing.assert_allclose(g.gradient[:12], R[:12], rtol=0, atol=1e-12)
    np.testing.assert_allclose(g.gradient[12:], 0.0, atol=1e-12)


@pytest.mark.parametrize("seed", ROTATIONS)
def test_hcp_trapezo_rhombic_dodecahedron(seed):
    """Close packing with unit neighbour distance: V = 1/sqrt(2); the 12 faces carry the
    whole volume, V = 1/3 sum |r_k| A_k with |r_k| = 1/2."""
    R, _ = _rotate(hcp(), seed)
    g = vt.cell_geometry(R)
    assert g.status == "bounded" and g.n_faces == 12
    assert g.volume == pytest.approx(HCP_VOLUME, rel=1e-14)
    assert np.sum(g.face_areas) == pytest.approx(6 * HCP_VOLUME, rel=1e-14)


def test_scaled_lattice_cells():
    """A lattice of spacing a: volume a^3 times, areas a^2, gradients a^2."""
    for a in (1e-3, 0.37, 250.0):
        g = vt.cell_geometry(a * fcc())
        assert g.volume == pytest.approx(2.0 * a**3, rel=1e-14)
        np.testing.assert_allclose(g.face_areas, SQRT2 / 2 * a**2, rtol=1e-14)
        np.testing.assert_allclose(g.gradient, a * fcc() * a, rtol=0, atol=1e-14 * a**2)
