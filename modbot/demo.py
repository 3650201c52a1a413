"""modbot's main job, `modbot demo`: all of modbot in one command.

Builds the default Panda, loads the decentralized policy shipped in `modbot/examples/`
(two SAC agents, trained by `modbot train`), evaluates it nominally and under two fault
scenarios (a wrist joint that locks, a weakened elbow), with the scripted expert on the
grasp-and-lift task as the reference, prints the success table, writes a Rerun trace and a PNG
plot, and says how to open them.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

from modbot.errors import UserError
from modbot.spec.base import PACKAGE_EXAMPLES

SHIPPED_POLICY = PACKAGE_EXAMPLES / "reach-two-sac"
SCENARIOS = ("locked-wrist-early", "weak-elbow")


def _plot(rows: list[dict[str, Any]], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    policies = list(dict.fromkeys(r["policy"] for r in rows))
    conditions = list(dict.fromkeys(r["condition"] for r in rows))
    fig, ax = plt.subplots(figsize=(8, 4))
    width = 0.8 / len(policies)
    for k, policy in enumerate(policies):
        vals = [next(r for r in rows if r["policy"] == policy and r["condition"] == c)
                for c in conditions]
        x = np.arange(len(conditions)) + k * width
        rates = [100 * v["success_rate"] for v in vals]
        err = [[100 * (v["success_rate"] - v["success_ci95"][0]) for v in vals],
               [100 * (v["success_ci95"][1] - v["success_rate"]) for v in vals]]
        ax.bar(x, rates, width, yerr=err, capsize=3, label=policy)
    ax.set_xticks(np.arange(len(conditions)) + 0.4 - width / 2, conditions)
    ax.set(ylabel="success rate [%] (95 % CI)", ylim=(0, 105),
           title="modbot demo: nominal and under faults")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    tmp = out.with_name(out.stem + ".tmp.png")
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    os.replace(tmp, out)


def run_demo(out_dir: Path, episodes: int = 10, seed: int = 0,
             policy_dir: Path = SHIPPED_POLICY) -> dict[str, Any]:
    from modbot.faults.evaluate import evaluate, run_policy, scripted_policy
    from modbot.viz.record import record

    if episodes < 1:
        raise UserError(f"--episodes must be at least 1, got {episodes}.")
    if not (policy_dir / "config.yaml").is_file():
        raise UserError(f"the shipped policy is missing ({policy_dir}); is this a full clone?")
    start = time.perf_counter()
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    policies = [("decentralized policy (reach, 2 SAC agents)", run_policy(str(policy_dir))),
                ("scripted expert (grasp and lift)", scripted_policy("default"))]
    for label, policy in policies:
        for faults in (None, *SCENARIOS):
            r = evaluate(policy, faults, episodes, seed, progress=False)
            rows.append({"policy": label, "condition": faults or "nominal",
                         "task": policy.env.spec_config.task,
                         **{k: r[k] for k in ("success_rate", "success_ci95", "mean_return")}})
    trace = out_dir / "demo.rrd"
    record(policies[0][1], trace, faults=SCENARIOS[0], episodes=2, seed=seed)
    expert_trace = out_dir / "demo_expert.rrd"
    record(policies[1][1], expert_trace, faults=SCENARIOS[0], episodes=1, seed=seed)
    plot = out_dir / "demo.png"
    _plot(rows, plot)
    return {"rows": rows, "episodes": episodes, "trace": str(trace),
            "expert_trace": str(expert_trace), "plot": str(plot),
            "policy_dir": str(policy_dir), "seconds": time.perf_counter() - start}


def format_demo(r: dict[str, Any]) -> str:
    lines = [f"modbot demo: {r['episodes']} seeded episodes per condition", "",
             f"  {'policy':<44} {'task':<11} {'condition':<19} {'success':>8} {'95 % CI':>11}"
             f" {'return':>8}"]
    for row in r["rows"]:
        lo, hi = row["success_ci95"]
        lines.append(f"  {row['policy']:<44} {row['task']:<11} {row['condition']:<19} "
                     f"{row['success_rate']:>8.0%} {f'{lo:.0%}–{hi:.0%}':>11} "
                     f"{row['mean_return']:>8.1f}")
    lines += ["", f"policy: {r['policy_dir']} (see its README.md for how it was trained)",
              f"plot:   {r['plot']}",
              f"traces: {r['trace']} (the policy), {r['expert_trace']} (the expert), both under "
              f"{SCENARIOS[0]}",
              f"open a trace with: tools/venv.sh rerun {r['trace']}",
              f"done in {r['seconds']:.0f} s"]
    return "\n".join(lines)
