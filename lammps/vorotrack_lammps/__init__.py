"""The LAMMPS plugin ``fix voronoi/track`` (vorotrack), packaged for the PyPI LAMMPS wheel.

``pip install ./lammps`` (from the vorotrack repository) builds ``voronoitrackplugin.so``
into this package and registers :func:`plugin_dir` in the ``lammps.plugins`` entry-point
group.  The wheel's ``lmp`` launcher calls it and puts the directory on
``LAMMPS_PLUGIN_PATH``, so LAMMPS autoloads the plugin: no ``plugin load`` line is needed.

From Python, call :func:`environment` (or :func:`setup_environment`) before creating
``lammps.lammps()``; see README.md in the lammps/ folder of the repository.

This package is licensed under the GNU General Public License version 2 (it is a derived
work of LAMMPS); the vorotrack core it is built from is BSD-3-Clause.
"""

import os

from .columns import (GLOBAL_VECTOR, PER_ATOM_COLUMNS, WALL_REACTION_COMPONENTS, reference,
                      wall_reaction_reference)

__all__ = ["plugin_dir", "plugin_path", "mpi_library_dir", "lammps_library_dir",
           "environment", "setup_environment", "PER_ATOM_COLUMNS", "GLOBAL_VECTOR",
           "WALL_REACTION_COMPONENTS", "reference", "wall_reaction_reference"]

PLUGIN_NAME = "voronoitrackplugin.so"


def plugin_dir():
    """Directory holding voronoitrackplugin.so (the ``lammps.plugins`` entry point)."""
    return os.path.dirname(os.path.abspath(__file__))


def plugin_path():
    """Full path of the plugin shared object (for an explicit ``plugin load``)."""
    return os.path.join(plugin_dir(), PLUGIN_NAME)


def mpi_library_dir():
    """Directory of libmpi.so.12 from the mpich wheel, or None."""
    from importlib import metadata
    try:
        for f in metadata.files("mpich") or []:
            if os.path.basename(str(f)) == "libmpi.so.12":
                return os.path.dirname(os.path.realpath(str(f.locate())))
    except metadata.PackageNotFoundError:
        return None
    return None


def lammps_library_dir():
    """Directory of liblammps.so.0 from the lammps wheel, or None."""
    import importlib.util
    spec = importlib.util.find_spec("lammps")
    return os.path.dirname(spec.origin) if spec and spec.origin else None


def _plugin_dirs():
    """What the wheel's lmp launcher puts on LAMMPS_PLUGIN_PATH: every lammps.plugins entry."""
    from importlib import metadata
    try:
        eps = metadata.entry_points(group="lammps.plugins")
    except TypeError:  # Python < 3.10
        eps = metadata.entry_points().get("lammps.plugins", [])
    dirs = [ep.load()() for ep in eps]
    return dirs or [plugin_dir()]


def environment(base=None):
    """A copy of ``base`` (default os.environ) with LAMMPS_PLUGIN_PATH and LD_LIBRARY_PATH
    set as needed to run ``lammps.lammps()`` with the plugin in a new process."""
    env = dict(os.environ if base is None else base)
    plugin = ":".join(_plugin_dirs())
    env["LAMMPS_PLUGIN_PATH"] = plugin + (":" + env["LAMMPS_PLUGIN_PATH"]
                                          if env.get("LAMMPS_PLUGIN_PATH") else "")
    libs = [d for d in (mpi_library_dir(), lammps_library_dir()) if d]
    old = env.get("LD_LIBRARY_PATH", "")
    env["LD_LIBRARY_PATH"] = ":".join(libs + ([old] if old else []))
    return env


def setup_environment():
    """Set LAMMPS_PLUGIN_PATH in this process, so that every LAMMPS instance created after it
    (``lammps.lammps()``) autoloads the plugin.  LD_LIBRARY_PATH must already contain the
    mpich library directory when the process starts (see :func:`environment`)."""
    env = environment()
    os.environ["LAMMPS_PLUGIN_PATH"] = env["LAMMPS_PLUGIN_PATH"]
    return os.environ["LAMMPS_PLUGIN_PATH"]
