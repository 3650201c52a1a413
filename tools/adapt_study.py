"""Re-adaptation study: every parent run × fault scenario × mode (`affected`: only the agents
whose cluster holds a faulty DoF; `all`), each a `modbot adapt` run, then one report per fault:
success under the fault against adaptation steps, pooled over the parents' seeds (mean and
min–max), with `none` (the unadapted policy, step 0) beside them.

    tools/venv.sh python tools/adapt_study.py run  --parents RUN... --faults NAME... \\
        --steps 15000 --evaluate-every 1500 --eval-episodes 50 --replay keep \\
        --demonstrations nominal --workers 2 --out runs/adapt-grasp
    tools/venv.sh python tools/adapt_study.py report runs/adapt-grasp --out docs/results/adapt-grasp

Each adaptation run continues its parent's training recipe under the fault by default: the
parent's replay buffers (`--replay keep`) and its scripted-expert demonstrations recorded in the
nominal env (`--demonstrations nominal`); see `modbot adapt --help`.

`run` is resumable: a finished adaptation run (its metrics reach --steps) is skipped, an
unfinished one is started again from its parent. A parent with one agent (centralized) has
only one mode (`all`, which is also its `affected`). Each run is one process with one torch
thread, `nice`d; `--workers` of them at a time.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from collections import defaultdict
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from modbot.markdown import markdown_table
from modbot.errors import UserError
from modbot.train.runs import read_metrics, read_run_config


def _label(parent: Path) -> tuple[str, str]:
    """(experiment name, seed label) of a parent run folder."""
    cfg = read_run_config(parent)
    return cfg["experiment"]["name"], f"seed{cfg['experiment']['seed']}"


def _agents(parent: Path) -> int:
    return len(read_run_config(parent)["partition"]["agents"])


def _finished(run: Path, steps: int) -> bool:
    try:
        rows = read_metrics(run)
    except (OSError, ValueError, KeyError, UserError):
        return False
    return bool(rows) and int(rows[-1]["step"]) >= steps


def plan(parents: list[Path], faults: list[str], out: Path) -> list[tuple[Path, str, str, Path]]:
    jobs = []
    for fault in faults:
        for parent in parents:
            experiment, seed = _label(parent)
            modes = ("affected", "all") if _agents(parent) > 1 else ("all",)
            for mode in modes:
                jobs.append((parent, fault, mode, out / Path(fault).stem / f"{experiment}-{mode}-{seed}"))
    return jobs


def run_study(args: argparse.Namespace) -> None:
    out = Path(args.out)
    jobs = plan([Path(p) for p in args.parents], args.faults, out)
    todo = [j for j in jobs if not _finished(j[3], args.steps)]
    print(f"{len(jobs)} adaptation runs, {len(jobs) - len(todo)} already finished; "
          f"running {len(todo)} with {args.workers} at a time")
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    done = [0]
    start = time.perf_counter()

    def one(job):
        parent, fault, mode, run = job
        if run.exists():
            shutil.rmtree(run)  # an interrupted run restarts from its parent
        run.parent.mkdir(parents=True, exist_ok=True)
        cmd = ["nice", "-n", "10", sys.executable, "-m", "modbot.cli.main", "adapt", str(parent),
               "--faults", fault, "--steps", str(args.steps), "--agents", mode, "--out", str(run),
               "--evaluate-every", str(args.evaluate_every), "--eval-episodes",
               str(args.eval_episodes), "--replay", args.replay, "--demonstrations",
               args.demonstrations, "--json"]
        t0 = time.perf_counter()
        with open(run.parent / f"{run.name}.log", "w") as log:
            rc = subprocess.call(cmd, stdout=log, stderr=subprocess.STDOUT, env=env)
        done[0] += 1
        status = "ok" if rc == 0 else f"FAILED (rc {rc}, see {run.parent / (run.name + '.log')})"
        print(f"[{done[0]}/{len(todo)}] {fault} {run.name}: {status} in "
              f"{time.perf_counter() - t0:.0f} s (study {time.perf_counter() - start:.0f} s)",
              flush=True)
        return rc

    with ThreadPoolExecutor(args.workers) as pool:
        codes = list(pool.map(one, todo))
    meta = {"command": " ".join([Path(sys.argv[0]).as_posix(), *sys.argv[1:]]),
            "steps": args.steps, "evaluate_every": args.evaluate_every,
            "eval_episodes": args.eval_episodes, "faults": args.faults,
            "replay": args.replay, "demonstrations": args.demonstrations,
            "parents": [str(p) for p in args.parents]}
    (out / "study.json").write_text(json.dumps(meta, indent=2) + "\n")
    if any(codes):
        sys.exit(f"{sum(1 for c in codes if c)} adaptation runs failed")


def collect(out: Path, steps: int | None = None) -> dict[str, dict[str, list[dict[int, float]]]]:
    """fault → curve label ('grasp-two-sac, affected (trains B)') → one {step: success} per seed;
    runs that have not reached `steps` yet are left out (with a note)."""
    curves: dict[str, dict[str, list[dict[int, float]]]] = defaultdict(lambda: defaultdict(list))
    for fault_dir in sorted(p for p in out.iterdir() if p.is_dir()):
        unadapted: dict[tuple[str, int], dict[int, float]] = {}  # (experiment, seed) → curve
        for run in sorted(p for p in fault_dir.iterdir() if p.is_dir()):
            cfg = read_run_config(run)
            ad = cfg["adaptation"]
            experiment = cfg["experiment"]["name"].removesuffix(f"-adapt-{ad['agents']}")
            label = f"{experiment}, {ad['agents']} (trains {', '.join(ad['trained'])})"
            table = {int(r["step"]): float(r["success_rate"]) for r in read_metrics(run)}
            if steps is not None and max(table) < steps:
                print(f"note: {run} is unfinished (step {max(table):,} of {steps:,}); left out",
                      file=sys.stderr)
                continue
            curves[fault_dir.name][label].append(table)
            unadapted[experiment, cfg["experiment"]["seed"]] = {s: table[0] for s in table}
        for (experiment, _), table in sorted(unadapted.items()):
            curves[fault_dir.name][f"{experiment}, none (unadapted)"].append(table)
    return curves


def _cell(points: list[float]) -> str:
    a = np.array(points)
    text = f"{a.mean():.0%}"
    return text + (f" ({a.min():.0%}–{a.max():.0%})" if len(a) > 1 else "")


def report(args: argparse.Namespace) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    src, dst = Path(args.study), Path(args.out)
    dst.mkdir(parents=True, exist_ok=True)
    meta = json.loads((src / "study.json").read_text()) if (src / "study.json").exists() else {}
    curves = collect(src, meta.get("steps"))
    summary = {}
    lines = []
    for fault, by_label in curves.items():
        labels = sorted(by_label, key=lambda l: ("none" in l, l))
        steps = sorted(set().union(*(t for tables in by_label.values() for t in tables)))
        lines += [f"### {fault}", ""] + markdown_table(
            ["adaptation steps", *(f"{l}, {len(by_label[l])} seeds" for l in labels)],
            ([f"{s:,}", *(_cell([t[s] for t in by_label[l] if s in t])
                          if any(s in t for t in by_label[l]) else "–" for l in labels)]
             for s in steps))
        lines.append("")
        # The end of adaptation, less noisy than one evaluation: each seed's mean over the last
        # three evaluation points, and the first step at which each seed reached 80 %.
        last = steps[-3:]
        lines += [f"End of adaptation (mean of the evaluations at {', '.join(f'{s:,}' for s in last)} "
                  "steps, per parent seed) and the first evaluation at ≥ 80 %:", ""]
        table = []
        for l in labels:
            ends = [float(np.mean([t[s] for s in last if s in t])) for t in by_label[l]]
            first = [next((f"{s:,}" for s in steps if t.get(s, 0) >= 0.8), "never")
                     for t in by_label[l]]
            table.append([l, ", ".join(f"{e:.0%}" for e in ends), f"{np.mean(ends):.0%}",
                          ", ".join(first)])
        lines += markdown_table(["curve", "per seed", "mean", "first ≥ 80 % (per seed)"], table)
        lines.append("")
        summary[fault] = {l: {str(s): [t[s] for t in by_label[l] if s in t] for s in steps}
                          for l in labels}
        fig, ax = plt.subplots(figsize=(7.5, 4.2))
        # colour: the experiment; line: the mode (affected solid, all dashed, none dotted)
        experiments = sorted({l.split(", ")[0] for l in labels})
        colours = {e: f"C{i}" for i, e in enumerate(experiments)}
        for l in labels:
            xs = [s for s in steps if all(s in t for t in by_label[l])]
            ys = np.array([[t[s] for s in xs] for t in by_label[l]])
            mode = l.split(", ")[1].split(" ")[0]
            style = {"none": dict(ls=":", lw=1.2), "all": dict(ls="--", marker="s", ms=3),
                     "affected": dict(ls="-", marker="o", ms=3)}[mode]
            (line,) = ax.plot(xs, 100 * ys.mean(0), label=l, color=colours[l.split(", ")[0]],
                              **style)
            if len(ys) > 1 and mode != "none":  # the unadapted level: its line only
                ax.fill_between(xs, 100 * ys.min(0), 100 * ys.max(0), alpha=0.12,
                                color=line.get_color())
        ax.set(xlabel="adaptation steps (env steps under the fault)", ylabel="success [%]",
               ylim=(-3, 103), title=f"re-adaptation under {fault}: mean over seeds, min–max shaded")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
        fig.tight_layout()
        fig.savefig(dst / f"{fault}.png", dpi=120)
        plt.close(fig)
    episodes = meta.get("eval_episodes", "?")
    text = ["# Re-adaptation on grasp-and-lift", "",
            f"Made by `{meta.get('command', 'tools/adapt_study.py run ...')}`, then "
            f"`tools/venv.sh python tools/adapt_study.py report {src} --out {dst}`.", "",
            f"Success rate of the deterministic policy under each fault ({episodes} seeded "
            "evaluation episodes per point, the same episodes at every point and for every "
            "mode), mean over the parent runs' seeds with the min–max in brackets. `none` is "
            "the unadapted policy (step 0) carried along for reference.", "", *lines]
    (dst / "README.md").write_text("\n".join(text))
    (dst / "summary.json").write_text(json.dumps({"study": meta, "curves": summary}, indent=1))
    print("\n".join(lines))
    print(f"wrote {dst / 'README.md'}, {dst / 'summary.json'} and one plot per fault")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="action", required=True)
    r = sub.add_parser("run", help="run (or resume) the adaptation runs")
    r.add_argument("--parents", nargs="+", required=True, help="trained run folders")
    r.add_argument("--faults", nargs="+", required=True, help="fault scenario names or YAML paths")
    r.add_argument("--steps", type=int, default=15_000)
    r.add_argument("--evaluate-every", type=int, default=1_500)
    r.add_argument("--eval-episodes", type=int, default=50)
    r.add_argument("--replay", choices=("fresh", "keep"), default="keep")
    r.add_argument("--demonstrations", choices=("none", "nominal", "faulted"), default="nominal")
    r.add_argument("--workers", type=int, default=1)
    r.add_argument("--out", required=True)
    r.set_defaults(func=run_study)
    p = sub.add_parser("report", help="tables and plots of a finished study")
    p.add_argument("study")
    p.add_argument("--out", required=True)
    p.set_defaults(func=report)
    args = parser.parse_args()
    args.func(args)


if __name__ == "__main__":
    main()
