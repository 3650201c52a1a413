"""Policies trained to expect faults against policies trained nominally and then helped after
the fault (issue 25): on the faults both studies ran, each system's success per training seed,
as a mean over seeds with its 95 % t-interval.

    tools/venv.sh python tools/robust_vs_adaptation.py docs/results/studies/robust \
        docs/results/studies/closed-loop-force --out docs/results/robust-vs-adaptation

The first folder is the robust study's (its results.csv sweep rows and closed_loop.csv with the
response `none`: zero-shot); the second a closed-loop study's (closed_loop.csv: `none`,
`oracle` = the affected agent re-adapted for 10 K steps and switched in at the onset,
`diagnosed` = switched in where the diagnosis isolates). The two studies trained different
parents (the robust study on the averaged-actor recipe, the closed-loop study on the plain one)
and ran different episodes (20 per seed in a sweep cell, 50 in a closed-loop cell): compare
systems within a row, and read a difference across studies as the order of size it is.
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from modbot.files import write_atomic
from modbot.markdown import markdown_table
from modbot.eval.stats import mean_interval

# The faults both ran: a closed-loop scenario and where the robust study has it (a sweep cell
# from the first step, or its own zero-shot scenario).
FAULTS = (("weak-joint3", ("sweep", "weak_motor scale=0.25 @ panda_joint3")),
          ("weak-joint5", ("sweep", "weak_motor scale=0.5 @ panda_joint5")),
          ("weak-joint3-mid", ("zero-shot", "weak-joint3-mid")))
ROBUST_ARMS = (("nominal training", "{system}-averaged"),
               ("fault-randomized", "{system}-robust"),
               ("fault-randomized + residual observation", "{system}-robust-aware"))
SYSTEMS = (("two agents", "grasp-two-sac"), ("one agent", "grasp-centralized-sac"))


def _read(path: Path) -> list[dict[str, str]]:
    if not path.is_file():
        return []
    with open(path) as f:
        return list(csv.DictReader(f))


def robust_values(folder: Path) -> dict[tuple[str, str], list[float]]:
    """(experiment, fault) → per-seed success in the robust study."""
    out: dict[tuple[str, str], list[float]] = defaultdict(list)
    rows = _read(folder / "results.csv")
    closed = _read(folder / "closed_loop.csv")
    for fault, (kind, key) in FAULTS:
        if kind == "sweep":
            for r in sorted(rows, key=lambda r: int(r["seed"])):
                if r["kind"] == "sweep" and r["condition"] == key:
                    out[(r["experiment"], fault)].append(float(r["success_rate"]))
        else:
            by: dict[tuple[str, int], list[float]] = defaultdict(list)
            for r in closed:
                if r["fault"] == key and r["response"] == "none":
                    by[(r["experiment"], int(r["seed"]))].append(float(r["success"]))
            for (experiment, _), values in sorted(by.items()):
                out[(experiment, fault)].append(float(np.mean(values)))
    return out


def closed_loop_values(folder: Path) -> dict[tuple[str, str, str], list[float]]:
    """(experiment, fault, response) → per-seed success in the closed-loop study."""
    by: dict[tuple[str, str, str, int], list[float]] = defaultdict(list)
    for r in _read(folder / "closed_loop.csv"):
        by[(r["experiment"], r["fault"], r["response"], int(r["seed"]))].append(
            float(r["success"]))
    out: dict[tuple[str, str, str], list[float]] = defaultdict(list)
    for (experiment, fault, response, _), values in sorted(by.items()):
        out[(experiment, fault, response)].append(float(np.mean(values)))
    return out


def cell(values: list[float]) -> str:
    if not values:
        return "–"
    ci = mean_interval(values) if len(values) > 1 else None
    return f"{np.mean(values):.0%}" + ("" if ci is None else
                                       f" ({max(0, ci[1]):.0%}–{min(1, ci[2]):.0%})") + \
        f", n = {len(values)}"


def table(robust: Path, closed: Path) -> list[str]:
    r, c = robust_values(robust), closed_loop_values(closed)
    header = ["fault", "system", *(label for label, _ in ROBUST_ARMS),
              "closed loop: none", "oracle (affected agent re-adapted)", "diagnosed"]
    rows = []
    for fault, _ in FAULTS:
        for label, system in SYSTEMS:
            rows.append([fault, label,
                         *(cell(r.get((pattern.format(system=system), fault), []))
                           for _, pattern in ROBUST_ARMS),
                         *(cell(c.get((system, fault, response), []))
                           for response in ("none", "oracle", "diagnosed"))])
    return markdown_table(header, rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robust", type=Path, help="the robust study's folder")
    parser.add_argument("closed_loop", type=Path, help="a closed-loop study's folder")
    parser.add_argument("--out", type=Path, help="write table.md there")
    args = parser.parse_args(argv)
    for folder in (args.robust, args.closed_loop):
        if not (folder / "results.csv").is_file():
            print(f"error: {folder}: not a study folder (no results.csv)", file=sys.stderr)
            return 2
    lines = ["Success per training seed, mean over seeds (95 % t-interval over seeds), n seeds. "
             "Made by `tools/venv.sh python tools/robust_vs_adaptation.py "
             f"{args.robust} {args.closed_loop}`.", "", *table(args.robust, args.closed_loop)]
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        write_atomic(args.out / "table.md", text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
