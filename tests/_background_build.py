"""Builds that run in the background while the rest of the suite runs.

The C++ tests compile the whole header-only core several times (plain -O2 and under the
sanitizers); run in line they would keep one core busy for minutes while the other idles,
because most Python tests use one core.  The session fixture in conftest.py starts each
build at the start of the run (only when a test that needs it is selected) at a lower CPU
priority, and the tests that need a build run last and wait for it."""
from __future__ import annotations

import shutil
import subprocess
import threading
from dataclasses import dataclass, field
from pathlib import Path

# Lower priority than the tests in the foreground, so the build takes the idle core; not
# so low that a busy machine starves it (at 10 it barely ran beside other jobs).
BUILD_NICENESS = 5


@dataclass
class Step:
    name: str           # "configure", "build", ...
    cmd: list[str]
    timeout: float      # seconds


@dataclass
class BackgroundBuild:
    """A sequence of commands (e.g. configure, build) run in a thread in `cwd`."""
    cwd: Path
    steps: list[Step]
    output: list[str] = field(default_factory=list)
    failure: str | None = None   # what failed: the step's name, command, exit code or timeout
    _thread: threading.Thread | None = None
    _proc: subprocess.Popen | None = None
    _stopped: bool = False

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        nice = ["nice", "-n", str(BUILD_NICENESS)] if shutil.which("nice") else []
        for step in self.steps:
            if self._stopped:
                self.failure = self.failure or "stopped before it finished"
                return
            try:
                self._proc = subprocess.Popen(nice + step.cmd, cwd=self.cwd, stdout=subprocess.PIPE,
                                              stderr=subprocess.STDOUT, text=True)
            except OSError as exc:
                self.failure = f"{step.name} could not start: {' '.join(step.cmd)}: {exc}"
                return
            try:
                out, _ = self._proc.communicate(timeout=step.timeout)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                out, _ = self._proc.communicate()
                self.output.append(out or "")
                self.failure = f"{step.name} timed out after {step.timeout} s: {' '.join(step.cmd)}"
                return
            self.output.append(out or "")
            if self._proc.returncode != 0:
                self.failure = f"{step.name} failed (exit {self._proc.returncode}): {' '.join(step.cmd)}"
                return

    def stop(self) -> None:
        """End the build (at the end of the session, if no test waited for it)."""
        self._stopped = True
        if self._proc is not None and self._proc.poll() is None:
            self._proc.kill()
        if self._thread is not None:
            self._thread.join(30)

    def wait(self, timeout: float) -> None:
        """Wait for the build; a build that never started or is still running after
        `timeout` seconds is a failure."""
        if self._thread is None:
            self.failure = self.failure or "the build was never started"
            return
        self._thread.join(timeout)
        if self._thread.is_alive():
            self.failure = f"the build still runs after waiting {timeout} s"

    def log(self) -> str:
        return "".join(self.output)
