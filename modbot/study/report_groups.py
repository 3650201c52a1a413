"""Studies: comparisons under faults, at the level of training seeds (docs/studies.md). Each run
gets one value per group of faults: its mean success over the cells one entry of a sweep file
makes (the entry is the group its author meant: in `robust-held-out`, the training family, the
held-out weak motors, the locked joints) and its success under each closed-loop scenario with
the response `none` (the trained policy as it is). The study's `compare` pairs are then tested
on those values as on the training measures: exact rank tests over seeds, Welch intervals,
Holm's adjustment over this table. Pooled episodes would treat the episodes of one policy as
independent, which they are not.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from modbot.errors import UserError
from modbot.spec.faults import CellSpec
from modbot.study.report_faults import closed_loop_cells


def _pct(x: float) -> str:
    return f"{x:.0%}"


def group_label(cell: CellSpec) -> str:
    """A sweep entry as a short label: 'weak_motor scale 0.5, 0.25 @ joints 1, 2, 4, 6'."""
    joints = ("every joint" if cell.joints == "all" else "joints " + ", ".join(
        j.rsplit("joint", 1)[-1] if "joint" in j else j for j in cell.joints))
    values = (f" {cell.param} " + ", ".join(f"{v:g}" for v in cell.values)) if cell.param else ""
    return f"{cell.type}{values} @ {joints}" + (" (pairs)" if cell.pairs else "")


def _in_entry(row: dict[str, str], cell: CellSpec) -> bool:
    """Whether a sweep row (results.csv) is one of the cells the entry `cell` makes."""
    if row["fault"].split(" ", 1)[0] != cell.type:
        return False
    joints = [j for j in row["joints"].replace(";", ",").split(",") if j]
    if cell.joints != "all" and not set(joints) <= set(cell.joints):
        return False
    if cell.pairs != (len(joints) == 2):
        return False
    if cell.param is not None:
        try:
            return any(abs(float(row["severity"]) - float(v)) < 1e-12 for v in cell.values)
        except ValueError:
            return False
    return True


def sweep_group_values(rows: list[dict[str, str]], reference: str, source: Path
                       ) -> tuple[str, list[tuple[str, dict[str, list[float]]]], str | None]:
    """(the sweep's name, [(label, experiment → per-seed mean success over the entry's
    cells)], None), or (reference, [], why) where its file cannot be read now. `source`: the
    study file, beside which a relative sweep path is read. Only seeds with every cell of the
    entry done count."""
    from modbot.faults.sweep import load_sweep
    from modbot.study.plan import _beside

    try:
        spec, _ = load_sweep(_beside(source, reference))
    except UserError as exc:
        return reference, [], f"sweep `{reference}`: its file cannot be read now ({exc})"
    mine = [r for r in rows if r["kind"] == "sweep" and r["sweep"] == spec.name]
    groups = []
    for cell in spec.cells:
        by: dict[tuple[str, int], dict[str, float]] = {}
        for r in mine:
            if _in_entry(r, cell):
                by.setdefault((r["experiment"], int(r["seed"])), {})[r["condition"]] = \
                    float(r["success_rate"])
        if not by:
            continue
        size = max(len(v) for v in by.values())
        values: dict[str, list[float]] = {}
        for (experiment, seed), cells in sorted(by.items()):
            if len(cells) == size:
                values.setdefault(experiment, []).append(float(np.mean(list(cells.values()))))
        groups.append((f"{group_label(cell)} ({size} cells)", values))
    return spec.name, groups, None


def zero_shot_values(folder: Path) -> list[tuple[str, dict[str, list[float]]]]:
    """[(scenario, experiment → per-seed success with the response `none`)]."""
    by: dict[str, dict[str, list[float]]] = {}
    for (experiment, fault), responses in sorted(closed_loop_cells(folder).items()):
        seeds = responses.get("none", {})
        for seed in sorted(seeds):
            by.setdefault(fault, {}).setdefault(experiment, []).append(float(seeds[seed].mean()))
    return sorted(by.items())


def fault_group_section(folder: Path, study: dict[str, Any], source: Path,
                        rows: list[dict[str, str]]) -> tuple[list[str], list[dict[str, Any]]]:
    """The report section: per-run values per group and the `compare` pairs tested on them.
    `source`: the study file (relative sweep paths are read beside it)."""
    from modbot.markdown import markdown_table
    from modbot.study.report import compare_table
    from modbot.eval.stats import mean_interval

    groups, notes = [], []
    sweeps = study.get("sweeps", [])
    for reference in sweeps if isinstance(sweeps, list) else []:
        if not isinstance(reference, str):
            notes.append(f"study.json: a sweep reference {reference!r} is not a name or path")
            continue
        name, found, why = sweep_group_values(rows, reference, source)
        groups += [(f"{name}: {label}", values) for label, values in found]
        if why:
            notes.append(why)
    groups += [(f"{fault} (zero-shot)", values) for fault, values in zero_shot_values(folder)]
    if not groups:
        return [], []
    names = list(dict.fromkeys(e for _, values in groups for e in values))
    table = []
    for label, values in groups:
        row = [label]
        for experiment in names:
            v = values.get(experiment, [])
            ci = mean_interval(v) if len(v) > 1 else None
            row.append("–" if not v else f"{np.mean(v):.0%}" + (
                "" if ci is None else f" ({max(0.0, ci[1]):.0%}–{min(1.0, ci[2]):.0%})")
                + f", n = {len(v)}")
        table.append(row)
    lines = ["## Success under groups of faults", "",
             "Each run's mean success over the cells of one entry of a sweep file, and its "
             "success under each closed-loop scenario with no response (zero-shot); mean over "
             "seeds with the 95 % t-interval over seeds, n seeds.", ""]
    lines += markdown_table(["group", *names], table) + [""]
    lines += [f"Note: {n}." for n in notes]
    compare = study.get("compare", [])
    pairs = [list(p) for p in compare if isinstance(p, (list, tuple)) and len(p) == 2
             and all(isinstance(x, str) for x in p)] if isinstance(compare, list) else []
    if not pairs:
        return lines, []
    measures = [(f"success: {label}", (lambda values: lambda e: values.get(e, []))(values),
                 _pct) for label, values in groups]
    compared, tests = compare_table(pairs, measures)
    lines += ["### Comparisons under faults", "",
              "The study's pairs on each group: effect a − b (means over seeds) with its Welch "
              "95 % interval, two-sided exact rank test over seeds, Holm-adjusted over this "
              "table (a family of its own, apart from the training measures').", ""]
    return lines + compared + [""], tests
