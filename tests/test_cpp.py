"""Configure, build and run the C++ tests (tests/cpp, ctest) twice: plain -O2 and under
AddressSanitizer + UndefinedBehaviorSanitizer (with float-cast-overflow), all compiled with
-Wall -Wextra -Werror.  Both builds start in the background at the start of the session
(conftest.py, _background_build.py); these tests run last and wait for them."""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

from _background_build import BackgroundBuild, Step

SOURCE = Path(__file__).resolve().parent / "cpp"
TIMEOUT = {"configure": 300, "build": 2400, "test": 1200}  # seconds per step (hang guards)
CONFIGURATIONS = {"O2": False, "asan+ubsan": True}         # id: sanitized


def _jobs() -> str:
    return str(max(1, min(4, os.cpu_count() or 1)))


def start_builds(tmp_path_factory) -> dict[str, BackgroundBuild]:
    """Start the configure + build of every configuration, one after the other in one
    background thread each (a missing cmake is reported by the tests)."""
    cmake = shutil.which("cmake")
    builds = {}
    if not cmake:
        return builds
    for cid, sanitize in CONFIGURATIONS.items():
        work = tmp_path_factory.mktemp(f"cpp-{'san' if sanitize else 'o2'}")
        build = work / "build"
        configure = [cmake, "-S", str(SOURCE), "-B", str(build),
                     f"-DVOROTRACK_SANITIZE={'ON' if sanitize else 'OFF'}"]
        if shutil.which("ninja"):
            configure += ["-G", "Ninja"]
        b = BackgroundBuild(work, [Step("configure", configure, TIMEOUT["configure"]),
                                   Step("build", [cmake, "--build", str(build), "-j", _jobs()],
                                        TIMEOUT["build"])])
        b.start()
        builds[cid] = b
    return builds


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


@pytest.mark.parametrize("cid", list(CONFIGURATIONS))
def test_cpp_ctest(cid, background_builds):
    cmake, ctest = shutil.which("cmake"), shutil.which("ctest")
    assert cmake and ctest, "cmake and ctest must be on PATH (pip install cmake)"
    build = background_builds[cid]
    build.wait(TIMEOUT["configure"] + TIMEOUT["build"])
    print(build.log())
    assert build.failure is None, f"{build.failure}\n{build.log()[-20000:]}"
    out = _run("test", [ctest, "--test-dir", str(build.cwd / "build"), "--output-on-failure",
                        "-j", _jobs()], build.cwd)
    # the suite really ran: the core's groups and the header-only FCC example
    for name in ("core.known_cells", "core.degenerate", "core.gradient", "core.batch",
                 "core.limits", "core.no_allocation", "core.tracker", "fcc_example",
                 "restore.header", "restore.cell_state", "restore.format2", "restore.mutations",
                 "restore.batch_inputs", "tracked_cells", "tracking.untied_gradient", "tracking.untied_tracking",
                 "tracking.untied_state", "tracking.format3", "tracking.open_cells", "tracking.folded_step",
                 "face_certificates"):
        assert name in out, f"ctest did not run {name}:\n{out}"
    assert "100% tests passed" in out, out
