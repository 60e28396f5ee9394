"""Shared fixtures for the vorotrack test suite."""
from __future__ import annotations

import functools

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from _reference import random_cell

# Modest, reproducible property tests that write nothing into the tree.
settings.register_profile(
    "vorotrack", max_examples=60, deadline=None, database=None, derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile("vorotrack")


@functools.lru_cache(maxsize=None)
def _random_cells(count: int, seed: int):
    """`count` bounded random cells, n cycling through 4..30, each scaled by 10^U[-2, 2]
    (the core must be scale-free)."""
    rng = np.random.default_rng(seed)
    cells = []
    for i in range(count):
        n = 4 + i % 27
        scale = 10.0 ** rng.uniform(-2, 2)
        cells.append(random_cell(rng, n) * scale)
    return tuple(cells)


@pytest.fixture(scope="session")
def random_cells():
    """324 random bounded cells (12 of each n = 4..30), tied f."""
    return _random_cells(324, 20240601)


@pytest.fixture(scope="session")
def gradient_cells():
    """A smaller independent set for the finite-difference checks."""
    return _random_cells(81, 7)
