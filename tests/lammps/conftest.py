"""Fixtures of the LAMMPS-plugin tests.  They need the PyPI wheels and the plugin
(`pip install ./lammps`); CI installs them, so a missing plugin FAILS these tests."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _lmp import plugin_problem  # noqa: E402


@pytest.fixture(scope="session")
def lammps_plugin():
    problem = plugin_problem()
    if problem:
        pytest.fail(problem, pytrace=False)
    return True
