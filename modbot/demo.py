"""modbot's main job, `modbot demo`: all of modbot in one command.

Builds the default Panda and loads the two grasp-and-lift policies shipped in
`modbot/examples/` (trained by `modbot train` on the learnable preset `learn`): the decentralized
one (two SAC agents, the paper's clusters A = joints 1-4, B = joints 5-7 + gripper) and the
centralized one (one SAC agent), with the scripted expert as the reference. Each is evaluated on
the same seeded episodes nominally and under three faults: one inside each agent's cluster (a
weak joint 3 in A's, a wrist joint 6 that locks in B's) and a swapped wrist module the
controller does not know. Prints the success table, writes a plot and a Rerun trace of one
faulted episode per policy, and says how to open them.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from modbot.errors import UserError
from modbot.spec.base import PACKAGE_EXAMPLES
from modbot.files import atomic_path

DECENTRALIZED = PACKAGE_EXAMPLES / "grasp-two-sac"
CENTRALIZED = PACKAGE_EXAMPLES / "grasp-centralized-sac"
EXPERT_PRESET = "learn"  # the task preset the shipped policies were trained on
SCENARIOS = ("weak-joint3", "locked-wrist-early", "swapped-wrist")
TRACED = "locked-wrist-early"  # the faulted episode each trace shows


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
    ax.set(ylabel="success rate [%] (95 % CI)", ylim=(0, 119),
           title="modbot demo: grasp and lift, nominal and under faults")
    ax.legend(fontsize=8, ncol=len(policies), loc="upper center")
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)


def run_demo(out_dir: Path, episodes: int = 10, seed: int = 0) -> dict[str, Any]:
    from modbot.eval.rollout import scripted_policy
    from modbot.faults.evaluate import evaluate, record_under_faults
    from modbot.train.policy import policy_from_run as run_policy

    if episodes < 1:
        raise UserError(f"--episodes must be at least 1, got {episodes}.")
    for folder in (DECENTRALIZED, CENTRALIZED):
        if not (folder / "config.yaml").is_file():
            raise UserError(f"the shipped policy is missing ({folder}); is this a full clone?")
    start = time.perf_counter()
    out_dir.mkdir(parents=True, exist_ok=True)
    policies = [("decentralized (2 SAC agents)", "decentralized", run_policy(str(DECENTRALIZED))),
                ("centralized (1 SAC agent)", "centralized", run_policy(str(CENTRALIZED))),
                ("scripted expert", "expert", scripted_policy(EXPERT_PRESET))]
    rows, traces = [], {}
    for label, short, policy in policies:
        for faults in (None, *SCENARIOS):
            r = evaluate(policy, faults, episodes, seed, progress=False)
            rows.append({"policy": label, "condition": faults or "nominal",
                         "preset": policy.env.spec_config.preset,
                         **{k: r[k] for k in ("success_rate", "success_ci95", "mean_return")}})
        trace = out_dir / f"demo_{short}.rrd"
        record_under_faults(policy, trace, faults=TRACED, episodes=1, seed=seed)
        traces[short] = str(trace)
    plot = out_dir / "demo.png"
    _plot(rows, plot)
    return {"rows": rows, "episodes": episodes, "traces": traces, "plot": str(plot),
            "policy_dirs": [str(DECENTRALIZED), str(CENTRALIZED)],
            "seconds": time.perf_counter() - start}


def format_demo(r: dict[str, Any]) -> str:
    lines = [f"modbot demo: grasp and lift, {r['episodes']} seeded episodes per condition "
             "(the same episodes for every policy)", "",
             f"  {'policy':<30} {'condition':<19} {'success':>8} {'95 % CI':>11} {'return':>8}"]
    for row in r["rows"]:
        lo, hi = row["success_ci95"]
        lines.append(f"  {row['policy']:<30} {row['condition']:<19} "
                     f"{row['success_rate']:>8.0%} {f'{lo:.0%}–{hi:.0%}':>11} "
                     f"{row['mean_return']:>8.1f}")
    lines += ["", "faults: weak-joint3 (agent A's cluster), locked-wrist-early (agent B's), "
              "swapped-wrist (a module the controller does not know)",
              f"policies: {', '.join(r['policy_dirs'])} (each README.md says how it was trained)",
              f"plot:   {r['plot']}",
              f"traces: {', '.join(r['traces'].values())} (one episode each, under {TRACED})",
              f"open a trace with: tools/venv.sh rerun {r['traces']['decentralized']}",
              f"done in {r['seconds']:.0f} s"]
    return "\n".join(lines)
