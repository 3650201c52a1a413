"""Faults stage: sweep plots: degradation curves (success against torque scale k per joint) and
heatmaps (fault × joint success, one panel per policy, side by side)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from modbot.files import atomic_path  # noqa: E402


def _save(fig, path: Path) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100, bbox_inches="tight")
    plt.close(fig)


def plot_sweep(rows: list[dict[str, Any]], out: Path) -> None:
    """One panel per policy, or per experiment with its seeds pooled where several were swept."""
    from modbot.faults.tables import has_several_seeds, pool_seeds

    if has_several_seeds(rows):
        rows = [{**r, "policy": f"{r['experiment']} ({r['seeds']} "
                 f"seed{'s' if int(r['seeds']) != 1 else ''})"} for r in pool_seeds(rows)]
    policies = sorted({r["policy"] for r in rows})
    joints = sorted({j for r in rows for j in r["joints"]},
                    key=lambda j: (len(j), j))
    nominal = {r["policy"]: r["success_rate"] for r in rows if r["fault"] == "nominal"}

    # Degradation: k = 1 (nominal), weak_motor scales, k = 0 (free_joint).
    fig, axes = plt.subplots(1, len(policies), figsize=(5 * len(policies), 4), squeeze=False)
    for ax, policy in zip(axes[0], policies):
        for joint in joints:
            points = {1.0: nominal.get(policy)}
            for r in rows:
                if r["policy"] != policy or r["joints"] != [joint]:
                    continue
                if r["fault"].startswith("weak_motor") and r["severity"] is not None:
                    points[float(r["severity"])] = r["success_rate"]  # (a fixed scale: no k)
                elif r["fault"] == "free_joint":
                    points[0.0] = r["success_rate"]
            ks = sorted(k for k, v in points.items() if v is not None)
            if len(ks) > 1:
                ax.plot(ks, [100 * points[k] for k in ks], "o-", label=joint)
        ax.set(title=policy, xlabel="torque scale k", ylabel="success rate [%]", ylim=(-3, 103))
        ax.invert_xaxis()
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Degradation under a weakened motor (k = 0: free joint)")
    fig.tight_layout()
    _save(fig, out / "degradation.png")

    # Heatmap: single-joint faults × joint, per policy.
    faults = sorted({r["fault"] for r in rows if len(r["joints"]) == 1})
    fig, axes = plt.subplots(1, len(policies), squeeze=False,
                             figsize=(len(policies) * (2.5 + 0.7 * len(joints)),
                                      1.8 + 0.4 * len(faults)))
    for n, (ax, policy) in enumerate(zip(axes[0], policies)):
        grid = np.full((len(faults), len(joints)), np.nan)
        for r in rows:
            if r["policy"] == policy and len(r["joints"]) == 1:
                grid[faults.index(r["fault"]), joints.index(r["joints"][0])] = r["success_rate"]
        im = ax.imshow(100 * grid, vmin=0, vmax=100, cmap="RdYlGn", aspect="auto")
        ax.set_xticks(range(len(joints)), [j.replace("panda_", "") for j in joints], rotation=45,
                      ha="right", fontsize=8)
        ax.set_yticks(range(len(faults)), faults if n == 0 else [], fontsize=8)
        for (i, k), v in np.ndenumerate(grid):
            if np.isfinite(v):
                ax.text(k, i, f"{100 * v:.0f}", ha="center", va="center", fontsize=7)
        ax.set_title(f"{policy} (nominal {100 * nominal.get(policy, np.nan):.0f} %)", fontsize=9)
    fig.colorbar(im, ax=axes[0].tolist(), label="success rate [%]", shrink=0.8)
    fig.suptitle("Success under single-joint faults (per cent of episodes)", y=1.04)
    _save(fig, out / "heatmap.png")
