"""``python -m shared_attention.evaluation.rescore RUN_DIR...``: score recorded runs again with today's rules.

Each run directory that ``eval`` or ``launch`` made keeps what its score was computed from
(``evaluation/scoring_record.py``: data only, type-checked on reading). A change of the scoring is
then measured on the very runs it is meant to judge, without running them again; a change of the
system still needs a new ``eval``.

Prints a row per (run, person), every wrong phase, and the pooled phase accuracy. A run directory
without a readable record (missing, corrupt, foreign, another version) is one line on stderr, and
the exit code is then 2; 1 when no phase was scored; 0 otherwise.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from shared_attention.evaluation.head_errors import view_point_of
from shared_attention.evaluation.run import person_rows
from shared_attention.evaluation.scoring import score
from shared_attention.evaluation.scoring_record import load_record
from shared_attention.sim.world import load_scenario


def _scenario(run_dir: Path):
    """The run's scenario: its own file (a random scene is written there), else the one its launch
    names (a built-in name or a file path, in ``launch.json``)."""
    own = run_dir / "scenario.yaml"
    if own.exists():
        return load_scenario(own)
    try:
        name = json.loads((run_dir / "launch.json").read_text())["scenario"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ValueError(f"{run_dir}: no scenario.yaml, and no scenario named in launch.json ({e})") from None
    return load_scenario(name)


def rescore(run_dir: Path) -> list[dict]:
    """The rows ``eval`` would write for ``run_dir`` (per person), scored now."""
    rec = load_record(run_dir)
    knowledge = _scenario(run_dir).knowledge
    follow = knowledge.persons[0].name  # head_ctrl's default
    scores = score(rec, follow=follow, view_point=view_point_of(knowledge.robot))
    rows = person_rows({**scores, "run_dir": str(run_dir)})
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m shared_attention.evaluation.rescore", description=__doc__.splitlines()[0]
    )
    ap.add_argument("run_dirs", nargs="+", type=Path, help="directories eval made (runs/eval/<scenario>-<time>)")
    args = ap.parse_args(argv)
    phases = correct = 0
    refused = False
    for run_dir in args.run_dirs:
        try:
            rows = rescore(run_dir)
        except (OSError, ValueError) as e:
            print(f"error: {e}", file=sys.stderr)
            refused = True
            continue
        for r in rows:
            n, acc = r.get("phases", 0), r.get("phase_accuracy", 0.0)
            phases += n
            correct += round(acc * n)
            print(f"{run_dir.name:40s} {r.get('person', '-'):8s} phases {n:3d}  accuracy {acc:.3f}")
            for ph in r.get("phase_detail", []):
                if not ph.get("correct", True):
                    print(f"    wrong: {ph}")
    if phases:
        print(f"pooled: {correct}/{phases} = {correct / phases:.3f}")
    return 2 if refused else (0 if phases else 1)


if __name__ == "__main__":
    raise SystemExit(main())
