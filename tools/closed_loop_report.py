"""Report of tools/closed_loop_study.sh: success under --respond none / oracle / diagnosed per
system and fault, each parent seed's rate, and paired differences with 95 % intervals from a
two-level bootstrap (parent seeds, then the shared episodes within each seed).

    tools/venv.sh python tools/closed_loop_report.py runs/closed-loop --out docs/results/closed-loop
"""

from __future__ import annotations

import argparse
import json
import re
from collections import defaultdict
from pathlib import Path

import numpy as np

from modbot.markdown import markdown_table

RESPONSES = ("none", "oracle", "diagnosed")
PAIRS = (("diagnosed", "oracle"), ("diagnosed", "none"), ("oracle", "none"))


def load(folder: Path) -> dict:
    """(system, fault) → response → seed → per-episode successes."""
    cells: dict = defaultdict(lambda: defaultdict(dict))
    pattern = re.compile(r"(?P<system>.+)-seed(?P<seed>\d+)-(?P<fault>.+)-(?P<respond>none|"
                         r"oracle|diagnosed)\.json$")
    for path in sorted((folder / "evaluate").glob("*.json")):
        m = pattern.match(path.name)
        if not m:
            continue
        data = json.loads(path.read_text())
        cells[m["system"], m["fault"]][m["respond"]][int(m["seed"])] = np.array(
            [float(e["success"]) for e in data["episodes"]])
    return cells


def paired(a: dict, b: dict, draws: int = 10_000, seed: int = 0) -> tuple[float, float, float]:
    """Mean of a − b over seeds and episodes, with a 95 % two-level bootstrap interval."""
    seeds = sorted(set(a) & set(b))
    diffs = [a[s] - b[s] for s in seeds]
    rng = np.random.default_rng(seed)
    means = np.empty(draws)
    for i in range(draws):
        picked = rng.integers(len(diffs), size=len(diffs))
        means[i] = np.mean([diffs[k][rng.integers(len(diffs[k]), size=len(diffs[k]))].mean()
                            for k in picked])
    return float(np.mean([d.mean() for d in diffs])), *np.percentile(means, [2.5, 97.5])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    cells = load(args.folder)
    args.out.mkdir(parents=True, exist_ok=True)
    table, summary = [], []
    for (system, fault), by in sorted(cells.items()):
        if not all(r in by for r in RESPONSES):
            continue
        rates = {r: {s: float(v.mean()) for s, v in sorted(by[r].items())} for r in RESPONSES}
        row = {"system": system, "fault": fault, "seeds": sorted(by["none"]),
               "episodes": int(len(next(iter(by["none"].values())))), "success": rates}
        text = []
        for r in RESPONSES:
            per_seed = ", ".join(f"{100 * x:.0f}" for x in rates[r].values())
            text.append(f"{100 * np.mean(list(rates[r].values())):.0f} % ({per_seed})")
        for a, b in PAIRS:
            mean, low, high = paired(by[a], by[b])
            row[f"{a}_minus_{b}"] = {"mean": mean, "ci95": [low, high]}
        for a, b in PAIRS[:2]:
            d = row[f"{a}_minus_{b}"]
            text.append(f"{100 * d['mean']:+.0f} ({100 * d['ci95'][0]:+.0f}, "
                        f"{100 * d['ci95'][1]:+.0f})")
        table.append([system, fault, *text])
        summary.append(row)
    lines = markdown_table(["system", "fault", "none", "oracle", "diagnosed",
                            "diagnosed − oracle", "diagnosed − none"], table)
    # The per-episode successes the table comes from (compact; the full records stay in
    # FOLDER/evaluate), and how each diagnosed episode responded.
    episodes = {f"{system}|{fault}|{r}|seed{s}": v.astype(int).tolist()
                for (system, fault), by in sorted(cells.items()) for r in RESPONSES
                for s, v in sorted(by.get(r, {}).items())}
    (args.out / "episodes.json").write_text(json.dumps(episodes) + "\n")
    (args.out / "results.md").write_text("\n".join(lines) + "\n")
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
