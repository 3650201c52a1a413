"""Summarize run folders as a Markdown table (for docs/results.md), from their own files.

    tools/venv.sh python tools/report_runs.py RUN_DIR... [--episodes 20]

For each run: its experiment, steps trained, the best and the last evaluation during training
(mean return, success rate), the first evaluation with a success, Table 1's statistic of the
paper (the maximum training-episode return, clearly labelled), and a fresh `modbot evaluate` of
its latest checkpoint on `--episodes` seeded episodes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from modbot.markdown import markdown_table
from modbot.train.evaluation import evaluate_system
from modbot.train.runs import read_metrics, system_from_run


def summarize(run: Path, episodes: int) -> dict:
    rows = read_metrics(run)
    evals = [(int(r["step"]), float(r["eval_return"]), float(r["success_rate"])) for r in rows]
    # Table 1's statistic; runs made before that column existed give the best 10-episode mean.
    key = "max_train_episode_return" if rows[-1].get("max_train_episode_return") else "train_return"
    train = [float(r[key]) for r in rows if r.get(key)]
    first = next((s for s, _, rate in evals if rate > 0), None)
    best = max(evals, key=lambda e: (e[2], e[1]))
    system, spec = system_from_run(run)
    fresh = evaluate_system(system, system.env, episodes, seed=2_000_000)
    return {"run": str(run), "experiment": spec.name, "seed": spec.seed, "steps": evals[-1][0],
            "best": best, "last": evals[-1], "first_success": first,
            "max_train_return": max(train) if train else None, "fresh": fresh,
            "table1_exact": key == "max_train_episode_return"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+")
    parser.add_argument("--episodes", type=int, default=20)
    args = parser.parse_args()
    rows = []
    for run in args.runs:
        s = summarize(Path(run), args.episodes)
        b, l, f = s["best"], s["last"], s["fresh"]
        lo, hi = f["success_ci95"]
        first_success = "none" if s["first_success"] is None else f"{s['first_success']:,}"
        rows.append([s["experiment"], s["seed"], f"{s['steps']:,}",
                     f"{b[0]:,}: {b[1]:.0f}, {b[2]:.0%}", f"{l[1]:.0f}, {l[2]:.0%}", first_success,
                     f"{s['max_train_return']:.0f}{'' if s['table1_exact'] else '³'}",
                     f"{f['success_rate']:.0%} ({lo:.0%}–{hi:.0%}), return {f['mean_return']:.0f}"])
    print("\n".join(markdown_table(
        ["experiment", "seed", "steps", "best eval (step: return, success)", "last eval",
         "first success", "max training return¹", "fresh evaluation²"], rows)))
    print(f"\n¹ Table 1's statistic (the maximum of single training episodes' returns, stochastic "
          f"policy), for comparison only. ² {args.episodes} seeded episodes of the deterministic "
          "policy of the latest checkpoint, with the preset's start noise, 95 % Wilson interval. "
          "³ The run predates the per-episode column: the best mean of 10 consecutive training "
          "episodes, a lower bound of Table 1's statistic.")


if __name__ == "__main__":
    main()
