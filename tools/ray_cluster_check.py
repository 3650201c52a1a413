"""A study on a multi-node Ray cluster, on one machine: the `--address` path of docs/studies.md.

    tools/venv.sh python tools/ray_cluster_check.py [--study smoke] [--nodes 2] [--keep DIR]

Starts a Ray cluster of one head node with no CPUs (so that no task can run beside the driver)
and `--nodes` worker nodes of one CPU each, every one its own raylet and object store, all
listening on 127.0.0.1 only (Ray's test-cluster utility, `ray.cluster_utils.Cluster`, without
token authentication: the ports are not reachable from outside this machine). Then runs the
study three times from empty folders, each a `modbot study run` process of its own, as a user
would:

1. `--backend ray --address HEAD` with shared storage (the default),
2. the same with `--storage ship` (policy copies travel through Ray's object store),
3. `--backend local`,

and compares results.csv and curves.csv of each Ray run with the local one. Exit status 0 where
all are identical. What it cannot show: nodes on different machines (one filesystem, one clock,
one hostname here).
"""

from __future__ import annotations

import argparse
import filecmp
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TABLES = ("results.csv", "curves.csv")


def start_cluster(nodes: int):
    os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"  # every server on 127.0.0.1 only
    from ray.cluster_utils import Cluster

    cluster = Cluster(initialize_head=True, enable_token_auth=False, head_node_args={
        "num_cpus": 0, "node_ip_address": "127.0.0.1", "include_dashboard": False})
    for _ in range(nodes):
        cluster.add_node(num_cpus=1, node_ip_address="127.0.0.1")
    cluster.wait_for_nodes()
    return cluster


def describe(address: str) -> list[str]:
    """Each node of the cluster as Ray sees it, asked from a separate process."""
    code = ("import ray, json; ray.init(address=%r, include_dashboard=False, "
            "log_to_driver=False); print(json.dumps([[n['NodeID'][:8], n['NodeManagerAddress'], "
            "n['Resources'].get('CPU', 0), n['Alive']] for n in ray.nodes()]))" % address)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    import json

    return [f"node {nid}: {ip}, {cpu:g} CPU, {'alive' if alive else 'dead'}"
            for nid, ip, cpu, alive in json.loads(out.stdout.strip().splitlines()[-1])]


def run_study(study: str, out: Path, *extra: str) -> float:
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "modbot.cli.main", "study", "run", study,
                           "--out", str(out), *extra], capture_output=True, text=True)
    if proc.returncode != 0:
        sys.exit(f"modbot study run {' '.join(extra)} failed ({proc.returncode}):\n{proc.stderr}")
    return time.perf_counter() - start


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", default="smoke", help="study name or YAML path (default: smoke)")
    parser.add_argument("--nodes", type=int, default=2, help="worker nodes, one CPU each")
    parser.add_argument("--keep", type=Path, help="write the three output folders here")
    args = parser.parse_args()
    root = args.keep or Path(tempfile.mkdtemp(prefix="modbot-ray-cluster-"))
    root.mkdir(parents=True, exist_ok=True)
    cluster = start_cluster(args.nodes)
    try:
        address = cluster.address
        print(f"cluster at {address}:", *describe(address), sep="\n  ", flush=True)
        runs = {"ray, shared storage": ("--backend", "ray", "--address", address),
                "ray, --storage ship": ("--backend", "ray", "--address", address,
                                        "--storage", "ship")}
        walls = {}
        for i, (name, flags) in enumerate(runs.items()):
            walls[name] = run_study(args.study, root / f"ray{i}", *flags)
    finally:
        cluster.shutdown()
    walls["local"] = run_study(args.study, root / "local", "--backend", "local",
                               "--workers", str(args.nodes))
    same = True
    for i, name in enumerate(runs):
        for table in TABLES:
            equal = filecmp.cmp(root / f"ray{i}" / table, root / "local" / table, shallow=False)
            same &= equal
            print(f"{name}: {table} {'identical to' if equal else 'DIFFERS from'} the local "
                  f"backend's ({walls[name]:.0f} s against {walls['local']:.0f} s)")
    print(f"output folders in {root}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
