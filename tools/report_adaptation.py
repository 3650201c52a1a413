"""Markdown table of adaptation runs (modbot adapt): success rate and return under the fault
against adaptation steps, one column per mode (affected / all); step 0 is the unadapted policy.
Runs of the same mode from parents of different seeds are pooled: mean success over them, with
its min–max, and the mean return.

    tools/venv.sh python tools/report_adaptation.py RUN_DIR...
"""

from __future__ import annotations

import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from modbot.markdown import markdown_table
from modbot.train.runs import read_metrics, read_run_config

if __name__ == "__main__":
    runs = [Path(p) for p in sys.argv[1:]]
    if not runs:
        sys.exit(__doc__)
    modes: dict[str, list[dict[int, tuple[float, float]]]] = defaultdict(list)
    faults, episodes = set(), set()
    for run in runs:
        cfg = read_run_config(run)
        adaptation = cfg["adaptation"]
        faults.add(adaptation["faults"])
        episodes.add(cfg["experiment"]["evaluation"]["episodes"])
        label = f"{adaptation['agents']} (trains {', '.join(adaptation['trained'])})"
        # (runs made before --replay / --demonstrations existed ran with their defaults)
        label += (f", replay {adaptation.get('replay', 'fresh')}, demonstrations "
                  f"{adaptation.get('demonstrations', 'none')}")
        modes[label].append({int(r["step"]): (float(r["success_rate"]), float(r["eval_return"]))
                             for r in read_metrics(run)})
    if len(faults) != 1:
        sys.exit(f"runs of different fault scenarios: {sorted(faults)}")
    seeds = {len(tables) for tables in modes.values()}
    pooled = max(seeds) > 1
    steps = sorted(set().union(*(t for tables in modes.values() for t in tables)))
    header = ["adaptation steps", *(f"{label}{f', {len(tables)} seeds' if pooled else ''}"
                                    for label, tables in modes.items())]
    rows = []
    for s in steps:
        cells = []
        for tables in modes.values():
            points = [t[s] for t in tables if s in t]
            if not points:
                cells.append("–")
                continue
            success = np.array([p[0] for p in points])
            text = f"{success.mean():.0%}"
            if len(points) > 1:
                text += f" ({success.min():.0%}–{success.max():.0%})"
            cells.append(f"{text}, return {np.mean([p[1] for p in points]):.0f}")
        rows.append([f"{s:,}{' (unadapted)' if s == 0 else ''}", *cells])
    print("\n".join(markdown_table(header, rows)))
    print(f"\nSuccess rate and mean return of the deterministic policy under `{faults.pop()}` "
          f"({'/'.join(map(str, sorted(episodes)))} seeded evaluation episodes each"
          + ("; mean over the parent runs' seeds, min–max in brackets" if pooled else "") + ").")
