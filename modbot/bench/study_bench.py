"""Study scaling benchmark: one study of 4 training tasks (reach-two-sac × 4 seeds, real SAC
updates) on 1 worker and on 2 workers of the local backend (and on a private 2-CPU Ray
instance unless --no-ray), side by side in one run, with this machine's own 2-process ceiling.

    tools/venv.sh modbot bench study [--steps 2000] [--no-ray] [--json]

Goal (issue: studies): 2 workers take ≤ 0.6× the time of 1 where the machine has two free cores.
Each configuration runs the whole study from an empty folder, as a user's `modbot study run`
would (worker start-up included).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

from modbot.bench.parallel import machine_parallel_ceiling


def study_file(folder: Path, steps: int) -> Path:
    path = folder / "bench.yaml"
    path.write_text(yaml.safe_dump({
        "name": "bench", "experiments": ["reach-two-sac"], "seeds": [0, 1, 2, 3], "steps": steps,
        "overrides": {"train": {"checkpoint_every": steps},
                      "evaluation": {"every": steps, "episodes": 5}}}))
    return path


def timed_study(study: Path, out: Path, backend: str, workers: int) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "modbot.cli.main", "study", "run", str(study),
                    "--backend", backend, "--workers", str(workers), "--out", str(out)],
                   check=True, capture_output=True)
    return time.perf_counter() - start


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=2000, help="env steps per training task")
    ap.add_argument("--no-ray", action="store_true", help="local backend only")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        study = study_file(tmp, args.steps)
        times = {"local, 1 worker": timed_study(study, tmp / "l1", "local", 1),
                 "local, 2 workers": timed_study(study, tmp / "l2", "local", 2)}
        if not args.no_ray:
            times["ray, 2 CPUs"] = timed_study(study, tmp / "r2", "ray", 2)
        same = all((tmp / d / "results.csv").read_text() == (tmp / "l1" / "results.csv").read_text()
                   for d in (["l2", "r2"] if not args.no_ray else ["l2"]))
    ceiling = machine_parallel_ceiling()
    result = {"tasks": 4, "steps_per_task": args.steps, "seconds": times,
              "ratio_2_workers_to_1": times["local, 2 workers"] / times["local, 1 worker"],
              "machine_ceiling_speedup": ceiling, "identical_results": same}
    if "ray, 2 CPUs" in times:
        result["ratio_ray_2_to_local_1"] = times["ray, 2 CPUs"] / times["local, 1 worker"]
    if args.json:
        print(json.dumps(result))
        return
    for name, seconds in times.items():
        print(f"{name:<18} {seconds:7.1f} s")
    print(f"2 workers / 1 worker: {result['ratio_2_workers_to_1']:.2f}× the time (goal ≤ 0.60)"
          + (f"; Ray 2 CPUs / local 1 worker: {result['ratio_ray_2_to_local_1']:.2f}×"
             if "ratio_ray_2_to_local_1" in result else ""))
    print(f"this machine's ceiling: 2 processes of pure Python run {ceiling:.2f}× as fast as 1 "
          f"(best possible ratio {1 / ceiling:.2f}); results.csv identical across runs: {same}")


if __name__ == "__main__":
    main()
