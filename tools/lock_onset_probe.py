"""Why is a lock found late? Per control step around a locked joint's onset, for given episode
seeds: the diagnoser's regime, the joint's speed and reference, RecentStops' count for it (the
stop test of `--lifted weight-if-stopped`), r less the carried weight alone over that joint's
weight thresholds (and the largest over all joints), the share of it a torque at the joint
alone leaves unexplained, whether a lock there explains r (stall.lock_explains), and the step
the diagnosis comes. docs/diagnosis.md §3 quotes it.

    tools/venv.sh python tools/lock_onset_probe.py RUN_DIR CAL.json --joint 2 --seeds 19,38
"""

from __future__ import annotations

import argparse
from pathlib import Path

from modbot.eval.rollout import run_episode
from modbot.faults.diagnosis import Diagnoser, load_calibration
from modbot.faults.scenario import FaultInjector
from modbot.faults.stall import lock_explains
from modbot.spec.faults import FaultScenario
from modbot.train.policy import policy_from_run


def probe(policy, cal, joint: int, onset: int, seed: int, before: int, after: int) -> None:
    base = policy.env.unwrapped
    name = base.robot.arm_joints[joint]
    scenario = FaultScenario.model_validate({"name": "probe", "faults": [
        {"type": "locked_joint", "params": {"joint": name}, "onset_step": onset}]})
    env = FaultInjector(base, scenario, seed=seed)
    diagnoser = Diagnoser(base, cal, policy.groups)
    diagnoser.reset()
    state = {"step": 0, "found": None}

    def on_step(action, reward, info):
        t = state["step"]
        state["step"] += 1
        found = diagnoser.update()
        first = found is not None and state["found"] is None
        if first:
            state["found"] = found
        if not onset - before <= t <= onset + after:
            return
        r = diagnoser._off_stops(base.control_step.residual)
        jz = diagnoser.load.linear[2]
        line = (f"seed {seed} step {t:3d} {diagnoser._regime:8s} "
                f"|q̇| {diagnoser._speed[joint] * 1e3:7.2f} mrad/s "
                f"ref {base.last_ref[joint] * 1e3:7.1f} mrad/s "
                f"stop count {diagnoser.stops.since[joint]:3d}")
        if diagnoser.weight_if_stopped is not None:
            over, shares = diagnoser.weight_check(r, jz)
            line += (f"  weight alone: {over[joint]:5.2f} of its threshold (largest "
                     f"{over.max():5.2f} at joint {over.argmax() + 1}), unexplained "
                     f"{shares[joint]:4.2f}, a lock explains it: "
                     f"{lock_explains(joint, over, shares)}")
        if first:
            line += f"  DIAGNOSED {found.fault_class} at {found.joint} (step {found.step})"
        print(line)

    run_episode(env, policy, seed, on_step=on_step)
    env.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("calibration", type=Path)
    parser.add_argument("--joint", type=int, required=True, help="arm joint, 1-based")
    parser.add_argument("--seeds", required=True, help="episode seeds, comma-separated")
    parser.add_argument("--onset", type=int, default=50, help="the lock's control step")
    parser.add_argument("--before", type=int, default=1, help="steps shown before the onset")
    parser.add_argument("--after", type=int, default=12, help="steps shown after it")
    args = parser.parse_args()
    policy = policy_from_run(args.run_dir)
    cal = load_calibration(args.calibration, policy.env.unwrapped)
    for seed in (int(s) for s in args.seeds.split(",")):
        probe(policy, cal, args.joint - 1, args.onset, seed, args.before, args.after)


if __name__ == "__main__":
    main()
