"""Does the held object's inertia explain what `--lifted weight` leaves in the residual? At
every lifted step of the given nominal episodes (seeds where the weight model raised a false
alarm), the largest |seen r_j| / threshold_j of the lifted regime with r judged three ways:
less any force at the grip point (`force`), less a vertical force (`weight`), and less a force
along g − a, a point mass moving with the grip point, a its acceleration [m/s²] taken two ways
(MuJoCo's q̈ at the control step's last substep, read for this check only, and the encoders'
velocity differenced over the control step). docs/diagnosis.md §6 quotes it.

    tools/venv.sh python tools/lifted_inertia_probe.py modbot/examples/grasp-two-sac CAL.json 30702,30316,30354
"""

from __future__ import annotations

import argparse

import numpy as np
import pinocchio as pin

from modbot.eval.rollout import run_episode
from modbot.faults.diagnosis import Diagnoser, load_calibration
from modbot.faults.residual import project_off, seen_residual
from modbot.train.policy import policy_from_run

GRAVITY = np.array([0.0, 0.0, -9.81])  # [m/s²]


def grip_acceleration(env, frame: int, offset: np.ndarray) -> np.ndarray:
    """The grip point's acceleration [m/s²] from MuJoCo's q, q̇, q̈ through the controller's
    Pinocchio model (a rigid offset from the tip frame)."""
    c = env.controller
    q, v, a = (np.ascontiguousarray(x[idx]) for x, idx in (
        (env.data.qpos, c.pin_qpos), (env.data.qvel, c.pin_qvel), (env.data.qacc, c.pin_qvel)))
    pin.forwardKinematics(c.pin_model, c.pin_data, q, v, a)
    pin.updateFramePlacements(c.pin_model, c.pin_data)
    acc = pin.getFrameClassicalAcceleration(c.pin_model, c.pin_data, frame,
                                            pin.LOCAL_WORLD_ALIGNED)
    vel = pin.getFrameVelocity(c.pin_model, c.pin_data, frame, pin.LOCAL_WORLD_ALIGNED)
    lever = c.pin_data.oMf[frame].rotation @ offset
    w = vel.angular
    return acc.linear + np.cross(acc.angular, lever) + np.cross(w, np.cross(w, lever))


def probe(policy, cal, seed: int) -> dict[str, float]:
    """The largest ratio over the episode's lifted steps per way of judging r."""
    base = policy.env.unwrapped
    diagnoser = Diagnoser(base, cal, policy.groups)
    load = diagnoser.load
    largest = dict.fromkeys(("force", "weight", "inertia-mujoco", "inertia-encoders"), 0.0)
    state = {"velocity": None}

    def on_step(action, reward, info):
        diagnoser.update()
        linear = load.linear
        velocity = linear @ base.data.qvel[base.index.arm_qvel]  # of the grip point [m/s]
        previous, state["velocity"] = state["velocity"], velocity
        if diagnoser._regime != "lifted" or previous is None:
            return
        r = diagnoser._off_stops(base.control_step.residual)
        thresholds = diagnoser.thresholds["lifted"]
        seen = {"force": seen_residual(r, linear[2], linear, "lifted", "force", load.twist,
                                       "force"),
                "weight": project_off(r, linear[2])[0]}
        for name, acc in (("inertia-mujoco", grip_acceleration(base, load.frame, load.offset)),
                          ("inertia-encoders", (velocity - previous) / base.control_dt)):
            seen[name] = project_off(r, linear.T @ (GRAVITY - acc))[0]
        for name, s in seen.items():
            largest[name] = max(largest[name], float(np.max(np.abs(s) / thresholds)))

    run_episode(policy.env, policy, seed, on_step=on_step)
    return largest


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir")
    parser.add_argument("calibration", help="a calibration of modbot diagnose calibrate")
    parser.add_argument("seeds", help="comma-separated nominal episode seeds")
    args = parser.parse_args()
    policy = policy_from_run(args.run_dir)
    cal = load_calibration(args.calibration, policy.env.unwrapped)
    print("largest |seen r_j| / threshold_j over the lifted steps, r less: "
          "force | weight | g - a (MuJoCo's a) | g - a (encoders' a)")
    for seed in (int(s) for s in args.seeds.split(",")):
        row = probe(policy, cal, seed)
        print(f"  seed {seed}: " + " | ".join(f"{v:.2f}" for v in row.values()))


if __name__ == "__main__":
    main()
