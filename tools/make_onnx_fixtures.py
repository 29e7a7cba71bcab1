#!/usr/bin/env python3
"""Generates the small ONNX test networks under crates/nn/tests/data/ and their expected outputs.

Each fixture exercises one graph shape the importer must handle (PyTorch/SB3/tf2onnx/MATLAB
exports). Expected outputs come from onnx.reference.ReferenceEvaluator (float32 arithmetic),
written to <name>.json as {"inputs": [[...]], "outputs": [[...]]} where outputs are the values
the Rust importer should compute (for graphs ending in ArgMax: the scores fed to ArgMax, plus
"argmax": [...]).

Usage:  python3 tools/make_onnx_fixtures.py            (regenerate fixtures)
        python3 tools/make_onnx_fixtures.py --check F  (run onnx.checker + evaluator on F)
Requires: pip install onnx numpy
"""
import json
import os
import sys

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper
from onnx.reference import ReferenceEvaluator

OUT = os.path.join(os.path.dirname(__file__), "..", "crates", "nn", "tests", "data")
rng = np.random.default_rng(20250614)


def init(name, arr, raw=True):
    arr = np.asarray(arr, dtype=np.float32)
    if raw:
        return numpy_helper.from_array(arr, name)
    return helper.make_tensor(name, TensorProto.FLOAT, arr.shape, arr.flatten().tolist())


def vi(name, shape):
    return helper.make_tensor_value_info(name, TensorProto.FLOAT, shape)


def save(name, graph, input_shape, n_inputs=6, argmax_input=None, opset=13):
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", opset)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    path = os.path.join(OUT, name + ".onnx")
    onnx.save(model, path)
    inputs = [rng.uniform(-2, 2, size=input_shape).astype(np.float32) for _ in range(n_inputs)]
    in_name = graph.input[0].name
    ev = ReferenceEvaluator(model)
    record = {"inputs": [x.flatten().tolist() for x in inputs], "outputs": []}
    if argmax_input is not None:
        # Evaluate the scores feeding ArgMax by exposing that value as an output.
        scores_model = onnx.ModelProto()
        scores_model.CopyFrom(model)
        del scores_model.graph.output[:]
        scores_model.graph.output.append(vi(argmax_input, None))
        ev_scores = ReferenceEvaluator(scores_model)
        record["argmax"] = []
    for x in inputs:
        if argmax_input is None:
            (y,) = ev.run(None, {in_name: x})
            record["outputs"].append(np.asarray(y, dtype=np.float64).flatten().tolist())
        else:
            (s,) = ev_scores.run(None, {in_name: x})
            (a,) = ev.run(None, {in_name: x})
            record["outputs"].append(np.asarray(s, dtype=np.float64).flatten().tolist())
            record["argmax"].append(int(np.asarray(a).flatten()[0]))
    with open(os.path.join(OUT, name + ".json"), "w") as f:
        json.dump(record, f, indent=1)
    print("wrote", path)


def w(*shape):
    return rng.normal(0, 0.7, size=shape).astype(np.float32)


def gemm_relu():
    """Gemm with transB=1, alpha/beta, Relu; input [1,3]."""
    nodes = [
        helper.make_node("Gemm", ["x", "W0", "B0"], ["h0"], alpha=0.5, beta=2.0, transB=1, name="g0"),
        helper.make_node("Relu", ["h0"], ["r0"]),
        helper.make_node("Gemm", ["r0", "W1", "B1"], ["y"], name="g1"),  # no transB: W1 is [K,N]
    ]
    g = helper.make_graph(nodes, "gemm_relu", [vi("x", [1, 3])], [vi("y", [1, 2])],
                          [init("W0", w(5, 3)), init("B0", w(5)), init("W1", w(5, 2)), init("B1", w(1, 2))])
    save("gemm_relu", g, [1, 3])


def matmul_norm():
    """MATLAB/tf2onnx style: Sub/Div normalisation, MatMul+Add, float_data (not raw) weights."""
    nodes = [
        helper.make_node("Sub", ["x", "mean"], ["xs"]),
        helper.make_node("Div", ["xs", "range"], ["xn"]),
        helper.make_node("Flatten", ["xn"], ["xf"], axis=1),
        helper.make_node("MatMul", ["xf", "W0"], ["m0"]),
        helper.make_node("Add", ["m0", "B0"], ["h0"]),
        helper.make_node("Relu", ["h0"], ["r0"]),
        helper.make_node("MatMul", ["r0", "W1"], ["m1"]),
        helper.make_node("Add", ["B1", "m1"], ["h1"]),
        helper.make_node("Mul", ["h1", "scale"], ["y"]),
    ]
    g = helper.make_graph(
        nodes, "matmul_norm", [vi("x", [1, 1, 1, 4])], [vi("y", [1, 3])],
        [init("mean", w(1, 1, 1, 4)), init("range", [[[[3.0, 6.28318530718, 1100.0, 0.1]]]]),
         init("W0", w(4, 6), raw=False), init("B0", w(6), raw=False), init("W1", w(6, 3)),
         init("B1", w(3)), init("scale", [0.5, -1.0, 3.0])])
    save("matmul_norm", g, [1, 1, 1, 4])


def sb3_argmax():
    """Stable-Baselines3 DQN export: Cast, Flatten of [1,2,3], Gemm(transB), ArgMax, Reshape."""
    nodes = [
        helper.make_node("Cast", ["obs"], ["c"], to=TensorProto.FLOAT),
        helper.make_node("Flatten", ["c"], ["f"], axis=1),
        helper.make_node("Gemm", ["f", "W0", "B0"], ["h0"], alpha=1.0, beta=1.0, transB=1),
        helper.make_node("Relu", ["h0"], ["r0"]),
        helper.make_node("Gemm", ["r0", "W1", "B1"], ["h1"], transB=1),
        helper.make_node("Relu", ["h1"], ["r1"]),
        helper.make_node("Gemm", ["r1", "W2", "B2"], ["q"], transB=1),
        helper.make_node("ArgMax", ["q"], ["a"], axis=1, keepdims=0),
        helper.make_node("Constant", [], ["shape"],
                         value=helper.make_tensor("shape", TensorProto.INT64, [1], [-1])),
        helper.make_node("Reshape", ["a", "shape"], ["action"]),
    ]
    g = helper.make_graph(
        nodes, "sb3_argmax", [vi("obs", [1, 2, 3])],
        [helper.make_tensor_value_info("action", TensorProto.INT64, [1])],
        [init("W0", w(8, 6)), init("B0", w(8)), init("W1", w(8, 8)), init("B1", w(8)),
         init("W2", w(3, 8)), init("B2", w(3))])
    save("sb3_argmax", g, [1, 2, 3], argmax_input="q")


def column_form():
    """VNN-COMP test-net style: MatMul(W, x) with 1-D x; Gemm with a constant transposed A."""
    nodes = [
        helper.make_node("MatMul", ["W0", "x"], ["m0"]),
        helper.make_node("Add", ["m0", "B0"], ["h0"]),
        helper.make_node("Relu", ["h0"], ["r0"]),
        helper.make_node("Unsqueeze", ["r0", "ax"], ["col"]),
        helper.make_node("Gemm", ["A1", "col", "C1"], ["h1"], transA=1),
        helper.make_node("Identity", ["h1"], ["h1i"]),
        helper.make_node("Reshape", ["h1i", "shape"], ["y"]),
    ]
    g = helper.make_graph(
        nodes, "column_form", [vi("x", [2])], [vi("y", [1, 3])],
        [init("W0", w(4, 2)), init("B0", w(4)), init("A1", w(4, 3)), init("C1", w(3, 1)),
         numpy_helper.from_array(np.array([1], dtype=np.int64), "ax"),
         numpy_helper.from_array(np.array([1, -1], dtype=np.int64), "shape")])
    save("column_form", g, [2])


def unsupported():
    """A Sigmoid node, which the importer must reject naming node and op."""
    nodes = [
        helper.make_node("Gemm", ["x", "W0", "B0"], ["h0"], transB=1),
        helper.make_node("Sigmoid", ["h0"], ["y"], name="squash"),
    ]
    g = helper.make_graph(nodes, "unsupported", [vi("x", [1, 2])], [vi("y", [1, 2])],
                          [init("W0", w(2, 2)), init("B0", w(2))])
    save("unsupported_sigmoid", g, [1, 2], n_inputs=1)


def shared_expected():
    """Reference outputs of the shared networks (../shared relative to the repo) at a few points."""
    shared = os.path.join(os.path.dirname(__file__), "..", "..", "shared")
    nets = ["abz25/nets/highspeed-rew-1-adjusted.onnx", "abz25/nets/highspeed-rew-1.onnx",
            "abz25/nets/nn_small_improved-ld-adjusted.onnx", "abz25/nets/nn_small_improved-ld.onnx",
            "vnncomp/test/test_nano.onnx", "vnncomp/test/test_tiny.onnx", "vnncomp/test/test_small.onnx",
            "vnncomp/test/test_sat.onnx", "vnncomp/test/test_unsat.onnx",
            "vnncomp/rl_benchmarks/onnx/cartpole.onnx", "vnncomp/rl_benchmarks/onnx/lunarlander.onnx",
            "vnncomp/rl_benchmarks/onnx/dubinsrejoin.onnx"]
    out = {}
    for rel in nets:
        model = onnx.load(os.path.join(shared, rel))
        inits = {t.name for t in model.graph.initializer}
        inp = [i for i in model.graph.input if i.name not in inits][0]
        shape = [d.dim_value if d.dim_value > 0 else 1 for d in inp.type.tensor_type.shape.dim]
        ev = ReferenceEvaluator(model)
        xs = [rng.uniform(-1, 1, size=shape).astype(np.float32) for _ in range(3)]
        ys = [np.asarray(ev.run(None, {inp.name: x})[0]).flatten().tolist() for x in xs]
        out[rel] = {"inputs": [x.flatten().tolist() for x in xs], "outputs": ys}
    with open(os.path.join(OUT, "shared_expected.json"), "w") as f:
        json.dump(out, f)
    print("wrote shared_expected.json")


def check(path):
    model = onnx.load(path)
    onnx.checker.check_model(model, full_check=True)
    ev = ReferenceEvaluator(model)
    inp = model.graph.input[0]
    shape = [d.dim_value for d in inp.type.tensor_type.shape.dim]
    elem = inp.type.tensor_type.elem_type
    dtype = np.float64 if elem == TensorProto.DOUBLE else np.float32
    x = np.linspace(-1, 1, int(np.prod(shape))).reshape(shape).astype(dtype)
    (y,) = ev.run(None, {inp.name: x})
    print(json.dumps({"ok": True, "input": x.flatten().tolist(), "output": np.asarray(y).flatten().tolist()}))


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--check":
        check(sys.argv[2])
    else:
        os.makedirs(OUT, exist_ok=True)
        gemm_relu()
        matmul_norm()
        sb3_argmax()
        column_form()
        unsupported()
        shared_expected()
