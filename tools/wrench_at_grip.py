"""What the held object does to the observer's residual under a joint fault (docs/diagnosis.md §3).

Runs the scripted expert on `learn` with one weak motor from a control step, and prints, every
other step of a window, the residual's part that is not the motor's own deficit (r − (τ_applied −
τ_cmd), read from MuJoCo for this check only), MuJoCo's constraint torque on the arm (the contacts
as the simulator has them), the wrench at the grip point that fits it (force [N], moment [N·m],
world axes), and what a force alone leaves [N·m].

    tools/venv.sh python tools/wrench_at_grip.py --joint 6 --scale 0.5 --onset 50 --seed 1000
"""

from __future__ import annotations

import argparse

import numpy as np
import pinocchio as pin

from modbot.eval.rollout import run_episode, scripted_policy
from modbot.faults.diagnosis import LoadDirection
from modbot.faults.scenario import FaultInjector
from modbot.spec.faults import FaultScenario


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--joint", type=int, default=6, help="arm joint, 1-based")
    p.add_argument("--scale", type=float, default=0.5, help="the motor's torque factor k")
    p.add_argument("--onset", type=int, default=50, help="control step of the fault")
    p.add_argument("--seed", type=int, default=1000)
    p.add_argument("--steps", type=int, nargs=2, default=(60, 78), help="window to print")
    args = p.parse_args()
    policy = scripted_policy("learn")
    env = policy.env.unwrapped
    joint = env.robot.arm_joints[args.joint - 1]
    injector = FaultInjector(env, FaultScenario.model_validate({"name": "probe", "faults": [
        {"type": "weak_motor", "params": {"joint": joint, "scale": args.scale},
         "onset_step": args.onset}]}))
    load = LoadDirection(env)
    step = {"t": 0}

    def on_step(action, reward, info):
        t, step["t"] = step["t"], step["t"] + 1
        if not args.steps[0] <= t <= args.steps[1] or t % 2:
            return
        c, n = env.controller, env.n_arm
        commanded = np.clip(env.last_commanded_torque, -c.effort, c.effort)[:n]
        external = env.control_step.residual - (env.applied_torque[:n] - commanded)
        load()
        q = np.ascontiguousarray(env.data.qpos[c.pin_qpos])
        jac = pin.computeFrameJacobian(c.pin_model, c.pin_data, q, load.frame,
                                       pin.LOCAL_WORLD_ALIGNED)[:, c.arm_pin]
        columns = np.vstack([load.linear, jac[3:]]).T  # torque of (F, M) at the grip point
        wrench, *_ = np.linalg.lstsq(columns, external, rcond=None)
        force, *_ = np.linalg.lstsq(load.linear.T, external, rcond=None)
        left = np.linalg.norm(external - load.linear.T @ force)
        constraint = env.data.qfrc_constraint[env.index.arm_qvel]
        print(f"step {t}: residual less the motor {np.round(external, 2)}, MuJoCo's constraint "
              f"torque {np.round(constraint, 2)}; wrench F {np.round(wrench[:3], 2)} N, "
              f"M {np.round(wrench[3:], 2)} N·m; a force alone leaves {left:.2f} N·m")

    run_episode(injector, policy, args.seed, on_step=on_step)
    injector.close()


if __name__ == "__main__":
    main()
