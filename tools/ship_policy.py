"""Copy a trained run into modbot/examples/<name>/ as a small shipped policy, with its training
command, its learning curve and its measured success beside it.

    tools/venv.sh python tools/ship_policy.py RUN_DIR --name NAME --command "modbot train ..."

Keeps config.yaml, versions.json, seed.txt, metrics.csv and the latest checkpoint without replay
buffers; writes curve.png (from `modbot plot`) and README.md with a fresh evaluation
(`modbot evaluate`, 50 seeded episodes).
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from modbot.train.evaluation import evaluate_system
from modbot.train.plots import plot_runs
from modbot.train.runs import copy_policy, system_from_run

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--name", required=True)
    parser.add_argument("--command", required=True, help="the modbot train command that made it")
    parser.add_argument("--episodes", type=int, default=50)
    args = parser.parse_args()
    dest = ROOT / "modbot" / "examples" / args.name
    tmp = copy_policy(args.run_dir, dest.with_name(dest.name + ".new"))
    plot_runs([tmp], tmp / "curve.png", title=f"{args.name}: training curve")
    system, spec = system_from_run(tmp)
    ev = evaluate_system(system, system.env, args.episodes, seed=3_000_000)
    lo, hi = ev["success_ci95"]
    (tmp / "README.md").write_text(f"""# Shipped policy: {args.name}

Experiment `{spec.name}` ({spec.description}), trained by modbot itself:

    {args.command}

then shipped with

    tools/venv.sh python tools/ship_policy.py {args.run_dir} --name {args.name} --command '{args.command}'

Measured by this script on {args.episodes} seeded episodes (seeds 3000000 onwards) of the
deterministic policy, with the preset's start noise: **success rate {ev['success_rate']:.0%}**
(95 % CI {lo:.0%}–{hi:.0%}), mean return {ev['mean_return']:.1f} ± {ev['std_return']:.1f}.

Agents: {', '.join(f"{a} ({', '.join(system.partition.action_names[i] for i in system.partition.cluster(a))})" for a in system.partition.agents)}.

![training curve](curve.png)

Files: `config.yaml` (the resolved experiment, env and partition), `versions.json`,
`metrics.csv` (the training curve), `checkpoints/` (the agents' model files and the observation
normalizer; replay buffers left out).
""")
    shutil.rmtree(dest, ignore_errors=True)
    tmp.rename(dest)
    print(f"shipped {dest}: success {ev['success_rate']:.0%} ({lo:.0%}–{hi:.0%})")


if __name__ == "__main__":
    main()
