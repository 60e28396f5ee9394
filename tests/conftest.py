"""Shared fixtures for the vorotrack test suite."""
from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from _reference import random_cell
from _voro import build_voro

TESTS = Path(__file__).resolve().parent

# Markers by place (registered in pyproject.toml), so that `-m "not lammps and not cpp"`
# runs the fast Python subset: LAMMPS runs need the plugin and take minutes; the C++ tests
# and benchmarks build with CMake first.
LAMMPS_FILES = {"test_compact.py"}              # besides everything under tests/lammps/
CPP_FILES = {"test_cpp.py", "test_bench.py"}
SLOW_FILES = {"test_compact.py", "test_cpp.py", "test_bench.py"}
BACKGROUND_BUILD_FILES = {"test_cpp.py"}   # tests that wait for a build started at the start


def pytest_collection_modifyitems(config, items):
    for item in items:
        path = Path(str(item.fspath)).resolve()
        if path.parent == TESTS / "lammps" or path.name in LAMMPS_FILES:
            item.add_marker(pytest.mark.lammps)
        if path.name in CPP_FILES:
            item.add_marker(pytest.mark.cpp)
        if path.name in SLOW_FILES:
            item.add_marker(pytest.mark.slow)
    # The tests that wait for a background build run last, so the build overlaps the rest.
    waits = [item for item in items if Path(str(item.fspath)).name in BACKGROUND_BUILD_FILES]
    if waits:
        rest = [item for item in items if Path(str(item.fspath)).name not in BACKGROUND_BUILD_FILES]
        items[:] = rest + waits


@pytest.fixture(scope="session", autouse=True)
def background_builds(request, tmp_path_factory):
    """The C++ test builds (tests/test_cpp.py), started at the start of the session when
    those tests are selected, keyed by configuration id; stopped at its end."""
    builds = {}
    if any(Path(str(item.fspath)).name == "test_cpp.py" for item in request.session.items):
        from test_cpp import start_builds
        builds = start_builds(tmp_path_factory)
    yield builds
    for build in builds.values():
        build.stop()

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


@pytest.fixture(scope="session")
def voro_bin(tmp_path_factory):
    """The voro++ reference program (tests/_voro.py), compiled once."""
    return build_voro(tmp_path_factory.mktemp("voro"))
