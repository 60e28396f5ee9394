"""vorotrack — fast, exact and tracked Voronoi-cell volumes for particle simulations.

Cells are P = {x : R x <= f} with rows r_k (the vectors from a particle's centre to
the bisector planes of its neighbours); see SPEC.md for the method.
"""
from ._cells import (
    ENGINES,
    STATUS_NAMES,
    TOLERANCE,
    CellGeometries,
    CellGeometry,
    cell_geometries,
    cell_geometry,
    cell_volume,
    cell_volumes,
)
from ._tracker import EVALUATIONS, UpdateErrors, VolumeTracker
from ._particles import (
    BOX_FACE_IDS,
    Box,
    CylinderWall,
    FaceTable,
    IncompleteCellsError,
    ParticleCells,
    PartitionCheck,
    PlaneWall,
    PositionDerivatives,
)
from ._pressure import CellPressure, cell_pressure
from ._tracked import CELL_STATUS, TRACKED_COUNTERS, TRACKED_EVALUATIONS, TrackedParticles, TrackedStep
from ._validate import MAX_ROWS

__version__ = "0.1.0"

__all__ = [
    "ENGINES",
    "MAX_ROWS",
    "STATUS_NAMES",
    "TOLERANCE",
    "CellGeometries",
    "CellGeometry",
    "cell_geometries",
    "cell_geometry",
    "cell_volume",
    "cell_volumes",
    "EVALUATIONS",
    "UpdateErrors",
    "VolumeTracker",
    "BOX_FACE_IDS",
    "Box",
    "CylinderWall",
    "FaceTable",
    "IncompleteCellsError",
    "ParticleCells",
    "PartitionCheck",
    "PlaneWall",
    "PositionDerivatives",
    "CellPressure",
    "cell_pressure",
    "CELL_STATUS",
    "TRACKED_COUNTERS",
    "TRACKED_EVALUATIONS",
    "TrackedParticles",
    "TrackedStep",
]
