"""A cat's day measured: run the whole graph (lockstep), record it, and print its posture
budget from the recorded state next to pet cats' (Smit et al. 2024), with bout lengths, mode
and skill switches per minute and falls (Markdown + JSON + a stacked-bar PNG).

    python scripts/behaviour_budget.py --personality house_cat --minutes 60 --seed 11

Runs ``petcat_tools.measure_rollout`` with the personality and writes to
``runs/behaviour/<personality>_seed<S>/`` (``rollout_table.md``, ``rollout.json``,
``posture_budget.png``, the recording). Several runs side by side, with their mean and the
difference from Smit et al.::

    python scripts/behaviour_budget.py --summarize runs/behaviour/house_cat_seed2[123] \
        --png docs/media/house_cat_budget.png
"""

from __future__ import annotations

import argparse
import json
import pathlib

import numpy as np

from petcat_brain import posture
from petcat_brain.personality import DEFAULT, bundled
from petcat_tools import measure_rollout, rollout_report

REPO = pathlib.Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--personality", default=DEFAULT,
                   help=f"{', '.join(bundled())} or a YAML file of your own")
    p.add_argument("--minutes", type=float, default=10.0, help="simulated minutes analysed")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out-dir", type=pathlib.Path, default=None,
                   help="default runs/behaviour/<personality>_seed<S>")
    p.add_argument("--summarize", type=pathlib.Path, nargs="+", default=None, metavar="DIR",
                   help="run nothing: tabulate these runs' rollout.json side by side")
    p.add_argument("--png", type=pathlib.Path, default=None,
                   help="with --summarize: write their stacked bars here")
    args = p.parse_args(argv)
    if args.summarize:
        return summarize(args.summarize, args.png)
    if args.minutes <= 0:
        p.error("--minutes must be > 0")
    name = pathlib.Path(args.personality).stem
    out = args.out_dir or REPO / "runs" / "behaviour" / f"{name}_seed{args.seed}"
    return measure_rollout.main(["--duration", str(60.0 * args.minutes), "--seed",
                                 str(args.seed), "--personality", args.personality,
                                 "--out-dir", str(out)])


def _row(report: dict) -> dict[str, object]:
    pose = report["posture"]
    lying, naps = pose["lying_bouts"], pose["naps"]
    return {**posture.smit_budget(pose["budget_percent"]),
            "crouched": pose["budget_percent"].get("crouched", 0.0),
            "lying median / longest (s)": (lying.get("median_s"), lying.get("longest_s")),
            "naps in a comfort spot": (naps["in_comfort_spot"], naps["naps"]),
            "mode switches / min": report["mode_switches_per_min"],
            "falls": report["falls"],
            "eating posture away from the bowl (s)": pose.get("head_down_away_from_bowl_s"),
            "ball moved by the cat (m)": pose.get("ball_pushed_m")}


def _cell(value: object) -> str:
    if value is None:
        return "-"
    if isinstance(value, tuple):
        a, b = value
        return "-" if a is None else (f"{a:.0f} / {b:.0f}" if isinstance(a, float)
                                      else f"{a} of {b}")
    return f"{value:.1f}" if isinstance(value, float) else str(value)


def summarize(dirs: list[pathlib.Path], png: pathlib.Path | None = None) -> int:
    """Print the runs in ``dirs`` side by side (Markdown), with the mean of the six
    behaviours and their difference from Smit et al. 2024."""
    reports, labels = [], []
    for d in dirs:
        path = d / "rollout.json"
        if not path.is_file():
            raise SystemExit(f"{path}: no rollout.json (run behaviour_budget.py first)")
        data = json.loads(path.read_text())
        reports.append(data["report"])
        labels.append(f"{pathlib.Path(data['args'].get('personality', '?')).stem} seed "
                      f"{data['args'].get('seed', '?')}")
    rows = [_row(r) for r in reports]
    head = "| % of the time | " + " | ".join(labels) + " | mean | pet cats | mean - pet cats |"
    lines = [head, "|---" * (len(labels) + 4) + "|"]
    for name, theirs in posture.SMIT_2024.items():
        values = [r[name] for r in rows]
        mean = float(np.mean(values))
        label = "standing (incl. crouched)" if name == "standing" else name
        lines.append(f"| {label} | " + " | ".join(f"{v:.1f}" for v in values)
                     + f" | {mean:.1f} | {theirs:.1f} | {mean - theirs:+.1f} |")
    for key in [k for k in rows[0] if k not in posture.SMIT_2024]:
        lines.append(f"| {key} | " + " | ".join(_cell(r[key]) for r in rows) + " | | | |")
    print("\n".join(lines))
    if png is not None:
        rollout_report.plot_budget(reports, png, labels=[lb.replace(" seed", "\nseed")
                                                         for lb in labels])
        print(f"wrote {png}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
