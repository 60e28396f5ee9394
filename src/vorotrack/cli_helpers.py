"""What every ``vorotrack`` command shares: argument types that reject bad values with a
one-line message naming the option, the parser that prints that line (exit status 2, no
usage dump, no traceback), a progress bar, and the run -> tables -> figures -> report
flow of the studies.  The studies import this module, never :mod:`vorotrack.cli`."""
from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path
from typing import Callable

#: Exit status of every usage or input error (argparse's convention).
USAGE_ERROR = 2


class ArgumentParser(argparse.ArgumentParser):
    """An argparse parser whose errors are one line, ``prog: error: message``, exit 2."""

    def error(self, message: str):  # noqa: D401 - argparse's hook
        self.exit(USAGE_ERROR, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def fail(command: str, message: str) -> int:
    """Print the one-line error of ``vorotrack COMMAND`` and return its exit status."""
    print(f"vorotrack {command}: error: {message}", file=sys.stderr)
    return USAGE_ERROR


# ----------------------------------------------------------------------------- numbers

def _finite(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return v


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None


def int_at_least(low: int) -> Callable[[str], int]:
    """An argparse type: an integer >= low."""
    def parse(text: str) -> int:
        v = _integer(text)
        if v < low:
            raise argparse.ArgumentTypeError(f"must be at least {low}, got {text}")
        return v
    parse.__name__ = f"integer >= {low}"
    return parse


def positive_float(text: str) -> float:
    """An argparse type: a finite number > 0."""
    v = _finite(text)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return v


def int_list(low: int | None = None, high: int | None = None, why: str = "") -> Callable[[str], tuple]:
    """An argparse type: '6-14' or '6,8,10' (or both, '6-8,12') -> a tuple of ints, each
    in [low, high] when given (``why`` is added to the message when not)."""
    def parse(text: str) -> tuple:
        out = []
        for part in (p.strip() for p in text.split(",")):
            a, dash, b = part.partition("-")
            try:
                values = range(int(a), int(b) + 1) if dash else [int(part)]
            except ValueError:
                raise argparse.ArgumentTypeError(
                    f"{part!r} is not an integer or a range like 6-14 (a list: 6,8,10)") from None
            if dash and not values:
                raise argparse.ArgumentTypeError(f"the range {part!r} is empty")
            out.extend(values)
        bad = [v for v in out if (low is not None and v < low) or (high is not None and v > high)]
        if bad:
            raise argparse.ArgumentTypeError(f"{bad[0]} is outside {low}..{high}" + (f": {why}" if why else ""))
        return tuple(out)
    return parse


def float_list(low: float = -math.inf, high: float = math.inf,
               what: str = "values") -> Callable[[str], tuple]:
    """An argparse type: '1e-3,1e-2' -> a tuple of finite floats, each in (low, high)."""
    def parse(text: str) -> tuple:
        out = []
        for part in (p.strip() for p in text.split(",")):
            v = _finite(part) if part else None
            if v is None:
                raise argparse.ArgumentTypeError(f"empty entry in {text!r}")
            if not (low < v < high):
                bounds = (f"> {low:g}" if high == math.inf else f"in ({low:g}, {high:g})")
                raise argparse.ArgumentTypeError(f"{what} must be {bounds}, got {part}")
            out.append(v)
        return tuple(out)
    return parse


# ----------------------------------------------------------------------------- files

def input_file(text: str) -> Path:
    """An argparse type: an existing, readable regular file."""
    p = Path(text)
    if not p.exists():
        raise argparse.ArgumentTypeError(f"{text}: no such file")
    if p.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a directory, not a file")
    if not os.access(p, os.R_OK):
        raise argparse.ArgumentTypeError(f"{text}: not readable")
    return p


def _writable_ancestor(p: Path, text: str) -> None:
    """Raise unless the first existing ancestor of p is a writable directory."""
    q = p.absolute()
    while not q.exists():
        q = q.parent
    if not q.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: cannot be created, {q} is a file")
    if not os.access(q, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"{text}: cannot be written, {q} is not writable")


def output_folder(text: str) -> Path:
    """An argparse type: a folder that exists or can be created (not an existing file)."""
    p = Path(text)
    if p.exists() and not p.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is an existing file, not a folder")
    _writable_ancestor(p, text)
    return p


def output_prefix(text: str) -> Path:
    """An argparse type: a prefix PREFIX for PREFIX.csv, PREFIX.png, ... (not a folder)."""
    p = Path(text)
    if text.endswith(("/", os.sep)) or p.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a folder; give a file prefix such as {p / 'cells'}")
    _writable_ancestor(p.parent if str(p.parent) else Path("."), text)
    return p


# ----------------------------------------------------------------------------- commands

def add_command(subparsers, name: str, run: Callable, summary: str, description: str) -> ArgumentParser:
    """The parser of the command ``vorotrack NAME``: ``summary`` is its line in
    ``vorotrack --help``, ``description`` heads its own ``--help``; parsed arguments go to
    ``run(args)``."""
    p = subparsers.add_parser(name, help=summary, description=description)
    p.set_defaults(run=run)
    return p


def add_threads_option(p: argparse.ArgumentParser, what: str) -> None:
    """``--threads K``: worker threads for ``what`` (default all cores)."""
    p.add_argument("--threads", type=int_at_least(1), default=None,
                   help=f"threads for {what} (default: all cores)")


def add_seed_option(p: argparse.ArgumentParser, default: int, what: str = "seed of the random generator") -> None:
    """``--seed S`` with its default named in the help."""
    p.add_argument("--seed", type=int, default=default, help=f"{what} (default {default})")


def add_out_folder_option(p: argparse.ArgumentParser, default: str) -> None:
    """``--out OUT``: the output folder (default ./``default``)."""
    p.add_argument("--out", default=default, type=output_folder, help=f"output folder (default ./{default})")


# ----------------------------------------------------------------------------- studies

def progress_bar(total: int, desc: str, unit: str = "step"):
    """A tqdm bar on a terminal, nothing otherwise; returns (advance, close)."""
    if not sys.stderr.isatty():
        return (lambda k=1: None), (lambda: None)
    try:
        from tqdm import tqdm
    except ImportError:
        return (lambda k=1: None), (lambda: None)
    bar = tqdm(total=total, desc=desc, unit=unit)
    return bar.update, bar.close


def run_reported_study(out: Path, desc: str, total: int, run, write_tables, figures, report_text) -> list:
    """The common part of the study commands: ``run(progress=...)`` under a progress bar of
    ``total`` steps, then its tables, figures and report.md written to ``out`` and the
    report printed.  Returns the figure paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    advance, close = progress_bar(total, desc)
    try:
        result = run(progress=advance)
    except RuntimeError as exc:  # a jammed generator
        raise ValueError(str(exc)) from None
    finally:
        close()
    write_tables(result, out)
    paths = figures(result, out)
    text = report_text(result)
    (out / "report.md").write_text(text)
    print(text)
    return paths
