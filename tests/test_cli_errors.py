"""Bad input to every ``vorotrack`` command is one line on stderr naming the file or the
option, exit status 2, no traceback: a directory or a binary file as input, ``--out``
naming an existing file or a place that cannot be written, lists and numbers that do not
parse or lie out of range."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from vorotrack.cli import main

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _error(capsys, argv) -> str:
    """Run the CLI in-process; assert exit status 2 and one line on stderr; return it."""
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse's errors
        rc = exc.code
    captured = capsys.readouterr()
    assert rc == 2, (rc, captured.out, captured.err)
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    line = lines[0]
    assert line.startswith(f"vorotrack {argv[0]}: error: "), line
    assert "Traceback" not in line and "np.float64" not in line
    return line


@pytest.fixture()
def binary_file(tmp_path) -> Path:
    p = tmp_path / "noise.txt"
    p.write_bytes(bytes(range(256)) * 4)
    return p


@pytest.fixture()
def a_file(tmp_path) -> Path:
    p = tmp_path / "existing.txt"
    p.write_text("not a folder\n")
    return p


# ----------------------------------------------------------------------------- inputs

@pytest.mark.parametrize("command", ["volume", "voronoi"])
def test_directory_as_input(capsys, tmp_path, command):
    line = _error(capsys, [command, str(tmp_path)])
    assert str(tmp_path) in line and "is a directory" in line


@pytest.mark.parametrize("command", ["volume", "voronoi"])
def test_missing_input(capsys, tmp_path, command):
    line = _error(capsys, [command, str(tmp_path / "nothere.txt")])
    assert "nothere.txt" in line and "no such file" in line


@pytest.mark.parametrize("command", ["volume", "voronoi"])
def test_binary_input_names_the_file(capsys, binary_file, command):
    line = _error(capsys, [command, str(binary_file)] + (["--radius", "0.5"] if command == "voronoi" else []))
    assert str(binary_file) in line and "not a text file" in line


# ----------------------------------------------------------------------------- --out

FOLDER_COMMANDS = ["random-study", "update-rules", "compact"]


@pytest.mark.parametrize("command", FOLDER_COMMANDS)
def test_out_is_an_existing_file(capsys, a_file, command):
    line = _error(capsys, [command, "--out", str(a_file)])
    assert "--out" in line and str(a_file) in line and "existing file" in line


@pytest.mark.parametrize("command", FOLDER_COMMANDS + ["voronoi"])
def test_out_below_a_file_cannot_be_written(capsys, a_file, command):
    bad = a_file / "sub" / "out"
    argv = [command, "--out", str(bad)]
    if command == "voronoi":
        argv = [command, str(EXAMPLES / "cube.txt"), "--radius", "0.5", "--out", str(bad)]
    line = _error(capsys, argv)
    assert "--out" in line and str(bad) in line and "cannot be created" in line


def test_voronoi_out_is_a_folder(capsys, tmp_path):
    line = _error(capsys, ["voronoi", str(EXAMPLES / "cube.txt"), "--radius", "0.5", "--out", str(tmp_path)])
    assert "--out" in line and "is a folder" in line


# ----------------------------------------------------------------------------- numbers

@pytest.mark.parametrize("argv,option,words", [
    (["random-study", "--n", "6-x"], "--n", "'6-x' is not an integer"),
    (["random-study", "--n", "21"], "--n", "outside 4..16"),
    (["random-study", "--n", "9-7"], "--n", "is empty"),
    (["random-study", "--rho", "abc"], "--rho", "'abc' is not a number"),
    (["random-study", "--rho", "1,60"], "--rho", "in (0, 50)"),
    (["random-study", "--rho", "nan"], "--rho", "not a finite number"),
    (["random-study", "--polyhedra", "0"], "--polyhedra", "at least 1"),
    (["random-study", "--timing-repeats", "x"], "--timing-repeats", "not an integer"),
    (["random-study", "--engines", "quick"], "--engines", "unknown engine 'quick'"),
    (["update-rules", "--n", "6-x"], "--n", "'6-x' is not an integer"),
    (["update-rules", "--epsilons", "abc"], "--epsilons", "'abc' is not a number"),
    (["update-rules", "--tols", "2"], "--tols", "in (0, 1)"),
    (["update-rules", "--steps", "5"], "--steps", "at least 10"),
    (["compact", "--epsilon", "abc"], "--epsilon", "'abc' is not a number"),
    (["compact", "--tol", "1.5"], "--tol", "in (0, 1)"),
    (["compact", "--modes", "fast"], "--modes", "unknown mode 'fast'"),
    (["compact", "--steps", "0"], "--steps", "at least 1"),
    (["compact", "--check-every", "-1"], "--check-every", "at least 0"),
    (["compact", "--np", "two"], "--np", "not an integer"),
    (["voronoi", str(EXAMPLES / "cube.txt"), "--radius", "-1"], "--radius", "positive number, got -1"),
    (["voronoi", str(EXAMPLES / "cube.txt"), "--cutoff", "abc"], "--cutoff", "'abc' is not a number"),
    (["voronoi", str(EXAMPLES / "cube.txt"), "--threads", "0"], "--threads", "at least 1"),
    (["volume", str(EXAMPLES / "cube.txt"), "--engine", "quick"], "--engine", "invalid choice"),
])
def test_bad_number_names_the_option(capsys, argv, option, words):
    line = _error(capsys, argv)
    assert f"argument {option}:" in line and words in line


def test_errors_through_the_console_entry_point(tmp_path, binary_file):
    """The installed command: exit status 2, one line, no traceback."""
    for argv in (["volume", str(tmp_path)], ["volume", str(binary_file)],
                 ["voronoi", str(EXAMPLES / "cube.txt"), "--radius", "-1"],
                 ["random-study", "--rho", "abc"]):
        proc = subprocess.run([sys.executable, "-m", "vorotrack", *argv], capture_output=True, text=True,
                              timeout=120, stdin=subprocess.DEVNULL)
        assert proc.returncode == 2, (argv, proc.stderr)
        assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr, proc.stderr


def test_a_reader_error_names_the_file(capsys, tmp_path):
    """A text file that is no table: the reader's message, prefixed with the file."""
    p = tmp_path / "words.txt"
    p.write_text("these are\nnot numbers at all\n")
    for command in ("volume", "voronoi"):
        line = _error(capsys, [command, str(p)] + (["--radius", "0.5"] if command == "voronoi" else []))
        assert str(p) in line
