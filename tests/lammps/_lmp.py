"""The LAMMPS tests' names for the package's one LAMMPS helper, :mod:`vorotrack._lammps`
(the wheel's lmp launcher, mpiexec from the mpich wheel, thermo rows, dumps read by
vorotrack.dump)."""
from __future__ import annotations

from pathlib import Path

from vorotrack._lammps import (INSTALL_HINT, LammpsError, Run, lmp_command, mpiexec_command,
                               plugin_problem, read_dump_frames, run, thermo_rows)

__all__ = ["INSTALL_HINT", "LammpsError", "Run", "LmpResult", "lmp_command", "mpiexec_command",
           "plugin_problem", "read_dump_frames", "run", "thermo_rows", "run_lmp", "run_lmp_file",
           "read_dump", "REPO", "EXAMPLES"]

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / "examples" / "lammps"

LmpResult = Run


def run_lmp(deck: str, cwd: Path, np_: int = 1, variables: dict | None = None,
            timeout: float = 300, check: bool = True, env: dict | None = None) -> Run:
    """Write ``deck`` to cwd/in.deck and run it; a failure raises AssertionError with
    LAMMPS' ERROR line and the end of its output."""
    return _checked(deck, cwd, np_, variables, timeout, check, env)


def run_lmp_file(deck_file: str, cwd: Path, np_: int = 1, variables: dict | None = None,
                 timeout: float = 300, check: bool = True, env: dict | None = None) -> Run:
    """Run the deck file ``deck_file`` (a path relative to cwd, or absolute) in cwd."""
    return _checked(Path(deck_file), cwd, np_, variables, timeout, check, env)


def _checked(deck, cwd, np_, variables, timeout, check, env) -> Run:
    res = run(deck, cwd, variables, np_, timeout=timeout, check=False, env=env)
    if check and res.returncode != 0:
        raise AssertionError(f"LAMMPS failed ({' '.join(res.argv)}):\n{res.error_message()}\n"
                             f"{res.output[-4000:]}")
    return res


def read_dump(path: Path) -> list:
    """Every frame of a ``dump custom`` text file as (timestep, column names, data sorted by id)."""
    return [(f.step, f.columns, f.data) for f in read_dump_frames(path)]
