"""Faults stage: a paired comparison of two experiments over the cells of a sweep, so that "more
robust" is a statement with an error bar.

A sweep evaluates every policy on the same episode seeds in every cell (`episode_success` in
cells.jsonl, one entry per seed). For one cell, experiment A's success on episode j is the mean
over A's training seeds of their outcome on that episode, and likewise for B; the difference is
the mean over episodes of A's minus B's. Its 95 % interval comes from a bootstrap that resamples
both sources of chance: the training seeds of each experiment (with replacement) and the
episodes (with replacement, the same ones for A and B: the pairing).

That bootstrap treats the few training seeds of an experiment as if they were many: with three a
side it gives intervals about half as wide as the seeds allow. So the comparison over all faulted
cells is also made at the level of training seeds, the unit a claim about a training method is
about: each seed's mean success over the faulted cells, A's seeds against B's, with a Welch
t-interval of the difference and the exact rank test over seeds (modbot.eval.stats).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from modbot.errors import UserError
from modbot.eval.stats import difference_interval, rank_test
from modbot.markdown import markdown_table


@dataclass(frozen=True)
class CellComparison:
    key: str
    fault: str
    joints: tuple[str, ...]
    a_success: float  # mean over seeds and episodes
    b_success: float
    a_range: tuple[float, float]  # min and max over A's seeds
    b_range: tuple[float, float]
    difference: float  # a_success − b_success
    ci95: tuple[float, float]
    seeds: tuple[int, int]
    episodes: int
    # Over all faulted cells only: each training seed's mean success, and the comparison of
    # A's seeds against B's (Welch t-interval, exact rank test; `seed_level`).
    seed_means: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    seed_level: dict | None = None

    @property
    def excludes_zero(self) -> bool:
        return self.ci95[0] > 0 or self.ci95[1] < 0


def _matrix(rows: list[dict]) -> np.ndarray:
    """Seeds × episodes of 0/1 outcomes."""
    return np.array([r["episode_success"] for r in rows], dtype=float)


def _bootstrap(a: np.ndarray, b: np.ndarray, draws: int, rng: np.random.Generator,
               chunk: int = 500) -> np.ndarray:
    """Bootstrap distribution of mean(a) − mean(b); a, b are [seeds, cells, episodes]."""
    out = []
    for start in range(0, draws, chunk):  # bounded memory for large sweeps
        n = min(chunk, draws - start)
        sa = rng.integers(0, a.shape[0], (n, a.shape[0]))
        sb = rng.integers(0, b.shape[0], (n, b.shape[0]))
        ep = rng.integers(0, a.shape[2], (n, a.shape[2]))
        # Mean over the resampled seeds (per cell and episode), then over resampled episodes.
        diff = a[sa].mean(axis=1) - b[sb].mean(axis=1)  # [n, cells, episodes]
        picked = np.take_along_axis(diff, ep[:, None, :].repeat(diff.shape[1], axis=1), axis=2)
        out.append(picked.mean(axis=(1, 2)))
    return np.concatenate(out)


def compare(rows: list[dict], a: str, b: str, draws: int = 10_000, seed: int = 0
            ) -> tuple[list[CellComparison], CellComparison]:
    """Per-cell comparisons of experiment `a` against `b`, and one over all faulted cells."""
    by: dict[tuple[str, str], list[dict]] = {}
    for r in rows:
        if "episode_success" not in r:
            continue
        by.setdefault((r["experiment"] or r["policy"], r["key"]), []).append(r)
    experiments = {e for e, _ in by}
    for name in (a, b):
        if name not in experiments:
            raise UserError(f"no cells of experiment '{name}' with per-episode outcomes in this "
                            f"sweep; experiments there: {', '.join(sorted(experiments)) or 'none'} "
                            "(sweeps before per-episode outcomes were recorded cannot be paired).")
    keys = [k for (e, k) in by if e == a and (b, k) in by]
    rng = np.random.default_rng(seed)
    out, faulted = [], []
    for key in dict.fromkeys(keys):
        ra, rb = by[(a, key)], by[(b, key)]
        ma, mb = _matrix(ra), _matrix(rb)
        if ma.shape[1] != mb.shape[1]:
            raise UserError(f"cell '{key}': {a} has {ma.shape[1]} episodes, {b} {mb.shape[1]}; "
                            "a paired comparison needs the same episodes.")
        boot = _bootstrap(ma[:, None, :], mb[:, None, :], draws, rng)
        out.append(CellComparison(
            key, ra[0]["fault"], tuple(ra[0]["joints"]), float(ma.mean()), float(mb.mean()),
            (float(ma.mean(axis=1).min()), float(ma.mean(axis=1).max())),
            (float(mb.mean(axis=1).min()), float(mb.mean(axis=1).max())),
            float(ma.mean() - mb.mean()),
            (float(np.percentile(boot, 2.5)), float(np.percentile(boot, 97.5))),
            (len(ra), len(rb)), ma.shape[1]))
        if ra[0]["fault"] != "nominal":
            faulted.append((ma, mb))
    if not faulted:
        raise UserError(f"no faulted cell holds both '{a}' and '{b}'.")
    seeds_a = min(m.shape[0] for m, _ in faulted)
    seeds_b = min(m.shape[0] for _, m in faulted)
    all_a = np.stack([m[:seeds_a] for m, _ in faulted], axis=1)  # [seeds, cells, episodes]
    all_b = np.stack([m[:seeds_b] for _, m in faulted], axis=1)
    boot = _bootstrap(all_a, all_b, draws, rng)
    per_seed_a = all_a.mean(axis=(1, 2)).tolist()
    per_seed_b = all_b.mean(axis=(1, 2)).tolist()
    welch = difference_interval(per_seed_a, per_seed_b)
    test = rank_test(per_seed_a, per_seed_b)
    seed_level = {"difference": float(np.mean(per_seed_a) - np.mean(per_seed_b)),
                  "ci95": None if welch is None else (welch[1], welch[2]),
                  "p": test["p"], "min_p": test["min_p"], "method": test["method"]}
    overall = CellComparison(
        "all faulted cells", "all", (), float(all_a.mean()), float(all_b.mean()),
        (float(all_a.mean(axis=(1, 2)).min()), float(all_a.mean(axis=(1, 2)).max())),
        (float(all_b.mean(axis=(1, 2)).min()), float(all_b.mean(axis=(1, 2)).max())),
        float(all_a.mean() - all_b.mean()),
        (float(np.percentile(boot, 2.5)), float(np.percentile(boot, 97.5))),
        (seeds_a, seeds_b), all_a.shape[2], (tuple(per_seed_a), tuple(per_seed_b)), seed_level)
    return out, overall


def comparison_table(cells: list[CellComparison], overall: CellComparison, a: str, b: str
                     ) -> str:
    lines = [f"Paired comparison, {a} (A) against {b} (B): success on the same episode seeds, "
             "mean over each experiment's training seeds (min–max over seeds); difference A − B "
             "with a 95 % bootstrap interval over training seeds and episodes.", ""]
    lines += markdown_table(
        ["cell", "A success", "B success", "A − B", "95 % CI", ""],
        ([c.key, f"{c.a_success:.0%} ({c.a_range[0]:.0%}–{c.a_range[1]:.0%})",
          f"{c.b_success:.0%} ({c.b_range[0]:.0%}–{c.b_range[1]:.0%})", f"{c.difference:+.0%}",
          f"{c.ci95[0]:+.0%} to {c.ci95[1]:+.0%}",
          "**A more robust**" if c.ci95[0] > 0 else "**B more robust**" if c.ci95[1] < 0 else ""]
         for c in [overall, *cells]))
    level = overall.seed_level
    if level is not None:
        (na, nb), means = overall.seeds, overall.seed_means
        ci = "no interval (fewer than 2 seeds a side)" if level["ci95"] is None else \
            f"Welch 95 % interval over seeds {level['ci95'][0]:+.1%} to {level['ci95'][1]:+.1%}"
        lines += ["", f"At the level of training seeds (each seed's mean success over the faulted "
                  f"cells; A: {', '.join(f'{v:.1%}' for v in means[0])}; B: "
                  f"{', '.join(f'{v:.1%}' for v in means[1])}): A − B = "
                  f"{level['difference']:+.1%}, {ci}; exact rank test over seeds p = "
                  f"{level['p']:.3f} (n = {na} vs {nb}; the smallest p these seeds allow: "
                  f"{level['min_p']:.3f})."]
    named = [c for c in cells if c.excludes_zero]
    lines += ["", f"Cells whose interval excludes 0: {len(named)} of {len(cells)}"
              + (": " + ", ".join(f"{c.key} ({c.difference:+.0%})" for c in named) if named else ".")]
    return "\n".join(lines)
