"""dlguard.verify and dlguard.prove answer exactly what the command line answers."""

import json
import os
import subprocess

import numpy as np
import pytest

import dlguard
from conftest import REPO, dlguard_binary, need_shared


def _cli_json(args):
    exe = dlguard_binary()
    if exe is None:
        pytest.skip("SKIP: no built dlguard binary (cargo build --release -p dlguard)")
    p = subprocess.run([exe, *args, "--json"], capture_output=True, text=True)
    assert p.returncode in (0, 1, 3), p.stderr
    return json.loads(p.stdout), p.returncode


def _without_times(d):
    return {k: v for k, v in d.items() if k not in ("time_s", "exit_code", "region_list")}


def test_verify_unsat_equals_the_cli():
    t = need_shared("vnncomp/test")
    ours = dlguard.verify(t / "test_small.onnx", vnnlib=t / "test_small.vnnlib", threads=1)
    assert ours["verdict"] == "unsat" and ours["certified"] is True and ours["exit_code"] == 0
    cli, code = _cli_json(["verify", "--net", str(t / "test_small.onnx"), "--vnnlib", str(t / "test_small.vnnlib"), "--threads", "1", "--quiet"])
    assert code == ours["exit_code"]
    assert set(cli) == set(_without_times(ours)) | {"time_s"}
    assert _without_times(cli) == _without_times(ours)


def test_verify_sat_equals_the_cli():
    t = need_shared("vnncomp/test")
    net, prop = t / "test_sat.onnx", t / "test_prop.vnnlib"
    ours = dlguard.verify(net, vnnlib=prop, threads=1)
    assert ours["verdict"] == "sat" and ours["exit_code"] == 1
    assert ours["counterexample"] is not None
    cli, code = _cli_json(["verify", "--net", str(net), "--vnnlib", str(prop), "--threads", "1", "--quiet"])
    assert code == 1
    assert _without_times(cli) == _without_times(ours)


def test_verify_all_regions_returns_numpy_regions():
    """An all-regions run (cut by its time limit, so the counts depend on the machine's speed):
    every region reported comes back, its numbers as numpy arrays, each witness inside its
    polytope and certain regions' witnesses mapped to their outputs by the region's affine map."""
    t = need_shared("vnncomp/test")
    net, prop = t / "test_sat.onnx", t / "test_prop.vnnlib"
    ours = dlguard.verify(net, vnnlib=prop, all_regions=True, timeout=3)
    assert ours["verdict"] in ("sat", "unknown") and ours["exit_code"] in (1, 3)
    regions = ours["region_list"]
    assert len(regions) == ours["regions"]["certain"] + ours["regions"]["uncertain"] > 0
    for r in regions[:50]:
        A, b, x = r["A"], r["b"], r["witness_input"]
        assert isinstance(A, np.ndarray) and A.ndim == 2 and A.shape[1] == x.shape[0]
        assert (A @ x <= b + 1e-6 * (1 + np.abs(b))).all()
        if r["status"] == "certain":
            np.testing.assert_allclose(r["M"] @ x + r["c"], r["witness_output"], rtol=1e-6, atol=1e-9)


def test_verify_bad_input_raises_the_cli_messages():
    with pytest.raises(ValueError, match=r"a property is required \(--vnnlib PROP.vnnlib"):
        dlguard.verify(REPO / "nets" / "improved.onnx")
    with pytest.raises(ValueError, match="--mapping is required"):
        dlguard.verify(REPO / "nets" / "improved.onnx", spec="x")
    with pytest.raises(ValueError, match=r"--timeout 0: need a number of seconds"):
        dlguard.verify(REPO / "nets" / "improved.onnx", vnnlib="x", timeout=0)
    with pytest.raises(ValueError, match="cannot read /nonexistent.vnnlib"):
        dlguard.verify(REPO / "nets" / "improved.onnx", vnnlib="/nonexistent.vnnlib")
    with pytest.raises(ValueError, match="--setting"):
        dlguard.verify(REPO / "nets" / "improved.onnx", vnnlib="x", setting={"no_such_setting": 1})


def test_verify_argmax_graph_is_refused_with_the_cli_message():
    net = REPO / "crates" / "nn" / "tests" / "data" / "sb3_argmax.onnx"
    t = need_shared("vnncomp/test")
    with pytest.raises(ValueError, match="the graph ends in ArgMax"):
        dlguard.verify(net, vnnlib=t / "test_small.vnnlib")
    exe = dlguard_binary()
    if exe:
        p = subprocess.run([exe, "verify", "--net", str(net), "--vnnlib", str(t / "test_small.vnnlib")], capture_output=True, text=True)
        with pytest.raises(ValueError) as e:
            dlguard.verify(net, vnnlib=t / "test_small.vnnlib")
        assert p.stderr.strip() == "error: " + str(e.value)


def test_prove_the_bundled_model_entry():
    out = dlguard.prove("bundled", entry="ABZ/Safety - Back", timeout=60)
    assert out["exit_code"] == 0, out
    (entry,) = out["entries"]
    assert entry["name"] == "ABZ/Safety - Back" and entry["status"] == "proved"
    with pytest.raises(ValueError, match='no entry named "nope"'):
        dlguard.prove("bundled", entry="nope")
    exe = dlguard_binary()
    if exe:
        cli, code = _cli_json(["prove", str(REPO / "models/highway/abz25.kyx"), "--entry", "ABZ/Safety - Back"])
        assert code == 0
        # The verdicts and the fields; counts of solver calls depend on timing under load.
        assert [(e["name"], e["status"]) for e in out["entries"]] == [
            (e["name"], e["status"]) for e in cli["entries"]
        ]
        assert [sorted(e) for e in out["entries"]] == [sorted(e) for e in cli["entries"]]


@pytest.mark.skipif(
    os.environ.get("DLGUARD_SLOW_TESTS") != "1",
    reason="SKIP: slow (about 2 min under load); DLGUARD_SLOW_TESTS=1 runs it (.ci/run does)",
)
def test_verify_polynomial_property_equals_the_cli():
    """The paper's full NN property on the committed proved-safe network (about 25 s each on
    an idle machine): the same verdict, certification and counts as `dlguard verify --json`."""
    p = REPO / "models" / "highway" / "nn-interface"
    net = REPO / "nets" / "verified.onnx"
    args = dict(spec=p / "all-cars-property.txt", fixed=p / "fixed-bmin", mapping=p / "mapping")
    ours = dlguard.verify(net, all_regions=True, **args)
    assert ours["verdict"] == "safe" and ours["certified"] is True and ours["exit_code"] == 0
    assert ours["region_list"] == [], "refuted leaves are not returned"
    cli, code = _cli_json(["verify", "--net", str(net), "--spec", str(args["spec"]), "--fixed", str(args["fixed"]),
                           "--mapping", str(args["mapping"]), "--all-regions", "--quiet"])
    assert code == 0
    drop = ("time_s", "time_breakdown", "exit_code", "region_list")
    assert {k: v for k, v in cli.items() if k not in drop} == {k: v for k, v in ours.items() if k not in drop}
