"""Benchmark fault evaluation, side by side in one run (see docs/benchmarks.md).

    tools/venv.sh modbot bench faults [--run RUN_DIR] [--json]

1. A sweep (`scenarios/sweeps/bench.yaml`, scripted expert) with 2 worker processes against 1:
   episodes per second, and their ratio.
2. Policy inference + env step against the env step alone: a trained run's deterministic
   policy (`--run`, else a two-SAC system on the grasp-and-lift default preset) acting in
   seeded episodes, against the same episodes replayed from its recorded actions in the same env;
   with the compiled actors (modbot/train/compiled_actors.c) and with the NumPy ones.
3. With `--faults SCENARIO...` (only this): a trained run (`--run`, default the shipped
   grasp-two-sac) evaluated under each fault scenario against the plain env step.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from modbot.bench.parallel import machine_parallel_ceiling
from modbot.envs import make_env
from modbot.faults.sweep import expand, load_sweep


def bench_sweep_workers() -> dict:
    """`modbot faults sweep --sweep bench` with --workers 1 and 2, as a user runs it (fresh
    processes both, interpreter start and policy loading included)."""
    spec, _ = load_sweep("bench")
    cells = len(expand(spec, make_env(spec.preset).robot.arm_joints))
    times = {}
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            subprocess.run([sys.executable, "-m", "modbot.cli.main", "faults", "sweep",
                            "--policy", "scripted", "--sweep", "bench", "--out", tmp,
                            "--workers", str(workers)], check=True, capture_output=True)
            times[workers] = time.perf_counter() - start
    # The workload's own ceiling: two independent 1-worker sweeps at once (no shared work).
    with tempfile.TemporaryDirectory() as a, tempfile.TemporaryDirectory() as b:
        start = time.perf_counter()
        procs = [subprocess.Popen([sys.executable, "-m", "modbot.cli.main", "faults", "sweep",
                                   "--policy", "scripted", "--sweep", "bench", "--out", out,
                                   "--workers", "1"], stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL) for out in (a, b)]
        for p in procs:
            p.wait()
        both = time.perf_counter() - start
    n = cells * spec.episodes
    return {"cells": cells, "episodes": n, "episodes_per_s_1_worker": n / times[1],
            "episodes_per_s_2_workers": n / times[2], "speedup": times[1] / times[2],
            "independent_pair_speedup": 2 * times[1] / both}


def _policy_episode(env, system, seed: int, record: list | None = None) -> float:
    """Seconds spent in policy + env steps over one seeded episode (actions into `record`)."""
    clock = time.perf_counter
    obs, _ = env.reset(seed=seed)
    system.reset_episode()
    elapsed = 0.0
    for k in range(env.unwrapped.episode_steps):
        start = clock()
        action = system.act_deterministic(obs, k)
        obs, _, terminated, truncated, _ = env.step(action)
        elapsed += clock() - start
        if record is not None:
            record.append(action)
        if terminated or truncated:
            break
    return elapsed


def _replay(env, seed: int, actions: list) -> float:
    """Seconds spent in env steps replaying `actions` from the seeded reset."""
    clock = time.perf_counter
    env.reset(seed=seed)
    elapsed = 0.0
    for action in actions:
        start = clock()
        env.step(action)
        elapsed += clock() - start
    return elapsed


def _rotating_totals(recorded: list[list], rounds: int, sides) -> dict[str, float]:
    """Total seconds of each side over every recorded episode and round, the order of the sides
    rotated per episode and round. `sides(ep, actions)` → [(name, run), ...]."""
    totals: dict[str, float] = {}
    for r in range(rounds):
        for ep, actions in enumerate(recorded):
            runs = sides(ep, actions)
            shift = (ep + r) % len(runs)
            for name, run in runs[shift:] + runs[:shift]:
                totals[name] = totals.get(name, 0.0) + run()
    return totals


def bench_inference(run_dir: str | None, episodes: int = 5, rounds: int = 3) -> dict:
    """Seeded episodes run in the same env, as an evaluation runs them: with the policy acting
    (compiled actors, and NumPy actors), and replaying its recorded actions (the same
    trajectory, the env alone), in rotating order per episode and round; totals of each side."""
    if run_dir:
        from modbot.train.runs import system_from_run

        system, _ = system_from_run(Path(run_dir))
    else:
        from modbot.spec.base import SCENARIOS_DIR
        from modbot.spec.experiment import load_experiment_spec
        from modbot.train.system import build_system

        spec, _ = load_experiment_spec(str(SCENARIOS_DIR / "experiments" / "paper" / "two-sac.yaml"))
        system = build_system(spec)
    env = system.env
    compiled = system.compiled_actors() is not None

    def with_policy(seed: int, use_compiled: bool, record: list | None = None) -> float:
        system.use_compiled_actors = use_compiled
        return _policy_episode(env, system, seed, record)

    recorded = []
    for ep in range(episodes):
        actions: list = []
        with_policy(ep, compiled, actions)
        recorded.append(actions)
    totals = _rotating_totals(recorded, rounds, lambda ep, actions: [
        ("env", lambda: _replay(env, ep, actions)),
        ("numpy", lambda: with_policy(ep, False)),
        *([("compiled", lambda: with_policy(ep, True))] if compiled else [])])
    system.use_compiled_actors = True
    steps = rounds * sum(len(a) for a in recorded)
    policy_env = totals["compiled"] if compiled else totals["numpy"]
    return {"steps": steps, "compiled_actors": compiled,
            "policy_and_env_steps_per_s": steps / policy_env,
            "env_steps_per_s": steps / totals["env"], "ratio": policy_env / totals["env"],
            "numpy_actors_ratio": totals["numpy"] / totals["env"],
            "policy": run_dir or "two-sac (untrained weights)"}


# The default cases of --faults: motor faults of each agent's cluster, a swapped module (its
# heavier, longer link changes the physics' own cost), and the motor path with nominal physics.
FAULT_CASES = ("weak-joint3", "weak-joint5", "swapped-wrist", "bench-identity-motor")


def bench_fault_evaluation(run_dir: str, faults: list[str], episodes: int = 5,
                           rounds: int = 3) -> dict:
    """Evaluation under each fault scenario, as a sweep cell runs it (the policy acting in the
    fault-injected env), against the plain env step: the same actions replayed in the env
    without faults. Also the faulted env alone (the same actions replayed under the fault), so
    the fault's own cost and inference's can be told apart. Rotating order, totals per side."""
    from modbot.faults.scenario import FaultInjector, load_scenario
    from modbot.train.runs import system_from_run

    system, _ = system_from_run(Path(run_dir))
    plain = system.env
    out = {}
    for name in faults:
        faulted = FaultInjector(make_env(plain.spec_config), load_scenario(name, plain), seed=0)
        recorded = []
        for ep in range(episodes):
            actions: list = []
            _policy_episode(faulted, system, ep, actions)
            recorded.append(actions)
        totals = _rotating_totals(recorded, rounds, lambda ep, actions: [
            ("env_plain", lambda: _replay(plain, ep, actions)),
            ("env_faulted", lambda: _replay(faulted, ep, actions)),
            ("policy_faulted", lambda: _policy_episode(faulted, system, ep))])
        steps = rounds * sum(len(a) for a in recorded)
        out[name] = {"steps": steps, "compiled_env": bool(plain.controller.compiled),
                     "ratio": totals["policy_faulted"] / totals["env_plain"],
                     "fault_only_ratio": totals["env_faulted"] / totals["env_plain"],
                     "plain_env_us_per_step": 1e6 * totals["env_plain"] / steps}
    return {"policy": run_dir, "faults": out}


def _format_fault_evaluation(r: dict) -> str:
    lines = [f"evaluation under faults vs the plain env step ({r['policy']}):"]
    for name, f in r["faults"].items():
        lines.append(f"  {name}: policy + faulted env {f['ratio']:.2f}×, faulted env alone "
                     f"{f['fault_only_ratio']:.2f}× (plain env step {f['plain_env_us_per_step']:.0f} µs)")
    return "\n".join(lines)


def _format_inference(i: dict) -> str:
    kind = "compiled actors" if i["compiled_actors"] else "NumPy actors (no compiler)"
    return (f"policy inference + env step vs env step ({i['policy']}, {kind}): "
            f"{i['policy_and_env_steps_per_s']:.0f} vs {i['env_steps_per_s']:.0f} steps/s, "
            f"ratio {i['ratio']:.2f}; NumPy actors: ratio {i['numpy_actors_ratio']:.2f}")


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    parser.add_argument("--run", help="a trained run for the inference benchmark")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--inference-only", action="store_true", help="skip the sweep timings")
    parser.add_argument("--faults", nargs="*", metavar="SCENARIO",
                        help="only: evaluation of --run under these fault scenarios against the "
                             "plain env step (the issue's ≤ 1.5× goal); without names: "
                             + ", ".join(FAULT_CASES))
    args = parser.parse_args(argv)
    if args.faults is not None:
        r = bench_fault_evaluation(args.run or "modbot/examples/grasp-two-sac",
                                   args.faults or list(FAULT_CASES))
        print(json.dumps(r) if args.json else _format_fault_evaluation(r))
        return
    if args.inference_only:
        i = bench_inference(args.run)
        print(json.dumps(i) if args.json else _format_inference(i))
        return
    result = {"sweep_workers": bench_sweep_workers(), "machine_ceiling": machine_parallel_ceiling(),
              "inference": bench_inference(args.run)}
    if args.json:
        print(json.dumps(result))
        return
    s, i = result["sweep_workers"], result["inference"]
    print(f"sweep ({s['episodes']} episodes): 1 worker {s['episodes_per_s_1_worker']:.2f} ep/s, "
          f"2 workers {s['episodes_per_s_2_workers']:.2f} ep/s, speed-up {s['speedup']:.2f}×; "
          f"two independent 1-worker sweeps at once: {s['independent_pair_speedup']:.2f}×; "
          f"2 processes of pure Python: {result['machine_ceiling']:.2f}×")
    print(_format_inference(i))


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    main()
