"""Studies: `modbot study report OUT`: a Markdown report with plots, from the study's tables
only (results.csv, curves.csv, study.json), so that it can be remade from a committed copy of
them: learning curves (mean ± std over seeds), steps to first and to 80 % success, success with
95 % intervals, the paper's Table 1 statistic (labelled as such), fault heatmaps, and rank tests
between the pairs the study names; the fault sections (diagnosis, re-adaptation, closed loop) are
in modbot/study/report_faults.py. Runs whose SAC agents deploy an averaged actor also get the
current weights' figures beside the average's, read from the policy copies' metrics.csv."""

from __future__ import annotations

import json
import math
import statistics
from collections import defaultdict
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from modbot.errors import UserError  # noqa: E402
from modbot.files import atomic_path, write_atomic  # noqa: E402
from modbot.markdown import markdown_table  # noqa: E402
from modbot.eval.rollout import wilson_interval  # noqa: E402
from modbot.spec.base import safe_file_name  # noqa: E402
from modbot.study.plan import POLICIES  # noqa: E402
from modbot.eval.stats import (TIED, difference_interval, holm, mean_interval, rank_test,  # noqa: E402
                                seeds_for_power, sign_test, success_area, verdict)
from modbot.study.report_faults import (adaptation_section, closed_loop_section,  # noqa: E402
                                        diagnosis_section)
from modbot.study.report_groups import fault_group_section  # noqa: E402
from modbot.study.tables import (CURVE_COLUMNS, LATER_RESULT_COLUMNS, RESULT_COLUMNS,  # noqa: E402
                                 read_csv)


def _num(text: str) -> float | None:
    return None if text in ("", None) else float(text)


def _k(steps: float | None) -> str:
    if steps is None:
        return "–"
    return f"{steps / 1000:.1f} K" if steps >= 1000 else f"{steps:.0f}"


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{x:.0%}"


def _save(fig, path: Path) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def _experiments(rows: list[dict[str, str]]) -> list[str]:
    seen: dict[str, None] = {}
    for r in rows:
        seen.setdefault(r["experiment"], None)
    return list(seen)


# ----------------------------------------------------------------------------- plots
def plot_curves(curves: list[dict[str, str]], names: list[str], path: Path) -> None:
    """Success rate (top) and mean evaluation return (bottom) against env steps: each
    experiment's mean over seeds ± std, each seed thin. The return shows what a system learned
    that success does not (approaching the cube without lifting it scores above zero action but
    0 % success). A run stopped early (train.stop_when: it held the goal) keeps its last value to
    the end."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 7.5), sharex=True)
    _curve_panel(top, curves, names, "success_rate", 100.0)
    top.set(ylabel="evaluation success rate [%]", ylim=(-2, 102),
            title="Learning curves (mean ± std over seeds; thin: each seed)")
    top.legend(fontsize=8)
    _curve_panel(bottom, curves, names, "eval_return", 1.0)
    bottom.set(xlabel="env steps", ylabel="evaluation return (mean over episodes)")
    fig.tight_layout()
    _save(fig, path)


def _curve_panel(ax, curves: list[dict[str, str]], names: list[str], key: str,
                 scale: float) -> None:
    by_run: dict[tuple[str, str], list[tuple[float, float]]] = defaultdict(list)
    for r in curves:
        value = _num(r.get(key, ""))
        if value is not None:
            by_run[(r["experiment"], r["seed"])].append((float(r["step"]), value * scale))
    for index, name in enumerate(names):
        runs = [np.array(v) for (e, _), v in by_run.items() if e == name]
        # The same colour and line for an experiment in both panels; past ten experiments the
        # colours repeat, so the line style changes with each round of them.
        color, line = f"C{index % 10}", ("-", "--", ":", "-.")[index // 10 % 4]
        if not runs:
            continue
        grid = np.unique(np.concatenate([r[:, 0] for r in runs]))
        values = np.array([np.interp(grid, r[:, 0], r[:, 1], right=r[-1, 1]) for r in runs])
        mean = values.mean(0)
        std = values.std(0, ddof=1) if len(values) > 1 else np.zeros_like(mean)
        ax.plot(grid, mean, color=color, ls=line, lw=1.8, label=f"{name} ({len(runs)} seeds)")
        ax.fill_between(grid, mean - std, mean + std, color=color, alpha=0.2)
        for r in runs:
            ax.plot(r[:, 0], r[:, 1], color=color, lw=0.6, alpha=0.45)
    ax.grid(alpha=0.3)


def plot_steps(train: list[dict[str, str]], names: list[str], path: Path) -> None:
    """Steps to first success and to 80 % per seed; open markers at the run's last step: not
    reached within it."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 0.6 * len(names) + 2.2), sharey=True)
    for ax, key, title in ((axes[0], "first_success_step", "first success"),
                           (axes[1], "steps_to_80", "80 % (two evaluations in a row)")):
        for i, name in enumerate(names):
            for r in (r for r in train if r["experiment"] == name):
                value = _num(r[key])
                if value is None:
                    ax.plot(float(r["steps"]), i, "o", mfc="none", color="gray")
                else:
                    ax.plot(value, i, "o", color=f"C{i}")
        ax.set(xlabel="env steps (open circle: not reached by the run's last step)",
               title=f"steps to {title}")
        ax.set_xlim(left=0)
        ax.grid(alpha=0.3)
    axes[0].set_yticks(range(len(names)), names)
    axes[0].invert_yaxis()  # the study's order, top to bottom
    fig.tight_layout()
    _save(fig, path)


def plot_success(rows: list[dict[str, str]], names: list[str], path: Path, what: str) -> None:
    fig, ax = plt.subplots(figsize=(8, 0.6 * len(names) + 2.2))
    for i, name in enumerate(names):
        mine = [r for r in rows if r["experiment"] == name]
        for j, r in enumerate(mine):
            y = i + (j - (len(mine) - 1) / 2) * 0.12
            x, lo, hi = (float(r[k]) * 100 for k in ("success_rate", "success_ci_low",
                                                     "success_ci_high"))
            # max(0, ·): a Wilson bound equals the rate at 0 % and 100 %, up to rounding
            ax.errorbar(x, y, xerr=[[max(0.0, x - lo)], [max(0.0, hi - x)]], fmt="o",
                        color=f"C{i}", capsize=2)
    ax.set_yticks(range(len(names)), names)
    ax.invert_yaxis()
    ax.set(xlabel="success rate [%] (95 % Wilson interval)", xlim=(-2, 102),
           title=f"Success per seed: {what}")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    _save(fig, path)


def plot_heatmap(cells: list[dict[str, str]], names: list[str], sweep: str, path: Path) -> list[str]:
    keys = list(dict.fromkeys(r["condition"] for r in cells))
    grid = np.full((len(names), len(keys)), np.nan)
    for i, name in enumerate(names):
        for j, key in enumerate(keys):
            mine = [r for r in cells if r["experiment"] == name and r["condition"] == key]
            if mine:  # pooled over seeds: every seed ran the same episodes
                grid[i, j] = (sum(float(r["success_rate"]) * int(r["episodes"]) for r in mine)
                              / sum(int(r["episodes"]) for r in mine))
    fig, ax = plt.subplots(figsize=(1.1 * len(keys) + 3, 0.55 * len(names) + 2.5))
    im = ax.imshow(grid * 100, vmin=0, vmax=100, cmap="viridis", aspect="auto")
    for i in range(len(names)):
        for j in range(len(keys)):
            if not math.isnan(grid[i, j]):
                ax.text(j, i, f"{grid[i, j]:.0%}", ha="center", va="center",
                        color="white" if grid[i, j] < 0.6 else "black", fontsize=8)
    ax.set_xticks(range(len(keys)), keys, rotation=35, ha="right", fontsize=8)
    ax.set_yticks(range(len(names)), names)
    fig.colorbar(im, ax=ax, label="success [%] (seeds pooled)")
    ax.set_title(f"Fault sweep '{sweep}'")
    fig.tight_layout()
    _save(fig, path)
    return keys


# ----------------------------------------------------------------------------- tables
def _median(values: list[float | None]) -> float | None:
    values = [v for v in values if v is not None]
    return statistics.median(values) if values else None


def wall_to_80(folder: Path, train: list[dict[str, str]]) -> dict[tuple[str, str], float | None]:
    """Per (experiment, seed) of a run that reached 80 %: its wall time there [min], the run's
    own clock (metrics.csv `wall_s`: demonstrations and evaluations included) at the evaluation
    of its steps to 80 %, read from the policy copy; a run whose copy or row is missing is left
    out. Wall times depend on what else ran on the machine: compare within one study."""
    from modbot.train.runs import read_metrics

    out: dict[tuple[str, str], float | None] = {}
    for r in train:
        copy = folder / POLICIES / r["experiment"] / f"seed{r['seed']}"
        step = _num(r["steps_to_80"])
        try:
            rows = read_metrics(copy)
        except UserError:
            continue
        if step is None:
            out[(r["experiment"], r["seed"])] = None  # not reached: censored
            continue
        at = [_num(str(m.get("wall_s", ""))) for m in rows if _num(str(m.get("step", ""))) == step]
        if at and at[0] is not None:
            out[(r["experiment"], r["seed"])] = at[0] / 60.0
    return out


def training_tables(train: list[dict[str, str]], names: list[str],
                    walls: dict[tuple[str, str], float | None] | None = None) -> list[str]:
    walls = walls or {}
    with_wall = any(v is not None for v in walls.values())

    def minutes(value: float | None) -> str:
        return "–" if value is None else f"{value:.1f}"

    rows = []
    for name in names:
        mine = [r for r in train if r["experiment"] == name]
        for r in mine:
            held = {"True": "yes", "False": f"no (min {_pct(_num(r['min_after_80']))})",
                    "": "–"}[r["held_80"]]
            rows.append([
                name, r["seed"], _k(_num(r["steps"])), _k(_num(r["first_success_step"])),
                _k(_num(r["steps_to_80"])), held,
                f"{float(r['success_rate']):.0%} ({float(r['success_ci_low']):.0%}–"
                f"{float(r['success_ci_high']):.0%})",
                f"{float(r['max_train_episode_return']):.1f}" if r["max_train_episode_return"]
                else "–"] + ([minutes(walls.get((name, r["seed"])))] if with_wall else []))
        best = [_num(r["max_train_episode_return"]) for r in mine]
        best = [b for b in best if b is not None]
        reached = sum(r["steps_to_80"] != "" for r in mine)
        rows.append([
            f"**{name}**", f"{reached}/{len(mine)} reached 80 %",
            _k(_median([_num(r["steps"]) for r in mine])),
            _k(_median([_num(r["first_success_step"]) for r in mine])),
            _k(_median([_num(r["steps_to_80"]) for r in mine])),
            f"{sum(r['held_80'] == 'True' for r in mine)}/{len(mine)} held",
            _pct(_median([float(r["success_rate"]) for r in mine])),
            f"{statistics.mean(best):.1f} ± {statistics.stdev(best) if len(best) > 1 else 0.0:.1f}"
            " (sample std)" if best else "–"] + ([minutes(_median(
                [v for (e, _), v in walls.items() if e == name and v is not None]))]
                if with_wall else []))
    return markdown_table(
        ["experiment", "seed", "steps", "first success", "80 % (2 evals)", "held ≥ 80 %",
         "last evaluation (95 % CI)",
         "max training-episode return (paper's Table 1 statistic)"]
        + (["wall time to 80 % [min]"] if with_wall else []), rows)


def pooled(rows: list[dict[str, str]]) -> tuple[int, int]:
    successes = sum(round(float(r["success_rate"]) * int(r["episodes"])) for r in rows)
    return successes, sum(int(r["episodes"]) for r in rows)


def run_areas(curves: list[dict[str, str]], budget: float) -> dict[tuple[str, str], float]:
    """(experiment, seed) → its mean success over the budget (stats.success_area)."""
    points: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for r in curves:
        points.setdefault((r["experiment"], r["seed"]), []).append(
            (float(r["step"]), float(r["success_rate"])))
    return {k: a for k, v in points.items() if (a := success_area(v, budget)) is not None}


def comparisons(pairs: list[list[str]], train: list[dict[str, str]],
                final: list[dict[str, str]], what: str, curves: list[dict[str, str]] = (),
                budget: float | None = None,
                walls: dict[tuple[str, str], float | None] | None = None
                ) -> tuple[list[str], list[dict[str, Any]]]:
    """Every declared pair on the primary measure (mean success over the budget, where the
    study has curves and a budget) and the secondary ones; Holm's adjustment over the whole
    family of tests in the table; per test the effect (a − b, means over seeds) with its
    Welch interval, and the seeds per arm that 80 % power would take at the effect seen."""
    areas = run_areas(list(curves), budget) if budget else {}

    def steps_to(key):  # censored (not reached within the run): +inf
        return lambda name: [_num(r[key]) or math.inf for r in train if r["experiment"] == name]

    def success(name):
        return [float(r["success_rate"]) for r in final if r["experiment"] == name]

    def mean_return(name):  # tells apart systems that all stay at 0 % success
        return [float(r["mean_return"]) for r in final
                if r["experiment"] == name and r.get("mean_return") not in ("", None)]

    def area(name):
        return [a for (experiment, _), a in sorted(areas.items()) if experiment == name]

    # First success is the paper's own measure (its headline: about 600 K against 2 M steps).
    measures = ([(f"mean success over {_k(budget)} steps (primary)", area, _pct)]
                if areas else [])
    def wall(name):  # censored (not reached): +inf; runs without a policy copy: left out
        return [math.inf if v is None else v for (e, _), v in sorted((walls or {}).items())
                if e == name]

    measures += [("steps to first success", steps_to("first_success_step"), _k),
                 ("steps to 80 %", steps_to("steps_to_80"), _k),
                 *([("wall time to 80 % [min]", wall, lambda v: f"{v:.1f} min")]
                   if walls and any(v is not None for v in walls.values()) else []),
                 (f"success ({what})", success, _pct),
                 (f"return ({what})", mean_return, lambda v: f"{v:.0f}")]
    return compare_table(pairs, measures)


def compare_table(pairs: list[list[str]], measures: list[tuple]
                  ) -> tuple[list[str], list[dict[str, Any]]]:
    """The comparisons table of `pairs` on `measures` [(name, experiment → per-seed values,
    formatter)]: per test the medians, the effect (a − b, means over seeds) with its Welch
    interval, the exact rank test's p, Holm's adjustment over the whole table, and the seeds per
    arm that 80 % power would take at the effect seen."""
    rows: list[tuple] = []
    for a, b in pairs:
        for measure, get, fmt in measures:
            x, y = get(a), get(b)
            if not x or not y:
                missing = " and ".join(n for n, v in ((a, x), (b, y)) if not v)
                rows.append((a, b, measure, None, f"no finished run of {missing} yet", fmt, x, y))
                continue
            rows.append((a, b, measure, rank_test(x, y), None, fmt, x, y))
    adjusted = holm([row[3]["p"] if row[3] else None for row in rows])
    # The confirmatory family: the declared comparisons on the primary measure alone (the
    # other measures are secondary, adjusted over the whole table).
    primary = holm([row[3]["p"] if row[3] and row[2].endswith("(primary)") else None
                    for row in rows])
    table, out = [], []
    for (a, b, measure, test, why, fmt, x, y), p_holm, p_primary in zip(rows, adjusted, primary):
        if test is None:
            table.append([f"{a} vs {b}", measure, "–", "–", "–", "–", "–", "–", why])
            continue
        med = [statistics.median(v) for v in (x, y)]
        shown = [("not reached" if math.isinf(m) else fmt(m)) for m in med]
        diff = difference_interval(x, y)
        effect = ("– (a run did not reach it)" if diff is None and not all(map(math.isfinite, x + y))
                  else "–" if diff is None else
                  f"{_signed(diff[0], fmt)} ({_signed(diff[1], fmt)} to {_signed(diff[2], fmt)})")
        need = seeds_for_power(x, y)
        if test["method"] == TIED:  # no test to adjust: one value everywhere
            verdict_text = verdict(test)
        elif p_primary is not None:
            verdict_text = verdict({**test, "p": p_primary}) + " after Holm over the primary family"
        else:
            verdict_text = verdict({**test, "p": p_holm}) + " after Holm"
        table.append([f"{a} vs {b}", measure, f"{shown[0]} vs {shown[1]}", effect,
                      f"{test['p']:.3f} ({test['method']})",
                      "–" if p_primary is None else f"{p_primary:.3f}", f"{p_holm:.3f}",
                      "–" if need is None else ("> 10,000" if need > 10_000 else need),
                      verdict_text])
        out.append({"a": a, "b": b, "measure": measure, **test, "p_holm": p_holm,
                    "p_holm_primary": p_primary,
                    "effect": None if diff is None else diff[0],
                    "effect_ci95": None if diff is None else list(diff[1:]),
                    "seeds_for_80_power": need, "verdict": verdict_text})
    header = ["comparison", "measure", "medians", "effect a − b (95 % CI over seeds)",
              "p (rank test)", "Holm p, primary family", "Holm p", "seeds for 80 % power",
              "verdict"]
    if all(p is None for p in primary):  # no primary measure in this table: no such column
        header.pop(5)
        table = [row[:5] + row[6:] for row in table]
    return markdown_table(header, table), out


def _signed(value: float, fmt) -> str:
    return ("−" if value < 0 else "+") + fmt(abs(value))


def _lowest(values: list[float | None]) -> float | None:
    values = [v for v in values if v is not None]
    return min(values) if values else None


def averaged_actor_section(folder: Path, train: list[dict[str, str]], names: list[str],
                           out: Path) -> tuple[list[str], list[str]]:
    """Runs with SAC's actor_average_tau score the current weights beside the deployed average
    at every evaluation (metrics.csv): both policies' figures, seed by seed, and a plot."""
    from modbot.train.plots import plot_average_against_current
    from modbot.train.runs import read_metrics, run_figures

    pairs = []
    for r in train:
        copy = folder / POLICIES / r["experiment"] / f"seed{r['seed']}"
        try:
            rows = read_metrics(copy)
        except UserError:
            continue
        if rows and rows[0].get("success_rate_current_actor"):
            pairs.append((r, copy, run_figures(copy),
                          run_figures(copy, column="success_rate_current_actor")))
    if not pairs:
        return [], []

    def held(f):
        return "–" if f["held_80"] is None else (
            "yes" if f["held_80"] else f"no (min {_pct(f['min_after_80'])})")

    lines = ["## Averaged actor against the current weights", "",
             "Each evaluation also scored the current (not averaged) weights on the same "
             "episodes (`actor_average_tau`, docs/training.md); training is the same for both, "
             "so each row is a paired comparison within one run.", ""]
    table = []
    for name in names:
        mine = [(r, a, c) for r, _, a, c in pairs if r["experiment"] == name]
        for r, a, c in mine:
            table.append([name, r["seed"], f"{_k(a['steps_to_80'])} / {_k(c['steps_to_80'])}",
                          held(a), held(c),
                          f"{_pct(a['min_after_first_80'])} / {_pct(c['min_after_first_80'])}",
                          f"{_pct(a['final_success'])} / {_pct(c['final_success'])}"])
        if mine:
            table.append([
                f"**{name}**", f"{len(mine)} seeds",
                f"{_k(_median([a['steps_to_80'] for _, a, _ in mine]))} / "
                f"{_k(_median([c['steps_to_80'] for _, _, c in mine]))}",
                f"{sum(bool(a['held_80']) for _, a, _ in mine)}/{len(mine)} held",
                f"{sum(bool(c['held_80']) for _, _, c in mine)}/{len(mine)} held",
                f"{_pct(_lowest([a['min_after_first_80'] for _, a, _ in mine]))} / "
                f"{_pct(_lowest([c['min_after_first_80'] for _, _, c in mine]))}", ""])
    lines += markdown_table(
        ["experiment", "seed", "80 % (2 evals): average / current", "held ≥ 80 %: average",
         "held ≥ 80 %: current", "lowest after the first single ≥ 80 %: average / current",
         "last evaluation: average / current"], table)
    wins = sum(bool(a["held_80"]) and not c["held_80"] for _, _, a, c in pairs)
    losses = sum(bool(c["held_80"]) and not a["held_80"] for _, _, a, c in pairs)
    test = sign_test(wins, losses)
    lines += ["", f"Held ≥ 80 %, paired over the {len(pairs)} runs: the average held where the "
              f"current weights did not in {wins} runs, the reverse in {losses}; exact two-sided "
              f"sign test over these discordant runs: p = {test['p']:.3f} (the smallest p "
              f"{wins + losses} discordant runs can give is {test['min_p']:.3f})."]
    plot_average_against_current([copy for _, copy, _, _ in pairs], out / "average_vs_current.png")
    lines += ["", "![averaged against current weights](average_vs_current.png)", ""]
    return lines, [str(out / "average_vs_current.png")]


def write_report(folder: Path, out: Path | None = None) -> dict[str, Any]:
    folder = Path(folder)
    out = Path(out or folder)
    out.mkdir(parents=True, exist_ok=True)
    results = read_csv(folder / "results.csv", RESULT_COLUMNS, later=LATER_RESULT_COLUMNS)
    curves = read_csv(folder / "curves.csv", CURVE_COLUMNS)
    try:
        info = json.loads((folder / "study.json").read_text())
        study = info["study"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise UserError(f"{folder / 'study.json'}: missing or not a study record ({exc}).") from None
    if not results:
        raise UserError(f"{folder / 'results.csv'}: no finished task yet.")
    names = _experiments(results)
    train = [r for r in results if r["kind"] == "train"]
    evaluation = [r for r in results if r["kind"] == "evaluate"]
    files = []
    lines = [f"# Study `{study['name']}`", "", study.get("description", ""), "",
             f"Made by `{info.get('command', 'modbot study run')}` (backend "
             f"{info.get('backend')}), then `modbot study report {folder}`. Versions: "
             + ", ".join(f"{k} {v}" for k, v in sorted(info.get("versions", {}).items())) + ".",
             "", f"{len(train)} trained runs: {len(names)} experiments × seeds "
             f"{', '.join(map(str, study['seeds']))}.", ""]
    if curves:
        plot_curves(curves, names, out / "curves.png")
        files.append(str(out / "curves.png"))
        lines += ["## Learning", "", "![learning curves](curves.png)", "",
                  "Top: success rate; bottom: mean evaluation return, which shows what a "
                  "system learned short of success. "
                  "A run stopped early (`stop_when`: it held the goal at consecutive "
                  "evaluations) is drawn at its last value to the end of its experiment's "
                  "longest run.", ""]
    if train:
        plot_steps(train, names, out / "steps.png")
        files.append(str(out / "steps.png"))
        walls = wall_to_80(folder, train)
        lines += training_tables(train, names, walls) + [
            "", "\"80 % (2 evals)\": the first of two consecutive evaluations at ≥ 80 %; "
            "\"held\": every later evaluation ≥ 80 %. The last column is the statistic of the "
            "paper's Table 1 (the highest return of any training episode), reported for "
            "comparison with it only: it measures the luckiest episode, not the policy.", "",
            "![steps to success](steps.png)", ""]
        averaged, plots = averaged_actor_section(folder, train, names, out)
        lines += averaged
        files += plots
    final, what = (evaluation, "final evaluation") if evaluation else (train, "last training evaluation")
    if final:
        plot_success(final, names, out / "success.png", what)
        files.append(str(out / "success.png"))
        table = []
        for name in names:
            mine = [r for r in final if r["experiment"] == name]
            k, n = pooled(mine)
            lo, hi = wilson_interval(k, n)
            seed_level = mean_interval([float(r["success_rate"]) for r in mine])
            table.append([name, len(mine), ", ".join(f"{float(r['success_rate']):.0%}" for r in mine),
                          "–" if seed_level is None else
                          f"{seed_level[0]:.0%} ({max(0, seed_level[1]):.0%}–"
                          f"{min(1, seed_level[2]):.0%})",
                          f"{k}/{n} = {k / n:.0%} ({lo:.0%}–{hi:.0%})"])
        lines += [f"## Success: {what}", ""] + markdown_table(
            ["experiment", "seeds", "per seed", "mean over seeds (95 % t-interval over seeds)",
             "episodes pooled (95 % Wilson CI)"], table)
        lines += ["", "The seed-level interval is the one a claim about the systems (not about "
                  "these policies) needs: the pooled one treats every episode of every policy "
                  "as independent, which the seeds are not.", ""]
        lines += ["", "![success per seed](success.png)", ""]
    sweeps = list(dict.fromkeys(r["sweep"] for r in results if r["kind"] == "sweep"))
    for sweep in sweeps:
        cells = [r for r in results if r["sweep"] == sweep]
        path = out / f"heatmap_{safe_file_name(sweep)}.png"
        keys = plot_heatmap(cells, names, sweep, path)
        files.append(str(path))
        lines += [f"## Fault sweep `{sweep}`", "", "Success rate, seeds pooled (95 % CI):", ""]
        table = []
        for name in names:
            row = [name]
            for key in keys:
                mine = [r for r in cells if r["experiment"] == name and r["condition"] == key]
                if not mine:
                    row.append("–")
                    continue
                k, n = pooled(mine)
                lo, hi = wilson_interval(k, n)
                row.append(f"{k / n:.0%} ({lo:.0%}–{hi:.0%})")
            table.append(row)
        lines += markdown_table(["experiment", *keys], table)
        lines += ["", f"![fault sweep {sweep}]({path.name})", ""]
    lines += diagnosis_section([r for r in results if r["kind"] == "diagnose"], names)
    adaptation, plots = adaptation_section(folder, out, names)
    lines += adaptation
    files += plots
    closed_loop, closed_summary = closed_loop_section(folder)
    lines += closed_loop
    # The study file, beside which relative sweep paths are read; else the folder's copy.
    source = info.get("source")
    source = Path(source) if isinstance(source, str) and Path(source).is_file() \
        else folder / "study.yaml"
    groups, group_tests = fault_group_section(folder, study, source, results)
    lines += groups
    tests = []
    if study.get("compare"):
        budget = study.get("steps") or max((float(r["step"]) for r in curves), default=None)
        table, tests = comparisons(study["compare"], train, final, what, curves, budget,
                                   walls if train else None)
        lines += ["## Comparisons", "", "Primary measure (the same in every study; fixed "
                  "before the runs only where the study's file says so, as "
                  "scenarios/studies/powered.yaml does): each run's "
                  "mean success over the study's budget (the area under its success curve "
                  "over the budget; after a run's last evaluation, its last value: the stop "
                  "rule ends a run that held the goal). Two-sided exact rank (Mann–Whitney) "
                  "tests over seeds. Holm's adjustment twice: over the primary family (the "
                  "study's declared comparisons on the primary measure, its confirmatory "
                  "tests; their verdicts use it) and over every test in the table (the "
                  "secondary measures' verdicts use it); effects are "
                  "differences of means over seeds with Welch t-intervals; the seeds for 80 % "
                  "power are those a two-sample t-test at α = 0.05 would need per arm if the "
                  "effect seen were the true one. "
                  "A run that never reached first success (or 80 %) counts as slower than every "
                  "run that did. First success: the first in-training evaluation with a "
                  "successful episode (the paper's measure). "
                  "\"No difference detectable\" means the seeds are too few for any outcome "
                  "to reach p ≤ 0.05. Return: the mean return of each seed's final-evaluation "
                  "episodes; it tells apart systems that all stay at 0 % success (it is not the "
                  "paper's Table 1 statistic).", ""] + table + [""]
    write_atomic(out / "report.md", "\n".join(lines) + "\n")
    write_atomic(out / "summary.json", json.dumps(
        {"study": study["name"], "tests": tests,
         **({"fault_group_tests": group_tests} if group_tests else {}),
         **({"closed_loop": closed_summary} if closed_summary else {})},
        indent=2, default=str) + "\n")
    files = [str(out / "report.md"), str(out / "summary.json")] + files
    return {"study": study["name"], "files": files}
