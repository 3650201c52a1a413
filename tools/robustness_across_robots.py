"""One table of robustness across robots (issue 26, item 4): per robot and experiment, the
nominal success and the mean success over the faulted cells of that arm's grasp sweep grid, by
fault class, as a mean over training seeds with its 95 % t-interval.

    tools/venv.sh python tools/robustness_across_robots.py \
        Panda=docs/results/sweep-grasp-panda-averaged UR5=docs/results/studies/arms-ur5 \
        xArm7=docs/results/studies/arms-xarm7 --out docs/results/robustness-across-robots

Each source is `LABEL=FOLDER`: a study folder (its results.csv, sweep rows) or a sweep folder
of `modbot faults sweep` (its cells.jsonl). A seed counts only with every cell of its grid;
each seed's figure is the mean over cells (20 episodes each), and the interval is over seeds.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections import defaultdict
from pathlib import Path

from modbot.markdown import markdown_table
from modbot.eval.stats import mean_interval
from modbot.files import write_atomic

CLASSES = (("nominal", lambda key, fault: key == "nominal"),
           ("locked", lambda key, fault: fault == "locked_joint" and "+" not in key),
           ("free", lambda key, fault: fault == "free_joint"),
           ("weak", lambda key, fault: fault == "weak_motor"),
           ("lock pairs", lambda key, fault: fault == "locked_joint" and "+" in key),
           ("all faulted", lambda key, fault: key != "nominal"))


def _rows(folder: Path) -> list[dict]:
    """(experiment, seed, key, fault, success_rate) of every sweep cell in a folder."""
    if (folder / "study.json").is_file():  # a study folder
        with (folder / "results.csv").open() as f:
            return [{"experiment": r["experiment"], "seed": int(r["seed"]), "key": r["condition"],
                     "fault": r["fault"], "success": float(r["success_rate"])}
                    for r in csv.DictReader(f) if r["kind"] == "sweep"]
    rows = []
    for line in (folder / "cells.jsonl").read_text().splitlines():
        r = json.loads(line)
        seed = int(Path(r["policy_path"]).name.removeprefix("seed"))
        rows.append({"experiment": r["experiment"], "seed": seed, "key": r["key"],
                     "fault": r["fault"], "success": float(r["success_rate"])})
    return rows


def _figures(rows: list[dict]) -> dict[str, dict[int, dict[str, float]]]:
    """experiment → seed → fault class → mean success over its cells (complete seeds only)."""
    cells: dict[str, dict[int, dict[str, tuple[str, float]]]] = defaultdict(lambda: defaultdict(dict))
    for r in rows:
        fault_type = r["fault"].split(" ")[0]  # "weak_motor scale=0.5" → its type
        cells[r["experiment"]][r["seed"]][r["key"]] = (fault_type, r["success"])
    out: dict[str, dict[int, dict[str, float]]] = {}
    # One grid per source (one sweep over one arm's joints); a seed with fewer cells is unfinished.
    grid = max(len(c) for seeds in cells.values() for c in seeds.values())
    for experiment, seeds in cells.items():
        out[experiment] = {}
        for seed, by_key in sorted(seeds.items()):
            figures = {}
            for name, member in CLASSES:
                values = [s for key, (fault, s) in by_key.items() if member(key, fault)]
                if values:
                    figures[name] = sum(values) / len(values)
            if len(by_key) < grid or len(figures) < len(CLASSES):
                print(f"skipped {experiment} seed {seed}: its sweep has {len(by_key)} of "
                      f"{grid} cells, or lacks a fault class (unfinished)", file=sys.stderr)
                continue
            out[experiment][seed] = figures
    return out


def _cell(values: list[float]) -> str:
    if len(values) == 1:
        return f"{100 * values[0]:.0f} % (1 seed)"
    mean, low, high = mean_interval(values)
    return f"{100 * mean:.0f} % ({100 * max(low, 0):.0f}-{100 * min(high, 1):.0f})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sources", nargs="+", help="LABEL=FOLDER (a study or a sweep folder)")
    parser.add_argument("--out", type=Path, required=True, help="folder for table.md and table.csv")
    args = parser.parse_args()
    table, flat = [], []
    for source in args.sources:
        label, _, folder = source.partition("=")
        for experiment, seeds in _figures(_rows(Path(folder))).items():
            if not seeds:
                continue
            per_class = {n: [f[n] for f in seeds.values()] for n, _ in CLASSES}
            table.append([label, experiment, ", ".join(map(str, seeds)),
                          *(_cell(per_class[n]) for n, _ in CLASSES)])
            flat += [{"robot": label, "experiment": experiment, "seed": seed, "class": n,
                      "success": f[n]} for seed, f in seeds.items() for n, _ in CLASSES]
    lines = markdown_table(["robot", "experiment", "seeds", *(n for n, _ in CLASSES)], table)
    args.out.mkdir(parents=True, exist_ok=True)
    text = ("Mean success over each fault class's cells, per training seed, then the mean over "
            "seeds with its 95 % t-interval (20 episodes per cell).\n\n" + "\n".join(lines) + "\n")
    write_atomic(args.out / "table.md", text)
    write_atomic(args.out / "table.csv", _csv(flat))
    print(text)


def _csv(rows: list[dict]) -> str:
    head = ["robot", "experiment", "seed", "class", "success"]
    return "\n".join([",".join(head)] + [",".join(str(r[k]) for k in head) for r in rows]) + "\n"


if __name__ == "__main__":
    main()
