"""The module watch's two fits, episode by episode (docs/diagnosis.md §2): for a policy and a
fault scenario, the payload's error over the best module's (the ratio the watch compares with
MODULE_RATIO) and the share of the window's energy the best module leaves (MODULE_FIT), on the
window the diagnoser itself collects; and what the same window gives with the watch's earlier
choices: gravity alone (q̇ = q̈ = 0), q̈ differenced over control steps instead of the last
physics substep, and every step instead of the contact-free ones.

    tools/venv.sh python tools/module_watch_fits.py modbot/examples/grasp-two-sac \
        --calibration docs/results/diagnosis/calibration-grasp-two-sac.json \
        --scenario swapped-wrist --episodes 10 [--gravity] [--control-rate] [--every-step]
        [--window 10]
"""

from __future__ import annotations

import argparse

import numpy as np

import modbot.faults.module_watch as mw
from modbot.eval.rollout import run_episode, scripted_policy
from modbot.faults.diagnosis import Diagnoser
from modbot.faults.diagnosis_bench import _partition
from modbot.faults.diagnosis_calibration import load_calibration
from modbot.faults.scenario import FaultInjector, load_scenario
from modbot.spec.faults import FaultScenario
from modbot.train.policy import policy_from_run


class Variant(mw.ModuleWatch):
    """The watch, with its earlier choices as switches; records what each decision saw."""

    gravity = control_rate = every_step = False
    seen: list[tuple[int, float, float, float]] = []

    def reset(self) -> None:
        super().reset()
        self.last_v = None
        self.control_a = None

    def push(self, r, contact_free):
        env, c = self.env, self.env.controller
        v = np.ascontiguousarray(env.data.qvel[c.pin_qvel]).copy()
        self.control_a = None if self.last_v is None else (v - self.last_v) / env.control_dt
        self.last_v = v
        super().push(r, contact_free or self.every_step)

    def measured_state(self):
        q, v, a = super().measured_state()
        if self.gravity:
            return q, np.zeros_like(v), np.zeros_like(a)
        if self.control_rate:
            return q, v, np.zeros_like(a) if self.control_a is None else self.control_a
        return q, v, a

    def decide(self):
        if len(self.rows) >= 2:
            Variant.seen.append((len(self.rows), *self.fits()[1:]))
        return super().decide()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run", help="a run folder, or 'scripted' (the expert on learn)")
    parser.add_argument("--calibration", required=True)
    parser.add_argument("--scenario", required=True, help="e.g. swapped-wrist, payload")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--gravity", action="store_true", help="fit gravity alone")
    parser.add_argument("--control-rate", action="store_true",
                        help="q̈ differenced over control steps")
    parser.add_argument("--every-step", action="store_true", help="contact or not")
    parser.add_argument("--window", type=int, default=mw.WINDOW_STEPS,
                        help=f"steps in the window (the watch's: {mw.WINDOW_STEPS})")
    args = parser.parse_args()
    policy = scripted_policy("learn") if args.run == "scripted" else policy_from_run(args.run)
    env = policy.env.unwrapped
    cal = load_calibration(args.calibration, env, _partition(policy))
    Variant.gravity, Variant.control_rate = args.gravity, args.control_rate
    Variant.every_step = args.every_step
    mw.WINDOW_STEPS = args.window  # read by the watch's `full`
    faults = [f.model_dump() for f in load_scenario(args.scenario, env).faults]
    print("seed  steps  payload/module  module leaves  payload mass [kg]  diagnosis")
    for seed in range(args.episodes):
        injector = FaultInjector(env, FaultScenario.model_validate(
            {"name": args.scenario, "faults": faults}), seed=seed)
        diagnoser = Diagnoser(env, cal, policy.groups)
        diagnoser.watch = Variant(env, diagnoser.modules.columns)
        diagnoser.reset()
        Variant.seen = []
        run_episode(injector, policy, seed, on_step=lambda *_: diagnoser.update())
        injector.close()
        d = diagnoser.outcome()
        what = "none" if d is None else f"{d.fault_class} {d.joint or ''}".strip()
        if Variant.seen:
            steps, ratio, share, mass = Variant.seen[-1]
            print(f"{seed:4d}  {steps:5d}  {ratio:14.2f}  {100 * share:12.1f} %  {mass:17.2f}"
                  f"  {what}")
        else:
            print(f"{seed:4d}  {'':5}  {'(not watched)':>14}  {'':14}  {'':17}  {what}")


if __name__ == "__main__":
    from modbot.errors import UserError

    try:
        main()
    except UserError as err:  # a bad run folder, calibration or scenario: named, no traceback
        raise SystemExit(f"error: {err}")
