"""A cat's day measured: run the whole graph (lockstep), record it, and print its posture
budget from the recorded state next to pet cats' (Smit et al. 2024), with bout lengths, mode
and skill switches per minute and falls (Markdown + JSON + a stacked-bar PNG).

    python scripts/behaviour_budget.py --personality house_cat --minutes 60 --seed 11

Runs ``petcat_tools.measure_rollout`` with the personality and writes to
``runs/behaviour/<personality>_seed<S>/`` (``rollout_table.md``, ``rollout.json``,
``posture_budget.png``, the recording).
"""

from __future__ import annotations

import argparse
import pathlib

from petcat_brain.personality import DEFAULT, bundled
from petcat_tools import measure_rollout

REPO = pathlib.Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--personality", default=DEFAULT,
                   help=f"{', '.join(bundled())} or a YAML file of your own")
    p.add_argument("--minutes", type=float, default=10.0, help="simulated minutes analysed")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out-dir", type=pathlib.Path, default=None,
                   help="default runs/behaviour/<personality>_seed<S>")
    args = p.parse_args(argv)
    if args.minutes <= 0:
        p.error("--minutes must be > 0")
    name = pathlib.Path(args.personality).stem
    out = args.out_dir or REPO / "runs" / "behaviour" / f"{name}_seed{args.seed}"
    return measure_rollout.main(["--duration", str(60.0 * args.minutes), "--seed",
                                 str(args.seed), "--personality", args.personality,
                                 "--out-dir", str(out)])


if __name__ == "__main__":
    raise SystemExit(main())
