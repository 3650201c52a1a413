"""How far a joint's velocity reference asks it to travel while it stands still: in nominal
episodes (the longest stall per joint, in control steps and in radians of asked-for travel) and
in the first steps after a joint locks mid-episode. docs/diagnosis.md §6 quotes it: it is why a
stall test, by steps or by travel, cannot find a learned policy's locked joint within 2 steps.

    tools/venv.sh python tools/stall_travel.py modbot/examples/grasp-two-sac [--nominal 30] [--locked 5]
"""

from __future__ import annotations

import argparse

import numpy as np

from modbot.eval.rollout import run_episode
from modbot.faults.scenario import FaultInjector
from modbot.faults.stall import STALL_REFERENCE, StallWatch
from modbot.spec.faults import FaultScenario
from modbot.train.policy import policy_from_run


def stall_record(policy, env, seeds, onset=None, joint=None, after=6):
    """Per episode: the longest stall per joint [steps], its asked-for travel [rad], and for a
    fault at `onset` on `joint` the (steps after onset, stall steps, travel [rad], reference
    [rad/s]) of that joint for `after` steps."""
    base = policy.env.unwrapped
    dt = base.control_dt
    out = []
    for seed in seeds:
        watch = StallWatch(base)
        watch.reset()
        travel = np.zeros(base.n_arm)
        longest, farthest, trail = np.zeros(base.n_arm, int), np.zeros(base.n_arm), []
        t = [0]

        def on_step(action, reward, info):
            run = watch.push()
            ref = base.last_ref
            asked = np.abs(ref) > STALL_REFERENCE
            travel[:] = np.where(run > 0, travel + np.abs(ref) * dt * asked, 0.0)
            np.maximum(longest, run, out=longest)
            np.maximum(farthest, travel, out=farthest)
            if onset is not None and onset <= t[0] < onset + after:
                trail.append((t[0] - onset, int(run[joint]), round(float(travel[joint]), 4),
                              round(float(ref[joint]), 3)))
            t[0] += 1

        run_episode(env, policy, seed, on_step=on_step)
        out.append((longest.copy(), farthest.copy(), trail))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir")
    parser.add_argument("--nominal", type=int, default=30, help="nominal episodes (seeds 10000+)")
    parser.add_argument("--locked", type=int, default=5, help="episodes per locked joint")
    parser.add_argument("--joints", default="panda_joint2,panda_joint4")
    parser.add_argument("--onset", type=int, default=50)
    args = parser.parse_args()
    policy = policy_from_run(args.run_dir)
    base = policy.env.unwrapped
    nominal = stall_record(policy, base, range(10_000, 10_000 + args.nominal))
    print(f"{args.nominal} nominal episodes of {args.run_dir}, per arm joint:")
    print("  longest stall [control steps]:", np.max([r[0] for r in nominal], axis=0).tolist())
    print("  its asked-for travel [rad]:   ",
          np.round(np.max([r[1] for r in nominal], axis=0), 4).tolist())
    for name in args.joints.split(","):
        j = base.robot.arm_joints.index(name)
        scenario = FaultScenario.model_validate({"name": f"locked-{name}", "faults": [
            {"type": "locked_joint", "params": {"joint": name}, "onset_step": args.onset}]})
        env = FaultInjector(base, scenario, seed=0)
        print(f"{name} locked at step {args.onset}: (steps after onset, stall steps, travel "
              "[rad], reference [rad/s])")
        for record in stall_record(policy, env, range(args.locked), args.onset, j):
            print("  ", record[2])


if __name__ == "__main__":
    main()
