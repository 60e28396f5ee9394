"""Cell geometry for the tests, computed here (not by the core): the vertices of a cell
given as half-spaces."""
from __future__ import annotations

import numpy as np

# three planes whose normals' determinant is below this have no single common point
SINGULAR = 1e-12
# a point within this fraction of the cell's scale beyond a plane lies on it (rounding)
ON_PLANE = 1e-12

# The cutoff-mode selection rule's constants (include/vorotrack/tracked_particles.hpp and
# face_certificate.hpp; docs/tracking.md, "Cutoff mode: tracking true cells")
KEEP_MARGIN = 2.0              # certificate_keep_margin: extra rows clear the cell by < 2 b
CERTIFICATE_TOLERANCE = 1e-9   # certificate_tolerance: the certificates' margin, 1e-9 rho


def keep_bound(epsilon, r0, rho):
    """The clearance below which a selection takes a candidate into the tracked rows, paper
    rule: KEEP_MARGIN b (b = sqrt(3) eps r0) plus the certificates' margin."""
    return KEEP_MARGIN * np.sqrt(3.0) * epsilon * r0 + CERTIFICATE_TOLERANCE * rho


def cell_vertices(normals, h, scale):
    """Every vertex of {x : n_k . x <= h_k}: each triple of planes, solved, kept when it
    satisfies every plane (to ON_PLANE of `scale`)."""
    n = len(h)
    triples = np.array([(i, j, k) for i in range(n) for j in range(i + 1, n) for k in range(j + 1, n)])
    A = normals[triples]                 # (t, 3, 3)
    b = h[triples]
    det = np.linalg.det(A)
    ok = np.abs(det) > SINGULAR
    v = np.linalg.solve(A[ok], b[ok][:, :, None])[:, :, 0]
    inside = np.all(v @ normals.T <= h + ON_PLANE * scale, axis=1)
    return v[inside]
