"""The particle reader (vorotrack.dump) and ``vorotrack voronoi``: LAMMPS dumps written by
the LAMMPS wheel (run in a subprocess through its ``lmp`` launcher), hand-written dumps,
CSV and NPY files."""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import vorotrack as vt
from vorotrack.cli import main
from vorotrack.dump import lammps_box, read_lammps_dump, read_particles


def _lmp():
    cand = Path(sys.executable).parent / "lmp"
    return str(cand) if cand.exists() else shutil.which("lmp")


def run_lammps(tmp_path: Path, deck: str) -> None:
    lmp = _lmp()
    if lmp is None:
        pytest.fail("LAMMPS is not installed (bash scripts/install.sh --test installs it)")
    (tmp_path / "in.deck").write_text(deck)
    proc = subprocess.run([lmp, "-in", "in.deck", "-log", "none", "-screen", "none"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    if proc.returncode != 0 and "ERROR" not in proc.stdout + proc.stderr and not any(tmp_path.glob("*.dump")):
        pytest.fail(f"the lmp launcher does not run here: {proc.stderr[-300:]}")
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]


ATOMS = np.array([[0.5, 0.5, 0.5], [2.25, 1.0, 3.5], [4.0, 3.75, 1.25], [1.5, 4.5, 4.0], [3.0, 2.5, 2.5],
                  [0.125, 3.0, 2.0]])
DIAMETERS = np.array([0.6, 0.8, 1.0, 0.7, 0.9, 0.5])


def test_lammps_dump_orthorhombic(tmp_path):
    deck = ["units lj", "atom_style sphere", "boundary p p f", "region box block 0 5 0 5 0 5",
            "create_box 1 box"]
    deck += [f"create_atoms 1 single {x} {y} {z}" for x, y, z in ATOMS]
    deck += [f"set atom {k + 1} diameter {d}" for k, d in enumerate(DIAMETERS)]
    deck += ["write_dump all custom ortho.dump id x y z radius modify format float %.17g"]
    run_lammps(tmp_path, "\n".join(deck) + "\n")
    snap = read_lammps_dump(tmp_path / "ortho.dump")
    assert np.array_equal(snap.ids, np.arange(1, 7))
    assert np.array_equal(snap.positions, ATOMS)
    assert np.array_equal(snap.radii, DIAMETERS / 2)
    assert snap.box.periodic == (True, True, False)
    assert np.array_equal(snap.box.lo, [0, 0, 0]) and np.array_equal(snap.box.lengths, [5, 5, 5])
    assert snap.timestep == 0
    cells = vt.ParticleCells(snap.positions, snap.radii, box=snap.box)
    assert abs(cells.volumes.sum() / 125.0 - 1) < 1e-12
    assert cells.partition.domain_volume == 125.0


def test_lammps_dump_triclinic_and_scaled(tmp_path):
    deck = """units lj
atom_style sphere
boundary p p p
region box prism -1 5 0 4 0.5 4.5 1.2 -0.8 0.6
create_box 1 box
create_atoms 1 random 80 4821 box
set group all diameter 0.5
write_dump all custom tri.dump id x y z radius modify format float %.17g
write_dump all custom tris.dump id xs ys zs diameter modify format float %.17g
"""
    run_lammps(tmp_path, deck)
    snap = read_lammps_dump(tmp_path / "tri.dump")
    box = snap.box
    assert np.allclose(box.lo, [-1, 0, 0.5], atol=1e-14)
    assert np.allclose(box.lengths, [6, 4, 4], atol=1e-14)
    assert np.allclose(box.tilt, [1.2, -0.8, 0.6], atol=1e-14)
    assert box.periodic == (True, True, True)
    scaled = read_lammps_dump(tmp_path / "tris.dump")
    assert np.allclose(scaled.positions, snap.positions, atol=1e-12)
    assert np.allclose(scaled.radii, 0.25) and np.allclose(snap.radii, 0.25)
    # LAMMPS keeps atoms inside the triclinic box: every fractional coordinate in [0, 1).
    s = box.fractional(snap.positions)
    assert np.all(s > -1e-12) and np.all(s < 1 + 1e-12)
    cells = vt.ParticleCells(snap.positions, snap.radii, box=box)
    assert abs(cells.volumes.sum() / 96.0 - 1) < 1e-12


def test_lammps_dump_frames(tmp_path):
    deck = """units lj
atom_style sphere
boundary p p p
region box block 0 4 0 4 0 4
create_box 1 box
create_atoms 1 random 30 77 box
set group all diameter 0.4
velocity all create 1.0 12345
fix move all nve/sphere
dump d all custom 1 run.dump id x y z radius
dump_modify d format float %.17g
run 2
"""
    run_lammps(tmp_path, deck)
    first = read_lammps_dump(tmp_path / "run.dump", frame=0)
    last = read_lammps_dump(tmp_path / "run.dump")
    assert (first.timestep, last.timestep) == (0, 2)
    assert not np.array_equal(first.positions, last.positions)
    assert read_particles(tmp_path / "run.dump", frame=1).timestep == 1
    with pytest.raises(ValueError, match="frame 7 out of range"):
        read_lammps_dump(tmp_path / "run.dump", frame=7)


def test_cli_on_a_lammps_dump(tmp_path, capsys):
    deck = """units lj
atom_style sphere
boundary p p f
region box block 0 6 0 6 0 3
create_box 1 box
create_atoms 1 random 120 99 box
set group all diameter 0.6
write_dump all custom snap.dump id x y z radius modify format float %.17g
"""
    run_lammps(tmp_path, deck)
    out = tmp_path / "res" / "snap"
    assert main(["voronoi", str(tmp_path / "snap.dump"), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "120 particles" in text and "partition" in text
    table = np.genfromtxt(out.with_suffix(".csv"), delimiter=",", names=True, dtype=None, encoding=None)
    assert len(table) == 120
    snap = read_lammps_dump(tmp_path / "snap.dump")
    cells = vt.ParticleCells(snap.positions, snap.radii, box=snap.box)
    assert np.array_equal(table["id"], snap.ids)
    assert np.allclose(table["volume"], cells.volumes, rtol=1e-15)
    assert abs(table["volume"].sum() / 108.0 - 1) < 1e-12
    assert np.allclose(table["solid_fraction"], 4 / 3 * np.pi * 0.3 ** 3 / table["volume"], rtol=1e-14)
    png = out.with_suffix(".png")
    assert png.exists() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# -- hand-written dumps --------------------------------------------------------------------
DUMP = """ITEM: UNITS
lj
ITEM: TIMESTEP
100
ITEM: NUMBER OF ATOMS
3
ITEM: BOX BOUNDS {flags}
{bounds}
ITEM: ATOMS {cols}
{atoms}
"""


def _write(tmp_path, name="a.dump", flags="pp pp pp", bounds="0 2\n0 2\n0 2", cols="id x y z radius",
           atoms="3 1.5 1.5 1.5 0.3\n1 0.5 0.5 0.5 0.1\n2 1.5 0.5 0.5 0.2"):
    p = tmp_path / name
    p.write_text(DUMP.format(flags=flags, bounds=bounds, cols=cols, atoms=atoms))
    return p


def test_dump_sorted_by_id_and_units_skipped(tmp_path):
    snap = read_particles(_write(tmp_path))
    assert snap.timestep == 100
    assert snap.ids.tolist() == [1, 2, 3]
    assert snap.positions.tolist() == [[0.5, 0.5, 0.5], [1.5, 0.5, 0.5], [1.5, 1.5, 1.5]]
    assert snap.radii.tolist() == [0.1, 0.2, 0.3]


def test_dump_triclinic_bounds_rule(tmp_path):
    # xy = 1, xz = -0.5, yz = 0.25: xlo_bound = xlo + min(0, xy, xz, xy + xz) = xlo - 0.5, ...
    p = _write(tmp_path, flags="xy xz yz pp pp ff", bounds="-0.5 3.0 1.0\n0 2.25 -0.5\n0 2 0.25")
    box = read_lammps_dump(p).box
    assert box.lo.tolist() == [0.0, 0.0, 0.0]
    assert box.lengths.tolist() == [2.0, 2.0, 2.0]
    assert box.tilt.tolist() == [1.0, -0.5, 0.25]
    assert box.periodic == (True, True, False)


@pytest.mark.parametrize("kw, match", [
    (dict(flags="abc origin pp pp pp", bounds="2 0 0 0\n0 2 0 0\n0 0 2 0"), "general triclinic"),
    (dict(flags="pp pf pp"), "bad boundary flag"),
    (dict(cols="id x y radius", atoms="1 0.5 0.5 0.1\n2 1.5 0.5 0.2\n3 1.5 1.5 0.3"), "no position columns"),
    (dict(atoms="1 0.5 0.5 0.5 0.1\n2 1.5 0.5 0.5"), "columns|atoms"),
])
def test_dump_errors(tmp_path, kw, match):
    with pytest.raises(ValueError, match=match):
        read_lammps_dump(_write(tmp_path, **kw))


def test_dump_diameter_and_missing_radius(tmp_path):
    snap = read_particles(_write(tmp_path, cols="id x y z diameter"))
    assert snap.radii.tolist() == [0.05, 0.1, 0.15]
    p = _write(tmp_path, "b.dump", cols="id x y z type")
    assert read_particles(p).radii is None
    assert main(["voronoi", str(p), "--no-plot", "--out", str(tmp_path / "b")]) == 2
    assert main(["voronoi", str(p), "--no-plot", "--radius", "0.2", "--out", str(tmp_path / "b")]) == 0
    assert np.isclose(np.genfromtxt(tmp_path / "b.csv", delimiter=",", names=True)["volume"].sum(), 8.0)


def test_csv_and_npy(tmp_path):
    rng = np.random.default_rng(5)
    data = np.column_stack([rng.uniform(0, 3, (40, 3)), rng.uniform(0.1, 0.3, 40)])
    np.save(tmp_path / "p.npy", data)
    np.savetxt(tmp_path / "p.csv", data, delimiter=",", header="x,y,z,radius", comments="")
    np.savetxt(tmp_path / "q.txt", np.column_stack([np.arange(40) + 10, data]))
    a = read_particles(tmp_path / "p.npy")
    b = read_particles(tmp_path / "p.csv")
    c = read_particles(tmp_path / "q.txt")
    for s in (a, b, c):
        assert np.allclose(s.positions, data[:, :3], rtol=1e-15) and np.allclose(s.radii, data[:, 3], rtol=1e-15)
        assert s.box is None
    assert c.ids.tolist() == list(range(10, 50))
    rec = np.zeros(40, dtype=[("x", float), ("y", float), ("z", float), ("diameter", float)])
    for k, n in enumerate("xyz"):
        rec[n] = data[:, k]
    rec["diameter"] = 2 * data[:, 3]
    np.save(tmp_path / "r.npy", rec)
    assert np.allclose(read_particles(tmp_path / "r.npy").radii, data[:, 3])
    with pytest.raises(ValueError, match="6 columns without a header"):
        np.savetxt(tmp_path / "bad.txt", np.zeros((3, 6)))
        read_particles(tmp_path / "bad.txt")
    # The CLI with a box for a CSV file: periodic, the volumes tile it.
    assert main(["voronoi", str(tmp_path / "p.csv"), "--box", "3", "--no-plot", "--out", str(tmp_path / "o")]) == 0
    t = np.genfromtxt(tmp_path / "o.csv", delimiter=",", names=True, dtype=None, encoding=None)
    assert abs(t["volume"].sum() / 27.0 - 1) < 1e-12
    assert main(["voronoi", str(tmp_path / "p.csv"), "--box", "0,3,0,3,0,3", "--periodic", "ppf", "--no-plot",
                 "--out", str(tmp_path / "o2")]) == 0
    assert main(["voronoi", str(tmp_path / "p.csv"), "--box", "3", "--periodic", "pxq", "--no-plot"]) == 2


def test_lammps_box_helper():
    box = lammps_box([[0, 4], [1, 3], [-1, 1]], ["pp", "fs", "mm"], False)
    assert box.periodic == (True, False, False) and box.volume == 16.0
