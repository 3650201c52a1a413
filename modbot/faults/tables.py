"""Faults stage: a sweep's tables. `results.csv` / `results.md`: one row per policy and cell;
where several seeds of one experiment were swept, also `results_by_experiment.csv` / a second
table in `results.md`: their success rates pooled per cell (mean, and the range over seeds)."""

from __future__ import annotations

import csv
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from modbot.markdown import markdown_table
from modbot.files import atomic_path

FIELDS = ["policy", "experiment", "fault", "joints", "severity", "episodes", "success_rate",
          "success_ci_low", "success_ci_high", "mean_return", "lift_height", "grasp_rate",
          "max_tracking_error", "recovery_time", "recovered_fraction"]
POOLED_FIELDS = ["experiment", "seeds", "fault", "joints", "severity", "episodes",
                 "success_rate", "success_min", "success_max", "mean_return"]


def experiment_of(row: dict[str, Any]) -> str:
    return row.get("experiment") or row["policy"]  # cells written before seeds were pooled


def pool_seeds(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per experiment and cell: success and return averaged over the experiment's
    policies (seeds; each ran the same seeded episodes), with the range of success over them."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        groups[(experiment_of(r), r["key"])].append(r)
    pooled = []
    for (experiment, key), members in groups.items():
        success = np.array([m["success_rate"] for m in members])
        first = members[0]
        pooled.append({"experiment": experiment, "policy": experiment, "key": key,
                       "seeds": len(members), "fault": first["fault"], "joints": first["joints"],
                       "severity": first["severity"],
                       "episodes": sum(m["episodes"] for m in members),
                       "success_rate": float(success.mean()), "success_min": float(success.min()),
                       "success_max": float(success.max()),
                       "mean_return": float(np.mean([m["mean_return"] for m in members]))})
    return pooled


def has_several_seeds(rows: list[dict[str, Any]]) -> bool:
    policies = defaultdict(set)
    for r in rows:
        policies[experiment_of(r)].add(r["policy"])
    return any(len(p) > 1 for p in policies.values())


def _write_atomic(path: Path, write) -> None:
    with atomic_path(path) as tmp, tmp.open("w", newline="") as f:
        write(f)


def _csv(rows: list[dict[str, Any]], fields: list[str], extra) -> Any:
    def write(f):
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        for r in rows:
            w.writerow({**{k: r.get(k) for k in fields}, "joints": "+".join(r["joints"]),
                        **extra(r)})
    return write


def write_tables(rows: list[dict[str, Any]], out: Path) -> None:
    _write_atomic(out / "results.csv", _csv(rows, FIELDS, lambda r: {
        "experiment": experiment_of(r), "success_ci_low": r["success_ci95"][0],
        "success_ci_high": r["success_ci95"][1]}))
    lines = markdown_table(
        ["policy", "fault", "joints", "success", "95 % CI", "return", "lift [m]"],
        ([r["policy"], r["fault"], "+".join(r["joints"]) or "–", f"{r['success_rate']:.0%}",
          f"{r['success_ci95'][0]:.0%}–{r['success_ci95'][1]:.0%}", f"{r['mean_return']:.0f}",
          f"{r['lift_height']:.3f}"] for r in rows))
    if has_several_seeds(rows):
        pooled = pool_seeds(rows)
        _write_atomic(out / "results_by_experiment.csv", _csv(pooled, POOLED_FIELDS,
                                                              lambda r: {}))
        lines += ["", "Pooled over each experiment's seeds (mean success; min–max over seeds):",
                  ""] + markdown_table(
            ["experiment", "seeds", "fault", "joints", "success", "over seeds", "return"],
            ([r["experiment"], r["seeds"], r["fault"], "+".join(r["joints"]) or "–",
              f"{r['success_rate']:.0%}", f"{r['success_min']:.0%}–{r['success_max']:.0%}",
              f"{r['mean_return']:.0f}"] for r in pooled))
    _write_atomic(out / "results.md", lambda f: f.write("\n".join(lines) + "\n"))
