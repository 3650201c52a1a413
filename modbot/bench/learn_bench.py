"""Learning benchmark: train N seeds of a list of experiments (one process per core, `nice`d),
then print per seed: steps to first success, steps to 80 % success (the first of two consecutive
evaluations at ≥ 80 %), whether it held ≥ 80 % at every later evaluation, the final success
rate with its 95 % Wilson interval, and wall time; and the median over seeds.

    tools/venv.sh modbot bench learn grasp/two-sac grasp/centralized-sac --seeds 0 1 2
    tools/venv.sh modbot bench learn grasp/two-sac --seeds 0 --steps 50000 --workers 1
    tools/venv.sh modbot bench learn --report runs/bench_learn/grasp-two-sac/seed*
    tools/venv.sh modbot bench learn --report RUN_DIR... --at 50000 --out DIR
    tools/venv.sh modbot bench learn --report RUN_DIR... --column success_rate_current_actor

The trainings are a study (the study runner is modbot's one executor): `--out` is its output
folder (bench-learn.yaml, the journal tasks.jsonl, results.csv, small policy copies) and its work
folder, so the runs are `--out/<experiment name>/seed<S>`. A finished run is reported, not
retrained; an interrupted one resumes from its checkpoint; a run folder left by an earlier
`bench learn` of the same experiment is adopted. The experiments' own evaluation schedule is used
(the grasp/ experiments: every 5 K steps, 50 seeded episodes). The table is also written as
summary.md and summary.json, and the curves as curves.png, in `--out`.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
from pathlib import Path

from modbot.errors import UserError
from modbot.markdown import markdown_table
from modbot.spec.experiment import load_experiment_spec
from modbot.train.plots import plot_average_against_current, plot_runs
from modbot.train.runs import SUCCESS_COLUMNS, read_metrics
from modbot.train.runs import run_figures as summarize


STUDY_FILE = "bench-learn.yaml"


def train_all(experiments: list[str], seeds: list[int], steps: int | None, out: Path,
              workers: int) -> list[Path]:
    """The trainings as the study `bench-learn` in `out` (its work folder too); the run folders,
    in the order of the experiments and seeds."""
    import yaml

    from modbot.files import write_atomic
    from modbot.study.runner import run_study

    out.mkdir(parents=True, exist_ok=True)
    # A YAML path absolute (a study resolves a relative one beside the study file).
    named = [str(Path(e).resolve()) if Path(e).suffix in (".yaml", ".yml") else e
             for e in experiments]
    study = {"name": "bench-learn", "experiments": named, "seeds": list(seeds),
             **({"steps": steps} if steps is not None else {})}
    write_atomic(out / STUDY_FILE, yaml.safe_dump(study, sort_keys=False))
    run_study(str(out / STUDY_FILE), out=out, work=out, workers=workers)
    return [out / load_experiment_spec(e)[0].name / f"seed{seed}"
            for e in experiments for seed in seeds]


def _k(steps):
    return "–" if steps is None else f"{steps / 1000:.1f} K"


def _min(seconds):
    return "–" if seconds is None else f"{seconds / 60:.1f} min"


def _median(values):
    values = [v for v in values if v is not None]
    return statistics.median(values) if values else None


def table(results: list[dict]) -> str:
    by_exp: dict[str, list[dict]] = {}
    for r in results:
        by_exp.setdefault(r["experiment"], []).append(r)
    rows = []
    for name, runs in by_exp.items():
        for r in sorted(runs, key=lambda r: r["seed"]):
            held = "–" if r["held_80"] is None else (
                "yes" if r["held_80"] else f"no (min {r['min_after_80']:.0%})")
            lo, hi = r["final_ci95"]
            rows.append([name, r["seed"], _k(r["steps"]), _k(r["first_success_step"]),
                         _k(r["steps_to_80"]), held, f"{r['final_success']:.0%} ({lo:.0%}–{hi:.0%})",
                         f"{r['best_success']:.0%}", _min(r["wall_s_to_80"]), _min(r["wall_s"])])
        reached = sum(r["steps_to_80"] is not None for r in runs)
        # Median steps to 80 %: over the seeds that reached it (how many is stated).
        rows.append([f"**{name} median**", f"{reached}/{len(runs)} reached 80 %",
                     _k(_median([r["steps"] for r in runs])),
                     _k(_median([r["first_success_step"] for r in runs])),
                     _k(_median([r["steps_to_80"] for r in runs])),
                     f"{sum(bool(r['held_80']) for r in runs)}/{len(runs)} held",
                     f"{_median([r['final_success'] for r in runs]):.0%}",
                     f"{_median([r['best_success'] for r in runs]):.0%}",
                     _min(_median([r["wall_s_to_80"] for r in runs])),
                     _min(_median([r["wall_s"] for r in runs]))])
    return "\n".join(markdown_table(
        ["experiment", "seed", "steps", "first success", "80 % (2 evals)", "held ≥ 80 % after",
         "final success (95 % CI)", "best", "wall to 80 %", "wall total"], rows))


def report(run_dirs: list[Path], out: Path | None, at: int | None = None,
           column: str = "success_rate") -> list[dict]:
    results = [summarize(r, at, column) for r in run_dirs]
    text = table(results)
    print(text)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        command = "modbot " + " ".join(sys.argv[1:])
        (out / "summary.md").write_text(f"{text}\n\nMade by: `{command}`\n")
        (out / "summary.json").write_text(json.dumps(results, indent=2))
        plot_runs(run_dirs, out / "curves.png", title="learning curves (thin: each seed)",
                  success=column, returns=SUCCESS_COLUMNS[column])
        written = [out / "summary.md", out / "summary.json", out / "curves.png"]
        if all("success_rate_current_actor" in (read_metrics(r)[0]) for r in run_dirs):
            plot_average_against_current(run_dirs, out / "average_vs_current.png")
            written.append(out / "average_vs_current.png")
        print(f"\nwritten: {', '.join(map(str, written))}")
    return results


def main(argv: list[str] | None = None, prog: str | None = None) -> int:
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    ap.add_argument("experiments", nargs="*", help="experiment names or YAML paths")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--steps", type=int, default=None, help="env steps (default: the experiment's)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                    help="training processes at once (default: one per core)")
    ap.add_argument("--out", type=Path, default=Path("runs/bench_learn"))
    ap.add_argument("--report", type=Path, nargs="+", metavar="RUN_DIR",
                    help="only report these run folders (no training)")
    ap.add_argument("--at", type=int, default=None, metavar="STEPS",
                    help="report the evaluations up to this step only (a fixed budget)")
    ap.add_argument("--column", default="success_rate", choices=sorted(SUCCESS_COLUMNS),
                    help="whose success to report: the deployed policy's (default) or, for runs "
                         "with SAC's actor_average_tau, the current weights' "
                         "(success_rate_current_actor)")
    args = ap.parse_args(argv)
    try:
        if args.report:
            report(args.report, None if args.out == Path("runs/bench_learn") else args.out,
                   args.at, args.column)
            return 0
        if not args.experiments:
            ap.error("give experiments to train, or --report RUN_DIR...")
        if args.workers < 1:
            ap.error(f"--workers must be at least 1, got {args.workers}")
        report(train_all(args.experiments, args.seeds, args.steps, args.out, args.workers),
               args.out)
    except UserError as exc:
        print(f"bench_learn: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
