"""Running the LAMMPS wheel's ``lmp`` (with the plugin ``fix voronoi/track``) in a
subprocess and reading what it writes: one helper for the studies, the benchmarks and the
tests.

* :func:`plugin_problem` / :func:`require_plugin`: is the wheel, ``mpiexec`` and the
  plugin usable (``pip install ./lammps`` in the repository)?
* :func:`run`: run a deck file (or deck text) in a folder, with ``-var`` variables, on one
  or more MPI ranks, optionally streaming the output to a log file under a progress bar;
  returns a :class:`Run` with the output, the thermo rows and the loop time.
* :func:`thermo_rows`, :func:`loop_time` / :func:`loop_times`, :func:`read_dump_frames` (``vorotrack.dump``).
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: What to do when the plugin or the wheel is missing.
INSTALL_HINT = ("the LAMMPS plugin fix voronoi/track is not installed: run `pip install ./lammps` "
                "in the vorotrack repository (it brings the pinned lammps and mpich wheels)")


class LammpsError(RuntimeError):
    """LAMMPS exited with an error; the message carries its ERROR line."""


def _console_script(name: str) -> str | None:
    """The venv's console script ``name`` (next to this Python), else one on PATH."""
    cand = Path(sys.executable).parent / name
    return str(cand) if cand.exists() else shutil.which(name)


def lmp_command() -> str | None:
    """The wheel's ``lmp`` launcher (it puts the plugin on LAMMPS_PLUGIN_PATH), or None."""
    return _console_script("lmp")


def mpiexec_command() -> str | None:
    """``mpiexec`` of the mpich wheel, or None."""
    return _console_script("mpiexec")


def plugin_problem() -> str | None:
    """None when the wheel, mpiexec and the installed plugin are usable, else why not."""
    try:
        import vorotrack_lammps
    except ImportError:
        return INSTALL_HINT
    if not os.path.exists(vorotrack_lammps.plugin_path()):
        return f"{vorotrack_lammps.plugin_path()} is missing: " + INSTALL_HINT
    if lmp_command() is None:
        return "the `lmp` launcher of the lammps wheel is not on PATH: " + INSTALL_HINT
    if mpiexec_command() is None:
        return "mpiexec of the mpich wheel is not on PATH: pip install mpich"
    return None


def require_plugin() -> None:
    """Raise :class:`LammpsError` naming what to install when :func:`plugin_problem` finds one."""
    problem = plugin_problem()
    if problem:
        raise LammpsError(problem)


def command(np_: int = 1) -> list[str]:
    """The command line that starts LAMMPS on ``np_`` MPI ranks."""
    lmp = lmp_command()
    if lmp is None:
        raise LammpsError(INSTALL_HINT)
    if np_ <= 1:
        return [lmp]
    mpi = mpiexec_command()
    if mpi is None:
        raise LammpsError("mpiexec of the mpich wheel is not on PATH: pip install mpich")
    return [mpi, "-np", str(np_), lmp]


def environment(base: dict | None = None) -> dict:
    """The environment LAMMPS runs in: ``base`` (default os.environ), one OpenMP thread
    unless set (the studies time single-threaded steps)."""
    env = dict(os.environ if base is None else base)
    env.setdefault("OMP_NUM_THREADS", "1")
    return env


# ----------------------------------------------------------------------------- reading

def error_line(output: str) -> str | None:
    """The first ``ERROR`` line of LAMMPS output, or None."""
    m = re.search(r"^ERROR.*$", output, re.M)
    return m.group(0) if m else None


def loop_times(output: str) -> list[tuple[float, int]]:
    """(seconds, steps) of every ``Loop time of T on P procs for N steps`` line, in order."""
    m = re.findall(r"Loop time of ([0-9.eE+-]+) on \d+ procs for (\d+) steps", output)
    return [(float(t), int(n)) for t, n in m]


def loop_time(output: str) -> tuple[float, int]:
    """(seconds, steps) of the last ``Loop time of T on P procs for N steps`` line."""
    m = loop_times(output)
    if not m:
        raise LammpsError("no 'Loop time' line in the LAMMPS output")
    return m[-1]


def thermo_rows(output: str) -> list[dict]:
    """Every thermo row of every run in LAMMPS output (one-line thermo style), as dicts
    keyed by column name; other lines (warnings between rows) are skipped.

    Not the wheel's ``lammps.formats.LogFile``: it drops rows holding ``nan`` or ``inf``
    (it skips any line with a letter) and every row of a run without a ``Loop time`` line
    (a run that stopped with an error), and both must be seen here."""
    rows: list[dict] = []
    header = None
    for line in output.splitlines():
        s = line.split()
        if s[:1] == ["Step"]:
            header = s
        elif s[:2] == ["Loop", "time"]:
            header = None
        elif header and len(s) == len(header):
            try:
                rows.append(dict(zip(header, map(float, s))))
            except ValueError:
                continue
    return rows


@dataclass
class DumpFrame:
    """One frame of a ``dump custom`` file: its step, column names (the dump's order) and
    the rows as a float array sorted by atom id."""

    step: int
    columns: list
    data: np.ndarray

    def column(self, name: str) -> np.ndarray:
        return self.data[:, self.columns.index(name)]


def read_dump_frames(path, frames=None) -> list[DumpFrame]:
    """Frames of a LAMMPS text dump (all, or the indices in ``frames``), read by
    :func:`vorotrack.dump.read_lammps_dump_frames` (any columns, rows sorted by id)."""
    from .dump import read_lammps_dump_frames

    every = read_lammps_dump_frames(path)
    picked = every if frames is None else [every[f] for f in frames]
    return [DumpFrame(-1 if step is None else int(step), names, data) for step, names, data in picked]


# ----------------------------------------------------------------------------- running

@dataclass
class Run:
    """A finished LAMMPS run: exit status, its output (stdout then stderr) and folder."""

    returncode: int
    stdout: str
    stderr: str
    cwd: Path
    argv: list

    @property
    def output(self) -> str:
        return self.stdout + self.stderr

    def error_message(self) -> str | None:
        return error_line(self.output)

    def thermo(self) -> list[dict]:
        """Every thermo row of every run (see :func:`thermo_rows`)."""
        return thermo_rows(self.stdout)

    def loop_time(self) -> tuple[float, int]:
        return loop_time(self.stdout)


def run(deck, cwd, variables: dict | None = None, np_: int = 1, *, timeout: float | None = None,
        check: bool = True, env: dict | None = None, log: str | None = None,
        progress_steps: int | None = None, desc: str = "lammps", launcher: list | None = None) -> Run:
    """Run LAMMPS in ``cwd`` on ``deck`` (a path to a deck file, or a str of deck text,
    written to ``cwd/in.deck``) with ``-var NAME VALUE`` per entry of ``variables``.

    ``log``: stream the output to ``cwd/log`` as it comes (and advance a progress bar of
    ``progress_steps`` steps on a terminal, from the thermo rows' step column).
    ``check``: raise :class:`LammpsError` with LAMMPS' ERROR line when it fails.
    ``launcher``: the command that starts LAMMPS instead of :func:`command` (e.g. the wheel's
    binary with a plugin path of one's own in ``env``)."""
    cwd = Path(cwd)
    cwd.mkdir(parents=True, exist_ok=True)
    if isinstance(deck, Path):
        deck_file = str(deck)
    else:
        (cwd / "in.deck").write_text(deck)
        deck_file = "in.deck"
    argv = list(launcher or command(np_)) + ["-in", deck_file, "-log", "none", "-nocite"]
    for k, v in (variables or {}).items():
        argv += ["-var", str(k), str(v)]
    env = environment(env)
    if log is None:
        proc = subprocess.run(argv, cwd=cwd, capture_output=True, text=True, timeout=timeout,
                              env=env, stdin=subprocess.DEVNULL)
        result = Run(proc.returncode, proc.stdout, proc.stderr, cwd, argv)
    else:
        result = _run_streamed(argv, cwd, env, log, progress_steps, desc, timeout)
    if check and result.returncode != 0:
        err = result.error_message()
        raise LammpsError(f"LAMMPS failed in {cwd} ({' '.join(argv)}): "
                          f"{err if err else result.output[-2000:]}")
    return result


def _run_streamed(argv, cwd: Path, env: dict, log: str, total: int | None, desc: str,
                  timeout: float | None) -> Run:
    from .cli_helpers import progress_bar

    advance, close = progress_bar(total, desc) if total else ((lambda k=1: None), (lambda: None))
    lines, first, done = [], None, 0
    try:
        with open(cwd / log, "w") as fh:
            proc = subprocess.Popen(argv, cwd=cwd, env=env, stdout=subprocess.PIPE,
                                    stderr=subprocess.STDOUT, text=True, stdin=subprocess.DEVNULL)
            for line in proc.stdout:
                fh.write(line)
                fh.flush()
                lines.append(line)
                s = line.split()
                if total and s and s[0].isdigit() and len(s) > 3:
                    # steps count from the run's first thermo row (a restart starts late)
                    step = int(s[0])
                    first = step if first is None else first
                    now = min(step - first, total)
                    if now > done:
                        advance(now - done)
                        done = now
            rc = proc.wait(timeout=timeout)
    finally:
        close()
    return Run(rc, "".join(lines), "", cwd, argv)
