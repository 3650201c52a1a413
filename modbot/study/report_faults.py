"""Studies: the fault sections of `modbot study report`: the diagnosis benchmark, re-adaptation
under faults (adaptation.csv) and the closed loop (closed_loop.csv), from the study's tables only.

Closed loop: each run is evaluated under a fault with each response on the same seeded
episodes, so two responses are compared on pairs (the same policy seed and episode seed). The
interval of a difference comes from a two-level bootstrap (modbot.eval.stats.paired_bootstrap):
training seeds, then episodes within each seed, so that it speaks about the system, not about
these few policies.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from modbot.files import atomic_path  # noqa: E402
from modbot.markdown import markdown_table  # noqa: E402
from modbot.spec.base import safe_file_name  # noqa: E402
from modbot.eval.stats import paired_bootstrap  # noqa: E402
from modbot.spec.responses import RESPONSES  # noqa: E402
from modbot.study.tables import ADAPTATION_COLUMNS, CLOSED_LOOP_COLUMNS, read_csv  # noqa: E402

# The differences the closed-loop table shows, and the goal of issue 22 for the first;
# oracle-late (the oracle one control step after the onset) where a study ran it.
PAIRS = (("diagnosed", "oracle"), ("diagnosed", "none"), ("oracle", "none"),
         ("diagnosed", "oracle-late"))
GOAL_POINTS = 0.05  # diagnosed within 5 points of oracle


def _rate(v: str | float | None) -> str:
    return "–" if v in ("", None) else f"{float(v):.0%}"


def _spread(values: list[float]) -> str:
    a = np.array(values)
    text = f"{a.mean():.0%}"
    return text + (f" ({a.min():.0%}–{a.max():.0%})" if len(a) > 1 else "")


def diagnosis_section(rows: list[dict[str, str]], names: list[str]) -> list[str]:
    """The fault diagnosis benchmark of each run (study key `diagnosis`, docs/diagnosis.md)."""
    if not rows:
        return []
    keys = ("detection_rate", "median_delay_steps", "isolation_accuracy", "agent_accuracy",
            "false_alarm_rate")
    steps = lambda v: "–" if v in ("", None) else f"{float(v):g}"  # noqa: E731
    shown = {"median_delay_steps": steps}
    lines = ["## Fault diagnosis", "",
             "Each run's thresholds were calibrated on its own nominal episodes; detection, "
             "delay (control steps from the first step the fault removes > 1 N·m), isolation "
             "(the right joint) and agent rates are pooled over the fault cells' effective "
             "episodes, false alarms over the nominal cell's (`modbot diagnose bench`).",
             ""] + markdown_table(
                 ["experiment", "seed", "detection", "median delay [steps]", "correct joint",
                  "correct agent", "false alarms"],
                 ([name, r["seed"], *(shown.get(k, _rate)(r[k]) for k in keys)]
                  for name in names for r in rows if r["experiment"] == name))
    return lines + [""]


# ----------------------------------------------------------------------------- adaptation
def adaptation_section(folder: Path, out: Path, names: list[str]) -> tuple[list[str], list[str]]:
    """Per fault: success under the fault against adaptation steps, per experiment and agents
    mode (mean over seeds, min–max), with the unadapted policy (step 0) beside; one plot each."""
    path = folder / "adaptation.csv"
    if not path.is_file():
        return [], []
    rows = read_csv(path, ADAPTATION_COLUMNS)
    curves: dict[str, dict[tuple[str, str], dict[str, dict[int, float]]]] = defaultdict(
        lambda: defaultdict(dict))
    for r in rows:
        if r["success_rate"] == "":
            continue
        curves[r["fault"]][(r["experiment"], r["agents"])].setdefault(r["seed"], {})[
            int(r["step"])] = float(r["success_rate"])
    if not curves:
        return [], []
    lines = ["## Re-adaptation under faults", "",
             "Success of the deterministic policy under each fault during `modbot adapt` "
             "(the same seeded evaluation episodes at every point), mean over the runs' seeds "
             "with the min–max in brackets. `affected` trains only the agents whose DoFs the "
             "fault reaches, `all` every agent; `none` is the unadapted policy (each "
             "adaptation's step 0).", ""]
    files = []
    for fault, by in curves.items():
        labels = sorted(by, key=lambda k: (names.index(k[0]) if k[0] in names else 0, k[1]))
        unadapted = {}
        for (experiment, _), seeds in by.items():
            for seed, table in seeds.items():
                if 0 in table:
                    unadapted.setdefault(experiment, {})[seed] = table[0]
        steps = sorted({s for seeds in by.values() for t in seeds.values() for s in t})
        table = []
        for step in steps:
            row = [f"{step:,}"]
            for label in labels:
                values = [t[step] for t in by[label].values() if step in t]
                row.append(_spread(values) if values else "–")
            table.append(row)
        lines += [f"### {fault}", ""] + markdown_table(
            ["adaptation steps", *(f"{e}, {m} (n = {len(by[(e, m)])})" for e, m in labels)],
            table)
        ends = []
        for label in labels:
            finals = [t[max(t)] for t in by[label].values()]
            starts = [t[0] for t in by[label].values() if 0 in t]
            first = [next((f"{s:,}" for s in sorted(t) if t[s] >= 0.8), "never")
                     for t in by[label].values()]
            ends.append([f"{label[0]}, {label[1]}", _spread(starts) if starts else "–",
                         _spread(finals), ", ".join(first)])
        lines += ["", "End of adaptation per curve (unadapted → adapted, and the first "
                  "evaluation at ≥ 80 % per seed):", ""] + markdown_table(
            ["curve", "unadapted (step 0)", "adapted (last evaluation)", "first ≥ 80 %"], ends)
        figure = out / f"adaptation_{safe_file_name(fault)}.png"
        _plot_adaptation(fault, by, labels, unadapted, figure)
        files.append(str(figure))
        lines += ["", f"![re-adaptation under {fault}]({figure.name})", ""]
    return lines, files


def _plot_adaptation(fault, by, labels, unadapted, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    experiments = list(dict.fromkeys(e for e, _ in labels))
    colours = {e: f"C{i % 10}" for i, e in enumerate(experiments)}
    for experiment, mode in labels:
        seeds = list(by[(experiment, mode)].values())
        xs = sorted(set.intersection(*(set(t) for t in seeds)))
        ys = np.array([[t[s] for s in xs] for t in seeds]) * 100
        style = {"all": dict(ls="--", marker="s", ms=3)}.get(mode, dict(ls="-", marker="o", ms=3))
        ax.plot(xs, ys.mean(0), color=colours[experiment], label=f"{experiment}, {mode}", **style)
        if len(ys) > 1:
            ax.fill_between(xs, ys.min(0), ys.max(0), color=colours[experiment], alpha=0.12)
    for experiment, seeds in unadapted.items():
        ax.axhline(100 * np.mean(list(seeds.values())), color=colours[experiment], ls=":",
                   lw=1.2, label=f"{experiment}, none (unadapted)")
    ax.set(xlabel="adaptation steps (env steps under the fault)", ylabel="success [%]",
           ylim=(-3, 103), title=f"re-adaptation under {fault}: mean over seeds, min–max shaded")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


# ----------------------------------------------------------------------------- closed loop
def closed_loop_cells(folder: Path) -> dict[tuple[str, str], dict[str, dict[int, np.ndarray]]]:
    """(experiment, fault) → response → seed → per-episode successes (0/1, in episode order)."""
    path = folder / "closed_loop.csv"
    if not path.is_file():
        return {}
    by: dict = defaultdict(lambda: defaultdict(lambda: defaultdict(dict)))
    for r in read_csv(path, CLOSED_LOOP_COLUMNS):
        by[(r["experiment"], r["fault"])][r["response"]][int(r["seed"])][int(r["episode"])] = \
            float(r["success"])
    return {key: {response: {seed: np.array([episodes[i] for i in sorted(episodes)])
                             for seed, episodes in seeds.items()}
                  for response, seeds in responses.items()}
            for key, responses in by.items()}


def closed_loop_summary(folder: Path) -> list[dict]:
    """Per (experiment, fault): each response's success per seed, and the paired differences
    (PAIRS) with their two-level bootstrap 95 % intervals, over the seeds every response has."""
    summary = []
    for (experiment, fault), by in closed_loop_cells(folder).items():
        responses = [r for r in RESPONSES if r in by]
        seeds = sorted(set.intersection(*(set(by[r]) for r in responses)))
        if not seeds:
            continue
        row = {"experiment": experiment, "fault": fault, "seeds": seeds,
               "episodes": int(len(by[responses[0]][seeds[0]])),
               "success": {r: {s: float(by[r][s].mean()) for s in seeds} for r in responses}}
        for a, b in PAIRS:
            if a in by and b in by and all(len(by[a][s]) == len(by[b][s]) for s in seeds):
                mean, low, high = paired_bootstrap(np.stack([by[a][s] for s in seeds]),
                                                   np.stack([by[b][s] for s in seeds]))
                row[f"{a}_minus_{b}"] = {"mean": mean, "ci95": [low, high]}
        summary.append(row)
    return summary


def closed_loop_section(folder: Path) -> tuple[list[str], list[dict]]:
    summary = closed_loop_summary(folder)
    if not summary:
        return [], []
    late = any("oracle-late" in row["success"] for row in summary)
    responses = RESPONSES if late else RESPONSES[:3]
    pairs = [PAIRS[0], PAIRS[1]] + ([PAIRS[3]] if late else [])
    table = []
    for row in summary:
        cells = []
        for r in responses:
            rates = row["success"].get(r)
            cells.append("–" if rates is None else f"{np.mean(list(rates.values())):.0%} ("
                         + ", ".join(f"{100 * x:.0f}" for x in rates.values()) + ")")
        for a, b in pairs:
            d = row.get(f"{a}_minus_{b}")
            cells.append("–" if d is None else f"{100 * d['mean']:+.0f} ({100 * d['ci95'][0]:+.0f}, "
                         f"{100 * d['ci95'][1]:+.0f})")
        d = row.get("diagnosed_minus_oracle")
        cells.append("–" if d is None else "yes" if d["ci95"][0] >= -GOAL_POINTS else
                     "not shown" if d["ci95"][1] >= -GOAL_POINTS else "no")
        table.append([row["experiment"], row["fault"], len(row["seeds"]), row["episodes"], *cells])
    lines = _closed_loop_table(table, late) + _responded(folder)
    return lines, summary


def _responded(folder: Path) -> list[str]:
    """How each diagnosed episode responded: switched to an adaptation, detected but without a
    library entry for what was diagnosed (no switch: a payload, a mismatch, another joint), or
    not detected."""
    counts: dict[tuple[str, str], list[int]] = {}
    for r in read_csv(folder / "closed_loop.csv", CLOSED_LOOP_COLUMNS):
        if r["response"] != "diagnosed":
            continue
        c = counts.setdefault((r["experiment"], r["fault"]), [0, 0, 0])
        c[0 if r["switched_to"] else 1 if r["switch_step"] != "" else 2] += 1
    if not counts:
        return []
    rows = [[e, f, *(f"{k}/{sum(c)}" for k in c)] for (e, f), c in counts.items()]
    return ["How each `diagnosed` episode responded (what it switched to is in "
            "closed_loop.csv):", ""] + markdown_table(
        ["experiment", "fault", "switched to an adaptation",
         "detected, no library entry for the diagnosis (no switch)", "not detected"],
        rows) + [""]


def _closed_loop_table(table: list[list], late: bool = False) -> list[str]:
    lines = ["## Closed loop: responding to faults", "",
             "Success under each fault with each response (`modbot evaluate --respond`): `none` "
             "keeps the trained policy, `oracle` switches the fault's own agent(s) to the run's "
             "adaptation at the injected fault's onset, `diagnosed` switches what the diagnosis "
             "isolated, when it detects"
             + (", `oracle-late` as the oracle one control step after the onset (the first "
                "step any detector could act)" if late else "")
             + ". Mean over seeds (each seed's rate in brackets, %); "
             "differences in points with a 95 % two-level bootstrap interval (seeds, then "
             "episodes: every response runs the same episodes). \"within 5 points\": the lower "
             "end of diagnosed − oracle's interval is above −5 (yes), its interval straddles "
             "−5 (not shown), or lies below it (no).", ""] + markdown_table(
        ["experiment", "fault", "seeds", "episodes per seed", "none", "oracle", "diagnosed"]
        + (["oracle-late"] if late else [])
        + ["diagnosed − oracle", "diagnosed − none"]
        + (["diagnosed − oracle-late"] if late else []) + ["within 5 points of oracle"], table)
    return lines + [""]
