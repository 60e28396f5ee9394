"""Configure, build and run the C++ tests (tests/cpp, ctest) twice: plain -O2 and under
AddressSanitizer + UndefinedBehaviorSanitizer (with float-cast-overflow), all compiled with
-Wall -Wextra -Werror."""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

SOURCE = Path(__file__).resolve().parent / "cpp"
TIMEOUT = {"configure": 300, "build": 1200, "test": 1200}  # seconds per step


def _run(step: str, cmd: list[str], cwd: Path) -> str:
    try:
        proc = subprocess.run(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True, timeout=TIMEOUT[step])
    except subprocess.TimeoutExpired as exc:
        out = exc.stdout.decode() if isinstance(exc.stdout, bytes) else (exc.stdout or "")
        pytest.fail(f"{step} timed out after {TIMEOUT[step]} s: {' '.join(cmd)}\n{out[-20000:]}")
    print(proc.stdout)
    assert proc.returncode == 0, (
        f"{step} failed (exit {proc.returncode}): {' '.join(cmd)}\n{proc.stdout[-20000:]}")
    return proc.stdout


@pytest.mark.parametrize("sanitize", [False, True], ids=["O2", "asan+ubsan"])
def test_cpp_ctest(tmp_path, sanitize):
    cmake, ctest = shutil.which("cmake"), shutil.which("ctest")
    assert cmake and ctest, "cmake and ctest must be on PATH (pip install cmake)"
    build = tmp_path / "build"
    configure = [cmake, "-S", str(SOURCE), "-B", str(build),
                 f"-DVOROTRACK_SANITIZE={'ON' if sanitize else 'OFF'}"]
    if shutil.which("ninja"):
        configure += ["-G", "Ninja"]
    _run("configure", configure, tmp_path)
    jobs = str(max(1, min(4, os.cpu_count() or 1)))
    _run("build", [cmake, "--build", str(build), "-j", jobs], tmp_path)
    out = _run("test", [ctest, "--test-dir", str(build), "--output-on-failure", "-j", jobs], tmp_path)
    # the suite really ran: the core's groups and the header-only FCC example
    for name in ("core.known_cells", "core.degenerate", "core.gradient", "core.batch",
                 "core.limits", "core.no_allocation", "core.tracker", "fcc_example",
                 "restore.header", "restore.cell_state", "restore.format2", "restore.mutations",
                 "restore.batch_inputs", "tracked_cells", "tracking.untied_gradient", "tracking.untied_tracking",
                 "tracking.untied_state", "tracking.format3", "tracking.open_cells", "tracking.folded_step",
                 "face_certificates"):
        assert name in out, f"ctest did not run {name}:\n{out}"
    assert "100% tests passed" in out, out
