"""Helpers for the fix voronoi/track tests: run LAMMPS from the PyPI wheel (lmp launcher,
mpiexec from the mpich wheel) in a subprocess and read its outputs."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / "examples" / "lammps"
INSTALL_HINT = ("the LAMMPS plugin is not installed: run `pip install ./lammps` in the "
                "repository (it brings lammps==2025.7.22.4.0 and mpich)")


def plugin_problem() -> str | None:
    """None when the wheel, mpiexec and the installed plugin are usable, else why not."""
    try:
        import vorotrack_lammps  # noqa: F401
    except ImportError:
        return INSTALL_HINT
    import vorotrack_lammps
    if not os.path.exists(vorotrack_lammps.plugin_path()):
        return f"{vorotrack_lammps.plugin_path()} is missing: " + INSTALL_HINT
    if lmp_command() is None:
        return "the `lmp` launcher of the lammps wheel is not on PATH: " + INSTALL_HINT
    if mpiexec_command() is None:
        return "mpiexec of the mpich wheel is not on PATH: pip install mpich"
    return None


def _bin_dir() -> Path:
    return Path(sys.executable).parent


def lmp_command() -> str | None:
    cand = _bin_dir() / "lmp"
    if cand.exists():
        return str(cand)
    return shutil.which("lmp")


def mpiexec_command() -> str | None:
    cand = _bin_dir() / "mpiexec"
    if cand.exists():
        return str(cand)
    return shutil.which("mpiexec")


class LmpResult:
    def __init__(self, proc: subprocess.CompletedProcess, cwd: Path):
        self.returncode = proc.returncode
        self.stdout = proc.stdout
        self.stderr = proc.stderr
        self.cwd = cwd

    @property
    def output(self) -> str:
        return self.stdout + self.stderr

    def error_message(self) -> str | None:
        m = re.search(r"^ERROR.*$", self.output, re.M)
        return m.group(0) if m else None

    def thermo(self) -> list[dict]:
        """Every thermo block as a list of rows (dicts keyed by column name)."""
        rows: list[dict] = []
        header = None
        for line in self.stdout.splitlines():
            s = line.split()
            if s and s[0] == "Step":
                header = s
                continue
            if header and len(s) == len(header):
                try:
                    vals = [float(v) for v in s]
                except ValueError:
                    header = None
                    continue
                rows.append(dict(zip(header, vals)))
            elif header and s[:1] == ["Loop"]:
                header = None
        return rows


def run_lmp(deck: str, cwd: Path, np_: int = 1, variables: dict | None = None,
            timeout: float = 300, check: bool = True, env: dict | None = None) -> LmpResult:
    """Write `deck` to cwd/in.deck and run it with the wheel's lmp (under mpiexec when np_ > 1)."""
    cwd = Path(cwd)
    cwd.mkdir(parents=True, exist_ok=True)
    (cwd / "in.deck").write_text(deck)
    return run_lmp_file("in.deck", cwd, np_, variables, timeout, check, env)


def run_lmp_file(deck_file: str, cwd: Path, np_: int = 1, variables: dict | None = None,
                 timeout: float = 300, check: bool = True, env: dict | None = None) -> LmpResult:
    cmd = [lmp_command(), "-in", str(deck_file), "-log", "none", "-nocite"]
    for k, v in (variables or {}).items():
        cmd += ["-var", str(k), str(v)]
    if np_ > 1:
        cmd = [mpiexec_command(), "-np", str(np_)] + cmd
    e = dict(os.environ if env is None else env)
    e.setdefault("OMP_NUM_THREADS", "1")
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=e,
                          stdin=subprocess.DEVNULL)
    res = LmpResult(proc, cwd)
    if check and proc.returncode != 0:
        raise AssertionError(f"LAMMPS failed ({' '.join(cmd)}):\n{res.error_message()}\n"
                             f"{res.output[-4000:]}")
    return res


def read_dump(path: Path) -> list[tuple[int, list[str], np.ndarray]]:
    """Snapshots of a `dump custom` text file: (timestep, column names, data sorted by id)."""
    snaps = []
    lines = Path(path).read_text().splitlines()
    k = 0
    while k < len(lines):
        if lines[k].startswith("ITEM: TIMESTEP"):
            step = int(lines[k + 1])
            n = int(lines[k + 3])
            cols = lines[k + 8].split()[2:]
            data = np.array([[float(v) for v in lines[k + 9 + r].split()] for r in range(n)])
            if n:
                data = data[np.argsort(data[:, 0])]
            snaps.append((step, cols, data))
            k += 9 + n
        else:
            k += 1
    return snaps
