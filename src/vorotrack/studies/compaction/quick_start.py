"""Make the restart ``--quick`` starts from: a bare run of the die case from the shipped bed
down the stroke to step N, written with ``write_restart``, and ``die_quick.json`` saying what
made it (step, time, punch heights, LAMMPS version).  A developer's command; its result is
shipped in ``vorotrack/data/compact/``:

    python -m vorotrack.studies.compaction.quick_start --step 585000 --out src/vorotrack/data/compact

The step is chosen where a short window shows compaction: the loose bed's cells close, the
punch force starts to rise and the solid fraction climbs (0.404 mm of punch travel: most of
the 100 cells open, a punch force of a few mN; in the next 20,000 steps most cells close
and the force passes 0.2 N).
"""
from __future__ import annotations

import argparse
import json
import shutil
import tempfile
from pathlib import Path

from ... import __version__, _lammps
from .runner import DATA, DEFAULT_SEED, deck_variables

DEFAULT_STEP = 585_000


def make_quick_start(step: int, out: Path, np_: int = 1, name: str = "die_quick", env: dict | None = None,
                     launcher: list[str] | None = None) -> dict:
    """Run the bare mode from the shipped bed for ``step`` steps; write ``NAME.restart`` and
    ``NAME.json`` into ``out``; return the JSON (its ``zpunch0`` is what a run from the
    restart needs: ``runner.restart_start``).  ``env`` and ``launcher`` go to ``_lammps.run``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="vorotrack_quick_") as tmp:
        start = {"kind": "data", "file": str(DATA / "die_bed.data"), "step": 0}
        v = deck_variables("bare", None, None, step, start, thermo_every=max(1, step // 100),
                           voronoi_every=100, check_every=0)
        v.update(writerestart=1, restartout=f"{name}.restart")
        lmp = _lammps.run(DATA / "in.compact", tmp, v, np_, log="lammps.out", progress_steps=step,
                          desc="quick start", env=env, launcher=launcher)
        rows = lmp.thermo()
        shutil.copy(Path(tmp) / f"{name}.restart", out / f"{name}.restart")
    version = next((line.split("(", 1)[1].split(")")[0] for line in lmp.stdout.splitlines()
                    if line.startswith("LAMMPS (")), "unknown")
    # the deck prints z0 with all digits (the thermo rows carry about ten)
    z0 = float(next(line.rsplit(":", 1)[1] for line in lmp.stdout.splitlines()
                    if line.startswith("punch height at time 0:")))
    info = {"step": int(rows[-1]["Step"]), "time_s": rows[-1]["Time"],
            "zpunch0": z0, "zpunch": rows[-1]["v_zpunch"], "travel_m": z0 - rows[-1]["v_zpunch"],
            "punch_force_N": rows[-1]["v_fpunch"], "bed": "die_bed.data", "seed": DEFAULT_SEED,
            "lammps": version, "vorotrack": __version__,
            "made_by": f"python -m vorotrack.studies.compaction.quick_start --step {step}"}
    (out / f"{name}.json").write_text(json.dumps(info, indent=1) + "\n")
    return info



def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vorotrack.studies.compaction.quick_start",
                                 description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--step", type=int, default=DEFAULT_STEP, help=f"steps down the stroke (default {DEFAULT_STEP:,})")
    ap.add_argument("--out", type=Path, default=DATA, help="where to write die_quick.restart and die_quick.json")
    ap.add_argument("--np", type=int, default=1, help="MPI ranks")
    args = ap.parse_args(argv)
    info = make_quick_start(args.step, args.out, args.np)
    print(json.dumps(info, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
