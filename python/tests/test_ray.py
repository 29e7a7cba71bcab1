"""dlguard.ray on a local Ray cluster started here: a head and a worker node on this machine
(loopback only). The sharded run merged equals the unsharded run; a missing part is refused.
Skipped, visibly, without Ray (``pip install ray``)."""

import json
import os
import shutil
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

import dlguard
import dlguard.ray
from conftest import REPO

ray = pytest.importorskip("ray", reason="SKIP: ray is not installed (pip install ray)")

I = REPO / "models" / "highway" / "nn-interface"
PROPERTY = dict(spec=I / "all-cars-property.txt", fixed=I / "fixed-bmin", mapping=I / "mapping")
NET = REPO / "nets" / "verified.onnx"


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cluster():
    # A head node and one worker node (`ray start`, two raylets on 127.0.0.1, one CPU each so
    # that the tasks spread over both), and the driver connected to the head.
    exe = shutil.which("ray", path=os.path.dirname(sys.executable)) or shutil.which("ray")
    if exe is None:
        pytest.skip("SKIP: the `ray` command is not installed beside this Python")
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0")
    port = _free_port()
    address = f"127.0.0.1:{port}"
    common = ["--node-ip-address=127.0.0.1", "--num-cpus=1", "--disable-usage-stats"]
    start = lambda *a: subprocess.run([exe, "start", *a, *common], env=env, check=True, capture_output=True, timeout=120)  # noqa: E731
    try:
        start("--head", f"--port={port}", "--include-dashboard=false")
        start(f"--address={address}")
        ray.init(address=address, log_to_driver=False)
        deadline = time.time() + 60
        while len([n for n in ray.nodes() if n["Alive"]]) < 2 and time.time() < deadline:
            time.sleep(0.5)
        assert len([n for n in ray.nodes() if n["Alive"]]) == 2, ray.nodes()
        yield address
    finally:
        ray.shutdown()
        subprocess.run([exe, "stop", "--force"], env=env, capture_output=True, timeout=120)


def _canonical(regions):
    rows = []
    for r in regions:
        r = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in r.items() if k != "decide_s"}
        rows.append((r["cube"], json.dumps(r["pattern"]), json.dumps(r, sort_keys=True)))
    return [x[2] for x in sorted(rows)]


_COUNTS = ("verdict", "regions", "tiles", "cubes", "engine_disjuncts", "skeleton", "certified", "engine_branches")


@pytest.mark.parametrize("net", [NET, REPO / "nets" / "improved.onnx"], ids=["verified", "improved"])
def test_sharded_verify_on_ray_equals_one_process(cluster, net):
    if net.name == "improved.onnx" and os.environ.get("DLGUARD_SLOW_TESTS") != "1":
        pytest.skip("SKIP: the improved network on Ray takes about 30 s (DLGUARD_SLOW_TESTS=1)")
    single = dlguard.verify(net, all_regions=True, threads=1, **PROPERTY)
    merged = dlguard.ray.verify(net, num_shards=3, threads=1, **PROPERTY)
    assert merged["shards"]["count"] == 3 and merged["shards"]["complete"] is True
    assert {k: merged[k] for k in _COUNTS} == {k: single[k] for k in _COUNTS}
    assert merged["exit_code"] == single["exit_code"]
    assert _canonical(merged["region_list"]) == _canonical(single["region_list"])


def test_sweep_answers_in_request_order(cluster):
    reqs = [dict(net=NET, all_regions=True, threads=1, **PROPERTY), dict(net=REPO / "nets" / "nope.onnx", **PROPERTY)]
    ok = dlguard.ray.sweep(reqs[:1] * 2)
    assert [a["verdict"] for a in ok] == ["safe", "safe"]
    # A request that fails raises its error in the driver (a Ray task error wrapping it).
    with pytest.raises(Exception, match="nope.onnx"):
        dlguard.ray.sweep(reqs)


def test_merge_refuses_a_missing_part(cluster):
    parts = [dlguard._dlguard.verify(str(NET), None, str(PROPERTY["spec"]), str(PROPERTY["fixed"]), str(PROPERTY["mapping"]), True, shard=f"{k}/3") for k in (0, 2)]
    with pytest.raises(ValueError, match="shard 1/3 missing"):
        dlguard.merge([(p[0], p[1]) for p in parts])


def test_ray_overhead_per_shard_is_under_a_second(cluster):
    # A trivial task's round trip, warm: what Ray adds to each shard beyond its own work.
    @ray.remote(num_cpus=1)
    def nothing():
        return 0

    ray.get([nothing.remote() for _ in range(4)])
    t = time.perf_counter()
    ray.get([nothing.remote() for _ in range(10)])
    per_task = (time.perf_counter() - t) / 10
    assert per_task < 1.0, per_task
