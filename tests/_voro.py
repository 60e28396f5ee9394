"""The voro++ reference of the particle tests: a small program (tests/cpp/voro_volumes.cpp)
compiled against Debian's voro++-dev, fed particles on stdin (the `voro_bin` fixture in
conftest.py builds it once)."""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

VORO_SOURCE = Path(__file__).resolve().parent / "cpp" / "voro_volumes.cpp"


def build_voro(directory: Path) -> Path:
    """Compile the reference program into `directory` (fails the test without voro++-dev)."""
    if not Path("/usr/include/voro++/voro++.hh").exists():
        pytest.fail("voro++-dev is not installed (bash scripts/install.sh --test installs it)")
    cxx = shutil.which("g++") or shutil.which("c++")
    if cxx is None:
        pytest.fail("no C++ compiler")
    exe = directory / "voro_volumes"
    proc = subprocess.run([cxx, "-O2", "-std=c++17", str(VORO_SOURCE), "-lvoro++", "-o", str(exe)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return exe


def voro_volumes(exe, pos, radii, lo, hi, periodic, *, radical, cylinders=(), planes=(), tilt=None):
    """Cell volumes from voro++ (0 for cells it does not compute)."""
    lines = [f"radical {int(radical)}",
             "box " + " ".join(f"{float(l)!r} {float(h)!r}" for l, h in zip(lo, hi)) + " "
             + " ".join(str(int(p)) for p in periodic)]
    if tilt is not None:
        lines.append("tilt " + " ".join(repr(float(t)) for t in tilt))
    lines += ["cylinder " + " ".join(repr(float(v)) for v in c) for c in cylinders]
    lines += ["plane " + " ".join(repr(float(v)) for v in p) for p in planes]
    r = np.broadcast_to(np.asarray(radii, dtype=float), (len(pos),))
    lines.append(f"particles {len(pos)}")
    lines += [f"{i} {x!r} {y!r} {z!r} {ri!r}" for i, ((x, y, z), ri) in enumerate(zip(pos.tolist(), r.tolist()))]
    out = subprocess.run([str(exe)], input="\n".join(lines) + "\n", capture_output=True, text=True, check=True)
    vals = np.array([float(line.split()[1]) for line in out.stdout.splitlines()])
    assert len(vals) == len(pos)
    return vals
