"""The package layout the shells keep: the studies never import the command line (they use
vorotrack.cli_helpers), and only vorotrack._lammps starts LAMMPS processes."""
from __future__ import annotations

import ast
from pathlib import Path

import vorotrack

PACKAGE = Path(vorotrack.__file__).resolve().parent


def _imports(path: Path) -> set[str]:
    """Absolute names of every module ``path`` imports (relative imports resolved)."""
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    package = parts[:-1]            # a module's package; for __init__.py the package itself
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = list(package[:len(package) - node.level + 1]) if node.level else []
            mod = ".".join(base + ([node.module] if node.module else []))
            names.add(mod)
            names |= {f"{mod}.{a.name}" for a in node.names}
    return names


def _study_modules() -> list[Path]:
    mods = sorted((PACKAGE / "studies").rglob("*.py"))
    assert len(mods) >= 10, mods          # the studies and the compaction package are there
    return mods


def test_the_import_parser_sees_relative_and_nested_imports():
    names = _imports(PACKAGE / "studies" / "compaction" / "command.py")
    assert "vorotrack.cli_helpers" in names and "vorotrack._lammps" in names
    assert "vorotrack.studies.compaction.runner" in names


def test_no_study_imports_the_cli():
    for path in _study_modules():
        bad = {n for n in _imports(path) if n == "vorotrack.cli" or n.startswith("vorotrack.cli.")}
        assert not bad, (path, bad)


def test_only_the_lammps_helper_starts_processes():
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.name == "_lammps.py":
            continue
        assert "subprocess" not in _imports(path), path


def test_the_public_api_is_typed():
    """py.typed is shipped and every parameter of the main entry points is annotated."""
    import inspect

    assert (PACKAGE / "py.typed").exists()
    for fn in (vorotrack.cell_volume, vorotrack.cell_geometry, vorotrack.cell_volumes,
               vorotrack.cell_geometries, vorotrack.VolumeTracker.step, vorotrack.ParticleCells.__init__,
               vorotrack.Box.__init__):
        params = [p for p in inspect.signature(fn).parameters.values() if p.name != "self"]
        missing = [p.name for p in params if p.annotation is inspect.Parameter.empty]
        assert not missing, (fn.__qualname__, missing)
        assert "ArrayLike" in str(inspect.signature(fn)), fn.__qualname__
