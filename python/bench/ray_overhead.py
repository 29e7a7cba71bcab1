"""What Ray adds per shard of a sharded verification (issue 23's target: under 1 s).

    python python/bench/ray_overhead.py [--address 127.0.0.1:PORT] [--shards 4] [--json OUT]

Connects to a running Ray cluster (``--address``; else starts a local one with ``ray.init``) and
measures, warm:
  1. a trivial task's round trip (submit, run, return), the fixed cost of one Ray task;
  2. one shard of an all-regions run (``--net``, default the committed verified network
     nets/verified.onnx; the full NN property) in process (``dlguard.verify(..., shard="0/N")``) and as a Ray task
     (the same call inside ``dlguard.ray``'s task function): the difference is the shard's
     overhead (scheduling, moving the answer's JSON and regions back);
  3. ``dlguard.ray.verify`` with ``--shards`` parts against the unsharded ``dlguard.verify``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import ray

import dlguard
import dlguard.ray as dray

REPO = Path(__file__).resolve().parents[2]
I = REPO / "models" / "highway" / "nn-interface"
PROP = dict(spec=str(I / "all-cars-property.txt"), fixed=str(I / "fixed-bmin"), mapping=str(I / "mapping"))
NET = str(REPO / "nets" / "verified.onnx")


def best(f, n=3):
    ts = []
    for _ in range(n):
        t = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t)
    return min(ts)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--address")
    ap.add_argument("--shards", type=int, default=4)
    ap.add_argument("--json")
    ap.add_argument("--net", default=NET, help="the network (default nets/verified.onnx)")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    ray.init(address=a.address, log_to_driver=False)

    @ray.remote(num_cpus=1)
    def nothing():
        return 0

    ray.get([nothing.remote() for _ in range(8)])
    t = time.perf_counter()
    ray.get([nothing.remote() for _ in range(20)])
    trivial = (time.perf_counter() - t) / 20
    t = time.perf_counter()
    for _ in range(10):
        ray.get(nothing.remote())
    trivial_serial = (time.perf_counter() - t) / 10

    n = a.shards
    net = str(Path(a.net).resolve())
    args = dict(net=net, all_regions=True, threads=1, **PROP)
    task = ray.remote(num_cpus=1, max_retries=0)(dray._part)
    # Interleaved, so that a change of the machine's load hits both sides alike.
    in_process, as_task = [], []
    for _ in range(a.repeat):
        in_process.append(best(lambda: dlguard._dlguard.verify(**args, shard=f"0/{n}"), n=1))
        as_task.append(best(lambda: ray.get(task.remote(args, f"0/{n}")), n=1))
    in_process, as_task = min(in_process), min(as_task)
    single = best(lambda: dlguard.verify(net, all_regions=True, threads=1, **PROP), n=1)
    sharded = best(lambda: dray.verify(net, num_shards=n, threads=1, **PROP), n=1)
    out = {
        "trivial_task_round_trip_s": trivial,
        "trivial_task_serial_round_trip_s": trivial_serial,
        "shard_in_process_s": in_process,
        "shard_as_ray_task_s": as_task,
        "shard_overhead_s": as_task - in_process,
        "single_run_s": single,
        f"ray_verify_{n}_shards_s": sharded,
        "net": net,
        "shards": n,
        "cluster_cpus": ray.cluster_resources().get("CPU"),
    }
    print(json.dumps(out, indent=1))
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
