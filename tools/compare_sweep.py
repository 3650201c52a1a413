"""Paired comparison of two experiments over a sweep's cells (modbot/faults/compare.py): per
cell, the difference in success on the same episode seeds with a 95 % bootstrap interval over
training seeds and episodes, and which cells' intervals exclude 0.

    tools/venv.sh python tools/compare_sweep.py SWEEP_OUT --a grasp-two-sac --b grasp-centralized-sac [--out FILE.md]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from modbot.errors import UserError
from modbot.faults.compare import compare, comparison_table
from modbot.faults.sweep import read_journal


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sweep", type=Path, help="a sweep's output folder (with cells.jsonl)")
    ap.add_argument("--a", required=True, help="experiment name (as in results.csv)")
    ap.add_argument("--b", required=True)
    ap.add_argument("--draws", type=int, default=10_000)
    ap.add_argument("--out", type=Path, help="also write the table here (Markdown)")
    args = ap.parse_args()
    try:
        path = args.sweep / "cells.jsonl"
        if not path.is_file():
            raise UserError(f"{args.sweep} has no cells.jsonl (is it a sweep's output folder?)")
        rows = read_journal(path, repair=False)  # decoding errors name the file and line
        cells, overall = compare(rows, args.a, args.b, args.draws)
    except UserError as exc:
        print(f"compare_sweep: {exc}", file=sys.stderr)
        return 2
    text = comparison_table(cells, overall, args.a, args.b)
    print(text)
    if args.out:
        command = "tools/venv.sh python " + " ".join([Path(sys.argv[0]).as_posix(), *sys.argv[1:]])
        tmp = args.out.with_name(args.out.name + ".tmp")
        tmp.write_text(f"{text}\n\nMade by: `{command}`\n")
        tmp.replace(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
