"""Two `modbot diagnose bench --out` files side by side: the issue's goal figures over the goal
cells (docs/diagnosis.md §3), before → after.

    tools/venv.sh python tools/bench_compare.py OLD.json NEW.json

k within ± 0.1: the mean, over the effective cells of free and weak k ≤ 0.5 motors that have
the figure, of the share of detected episodes whose k is within ± 0.1 (from the start, at the
mid-episode onset, both). Class right: the mean over the goal cells (locked, free, weak
k ≤ 0.5, both onsets) of the share classed right; correct joint: the same for the joint. Then
the overall figures of both files.
"""

from __future__ import annotations

import json
import sys

GOAL = ("locked", "free", "weak0.5", "weak0.25")


def _mean(cells: list[dict], key: str) -> tuple[float | None, int]:
    values = [c[key] for c in cells if c.get(key) is not None]
    return (sum(values) / len(values) if values else None), len(values)


def figures(path: str) -> dict[str, tuple[float | None, int]]:
    try:
        data = json.loads(open(path).read())
        cells = data["cells"]
    except (OSError, ValueError, KeyError, TypeError) as err:
        sys.exit(f"{path}: not a `modbot diagnose bench --out` file ({err})")
    data = {**data, "cells": [c for c in cells if isinstance(c, dict) and "cell" in c]}
    goal = [c for c in data["cells"] if c["cell"].startswith(GOAL)]
    motors = [c for c in goal if not c["cell"].startswith("locked")]
    start = [c for c in motors if c["cell"].endswith("-at0")]
    mid = [c for c in motors if not c["cell"].endswith("-at0")]
    out = {f"k within ± 0.1, {name}": _mean(cells, "severity_within_0.1_rate")
           for name, cells in (("from the start", start), ("mid-episode", mid),
                               ("both", motors))}
    out["class right"] = _mean(goal, "class_accuracy")
    out["correct joint"] = _mean(goal, "isolation_accuracy")
    out["correct joint, mid-episode"] = _mean(
        [c for c in goal if not c["cell"].endswith("-at0")], "isolation_accuracy")
    for key in ("detection_rate", "isolation_accuracy", "false_alarm_rate"):
        out[f"overall {key}"] = (data.get(key), len(data["cells"]))
    return out


def main() -> None:
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    before, after = figures(sys.argv[1]), figures(sys.argv[2])
    for key in after:
        (a, _), (b, n) = before.get(key, (None, 0)), after[key]
        show = ["–" if v is None else f"{100 * v:.1f} %" for v in (a, b)]
        print(f"{key:38s} {show[0]:>9s} → {show[1]:>9s}   ({n} cells)", flush=True)


if __name__ == "__main__":
    main()
