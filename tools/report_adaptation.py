"""Markdown table of adaptation runs (modbot adapt): success rate and return under the fault
against adaptation steps, one column pair per run; step 0 is the unadapted policy.

    tools/venv.sh python tools/report_adaptation.py RUN_DIR...
"""

from __future__ import annotations

import sys
from pathlib import Path

from modbot.train.runs import read_metrics, read_run_config

if __name__ == "__main__":
    runs = [Path(p) for p in sys.argv[1:]]
    if not runs:
        sys.exit(__doc__)
    tables = {}
    for run in runs:
        cfg = read_run_config(run)
        label = f"{cfg['adaptation']['agents']} (trains {', '.join(cfg['adaptation']['trained'])})"
        tables[label] = {int(r["step"]): (float(r["success_rate"]), float(r["eval_return"]))
                         for r in read_metrics(run)}
    steps = sorted(set().union(*tables.values()))
    print("| adaptation steps | " + " | ".join(tables) + " |")
    print("|---|" + "---|" * len(tables))
    for s in steps:
        cells = [f"{t[s][0]:.0%}, return {t[s][1]:.0f}" if s in t else "–" for t in tables.values()]
        print(f"| {s:,}{' (unadapted)' if s == 0 else ''} | " + " | ".join(cells) + " |")
    fault = read_run_config(runs[0])["adaptation"]["faults"]
    print(f"\nSuccess rate and mean return of the deterministic policy under `{fault}` "
          "(10 seeded evaluation episodes each).")
