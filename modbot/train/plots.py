"""Training stage: learning curves of run folders (mean ± std over seeds of each experiment)."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from modbot.errors import UserError  # noqa: E402
from modbot.train.runs import read_metrics, read_run_config  # noqa: E402
from modbot.files import atomic_path  # noqa: E402


def _curve(rows, key):
    steps = np.array([float(r["step"]) for r in rows if r.get(key, "") != ""])
    values = np.array([float(r[key]) for r in rows if r.get(key, "") != ""])
    return steps, values


def _save(fig, out: Path) -> None:
    """Written beside `out` and renamed: a figure is whole or absent."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)


def plot_runs(run_dirs: list[Path], out: Path, title: str | None = None,
              success: str = "success_rate", returns: str = "eval_return") -> dict[str, int]:
    """Eval return and success rate against env steps; one line per experiment (the mean over
    its seeds where they all reach, shaded ± std), and each seed as a thin line of its own.
    `success`, `returns`: the metrics.csv columns to plot (runs with an averaged actor also
    have the current weights' columns)."""
    groups: dict[str, list[list[dict[str, str]]]] = defaultdict(list)
    for run in run_dirs:
        name = read_run_config(run)["experiment"]["name"]
        groups[name].append(read_metrics(run))
    if not groups:
        raise UserError("modbot plot: give at least one run folder.")
    fig, (ax_ret, ax_succ) = plt.subplots(1, 2, figsize=(12, 4.5))
    for name, runs in sorted(groups.items()):
        for ax, key in ((ax_ret, returns), (ax_succ, success)):
            curves = [_curve(rows, key) for rows in runs]
            grid = np.unique(np.concatenate([s for s, _ in curves]))
            stop = min(s.max() for s, _ in curves)  # the span every seed covers
            grid = grid[grid <= stop]
            values = np.array([np.interp(grid, s, v) for s, v in curves])
            mean = values.mean(axis=0)  # ± the sample standard deviation over seeds
            std = values.std(axis=0, ddof=1) if len(values) > 1 else np.zeros_like(mean)
            scale = 100.0 if key == success else 1.0
            line, = ax.plot(grid, mean * scale, label=f"{name} ({len(runs)} seed"
                            f"{'s' if len(runs) > 1 else ''})")
            if len(runs) > 1:
                ax.fill_between(grid, (mean - std) * scale, (mean + std) * scale,
                                color=line.get_color(), alpha=0.2)
                for steps, v in curves:  # each seed thin, over its whole length
                    ax.plot(steps, v * scale, color=line.get_color(), lw=0.6, alpha=0.45)
    ax_ret.set(xlabel="env steps", ylabel="mean return (deterministic eval)",
               title="Evaluation return")
    ax_succ.set(xlabel="env steps", ylabel="success rate [%]", title="Evaluation success rate",
                ylim=(-2, 102))
    for ax in (ax_ret, ax_succ):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    _save(fig, out)
    return {name: len(runs) for name, runs in groups.items()}


def plot_average_against_current(run_dirs: list[Path], out: Path) -> None:
    """Runs with SAC's actor_average_tau: per experiment, each seed's success rate of the
    deployed (averaged) weights and of the current weights at the same evaluations, with the
    80 % line; what the average changes, seed by seed."""
    groups: dict[str, list[tuple[int, list[dict[str, str]]]]] = defaultdict(list)
    for run in run_dirs:
        config = read_run_config(run)["experiment"]
        groups[config["name"]].append((config["seed"], read_metrics(run)))
    fig, axes = plt.subplots(1, len(groups), figsize=(6 * len(groups), 4.2), squeeze=False)
    for ax, (name, runs) in zip(axes[0], sorted(groups.items())):
        for i, (seed, rows) in enumerate(sorted(runs)):
            color = f"C{i}"
            for key, style, label in (("success_rate", "-", "average"),
                                      ("success_rate_current_actor", ":", "current")):
                steps, values = _curve(rows, key)
                ax.plot(steps, 100 * values, style, color=color, lw=1.4,
                        label=f"seed {seed}, {label}")
        ax.axhline(80, color="grey", lw=0.8, ls="--")
        ax.set(xlabel="env steps", ylabel="evaluation success [%]", ylim=(-2, 102),
               title=name)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
    fig.suptitle("deployed average of the actor's weights (solid) against the current weights "
                 "(dotted), the same evaluations")
    fig.tight_layout()
    _save(fig, out)
