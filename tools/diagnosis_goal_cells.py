"""The issue's goal cells of `modbot diagnose bench --json` files: locked, free and weak
(k <= 0.5) faults at every arm joint, from one onset; per file the mean over those cells with
effective episodes of the detection rate, the share detected within 2 control steps of the
fault's effective step (1 N·m), the share of episodes where the fault became visible (its torque
alone would pass its joint's threshold) and, of those, the share detected within 2 steps of
that. docs/diagnosis.md §3 quotes it.

    tools/venv.sh python tools/diagnosis_goal_cells.py FILE.json [FILE.json ...] [--onset 50]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

GOAL_KINDS = ("locked_joint", "free_joint", "weak_motor")


def goal_cells(result: dict, onset: int) -> list[dict]:
    return [c for c in result["cells"]
            if c["truth"]["kind"] in GOAL_KINDS and c["truth"]["onset"] == onset
            and (c["truth"]["kind"] != "weak_motor" or c["truth"]["scale"] <= 0.5)
            and c.get("effective_n")]


def _mean(cells: list[dict], key: str) -> float | None:
    values = [c[key] for c in cells if c.get(key) is not None]
    return float(np.mean(values)) if values else None


def summary(result: dict, onset: int) -> dict:
    cells = goal_cells(result, onset)
    return {"cells": len(cells),
            "detection_rate": _mean(cells, "detection_rate"),
            "within_2_steps": _mean(cells, "detected_within_2_steps_rate"),
            "visible_share": float(np.mean([c["visible_n"] / c["effective_n"] for c in cells]))
            if cells and all("visible_n" in c for c in cells) else None,
            "within_2_steps_of_visible": _mean(cells, "detected_within_2_steps_of_visible_rate")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("files", nargs="+", type=Path)
    parser.add_argument("--onset", type=int, default=50, help="the cells' onset step")
    args = parser.parse_args()
    pct = lambda x: "–" if x is None else f"{x:.0%}"  # noqa: E731
    print(f"goal cells at onset {args.onset} (means over the cells with effective episodes)")
    for path in args.files:
        s = summary(json.loads(path.read_text()), args.onset)
        print(f"  {path.name}: {s['cells']} cells; detected {pct(s['detection_rate'])}, within 2 "
              f"steps {pct(s['within_2_steps'])}; visible in {pct(s['visible_share'])} of "
              f"episodes, of those detected within 2 steps of it "
              f"{pct(s['within_2_steps_of_visible'])}")


if __name__ == "__main__":
    main()
