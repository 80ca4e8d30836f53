#!/usr/bin/env python3
"""Writes one tiny ONNX model per common operator, at several opsets, for
scripts/onnx_op_support.sh (which ONNX operators each engine runs) and the engine tests.

Every model takes "x", float 1x1x16x16 (what air_hloc_check_model feeds with op.cfg,
written next to the models), applies one operator (with fixed constant weights or
parameters as initializers) and outputs "y" (TopK also "i", its int64 indices). A model is
written for each opset in --opsets at or above the operator's first opset here, and for
that first opset; the
models are named OP_opsetN.onnx. Versions follow python3-onnx (Debian 12: onnx 1.12,
opsets up to 17).
"""
import argparse
import os

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

SIZE = 16
RNG = np.random.default_rng(5)


def const(name, value, dtype=np.float32):
    return numpy_helper.from_array(np.asarray(value, dtype), name)


def weights(name, shape):
    return const(name, RNG.standard_normal(shape))


def node(op, inputs, outputs=("y",), **attrs):
    return helper.make_node(op, list(inputs), list(outputs), **attrs)


def unary(op):
    return lambda opset: ([node(op, ["x"])], [])


def conv(opset):
    return [node("Conv", ["x", "w", "b"], kernel_shape=[3, 3], pads=[1, 1, 1, 1])], [
        weights("w", (4, 1, 3, 3)), weights("b", (4,))]


def conv_transpose(opset):
    return [node("ConvTranspose", ["x", "w"], kernel_shape=[2, 2], strides=[2, 2])], [
        weights("w", (1, 2, 2, 2))]


def batch_norm(opset):
    return [node("BatchNormalization", ["x", "s", "b", "m", "v"])], [
        const("s", [1.5]), const("b", [0.1]), const("m", [0.4]), const("v", [0.2])]


def pool(op):
    return lambda opset: ([node(op, ["x"], kernel_shape=[2, 2], strides=[2, 2])], [])


def reshape(opset):
    return [node("Reshape", ["x", "shape"])], [const("shape", [1, 4, 64], np.int64)]


def dynamic_reshape(opset):
    # PyTorch's x.view(x.size(0), -1): the target shape computed from Shape at run time.
    unsqueeze = (node("Unsqueeze", ["n"], ["n1"], axes=[0]) if opset < 13 else
                 node("Unsqueeze", ["n", "ax0"], ["n1"]))
    return [node("Shape", ["x"], ["s"]), node("Gather", ["s", "zero"], ["n"], axis=0), unsqueeze,
            node("Concat", ["n1", "minus1"], ["shape"], axis=0), node("Reshape", ["x", "shape"])], [
        const("zero", 0, np.int64), const("minus1", [-1], np.int64), const("ax0", [0], np.int64)]


def transpose(opset):
    return [node("Transpose", ["x"], perm=[0, 1, 3, 2])], []


def flatten(opset):
    return [node("Flatten", ["x"], axis=1)], []


def concat(opset):
    return [node("Concat", ["x", "x"], axis=1)], []


def slice_op(opset):
    return [node("Slice", ["x", "st", "en", "ax"])], [
        const("st", [2, 1], np.int64), const("en", [10, 15], np.int64), const("ax", [2, 3], np.int64)]


def gather(opset):
    return [node("Gather", ["x", "idx"], axis=3)], [const("idx", [0, 2, 5], np.int64)]


def unsqueeze_axes(axes):
    # Opset 11: axes an attribute; 13: an input (here an initializer).
    def make(opset):
        if opset < 13:
            return [node("Unsqueeze", ["x"], axes=axes)], []
        return [node("Unsqueeze", ["x", "axes"])], [const("axes", axes, np.int64)]
    return make


def unsqueeze_computed_axes(opset):
    # Opset 13's axes input, computed in the graph (as exporters' shape arithmetic gives).
    return [node("Add", ["one", "zero"], ["axes"]), node("Unsqueeze", ["x", "axes"])], [
        const("one", [1], np.int64), const("zero", [0], np.int64)]


def squeeze(opset):
    if opset < 13:
        return [node("Squeeze", ["x"], axes=[1])], []
    return [node("Squeeze", ["x", "axes"])], [const("axes", [1], np.int64)]


def resize(mode):
    def make(opset):
        return [node("Resize", ["x", "roi", "scales"], mode=mode)], [
            const("roi", []), const("scales", [1, 1, 2, 2])]
    return make


def matmul(opset):
    return [node("MatMul", ["x", "w"])], [weights("w", (SIZE, 8))]


def gemm(opset):
    return [node("Flatten", ["x"], ["f"], axis=1), node("Gemm", ["f", "w", "b"], transB=1)], [
        weights("w", (8, SIZE * SIZE)), weights("b", (8,))]


def broadcast(op):
    return lambda opset: ([node(op, ["x", "c"])], [const("c", RNG.uniform(0.5, 2, (1, 1, 1, SIZE)))])


def reduce(op):
    return lambda opset: ([node(op, ["x"], axes=[2, 3], keepdims=1)], [])


def softmax(opset):
    return [node("Softmax", ["x"], axis=-1)], []


def lp_norm(opset):
    return [node("LpNormalization", ["x"], axis=-1, p=2)], []


def gelu(opset):
    # PyTorch's exact GELU: x * 0.5 * (1 + erf(x / sqrt(2))).
    return [node("Div", ["x", "sqrt2"], ["d"]), node("Erf", ["d"], ["e"]),
            node("Add", ["e", "one"], ["p"]), node("Mul", ["x", "p"], ["m"]),
            node("Mul", ["m", "half"])], [
        const("sqrt2", np.sqrt(2.0)), const("one", 1.0), const("half", 0.5)]


def pow_op(opset):
    return [node("Pow", ["x", "two"])], [const("two", 2.0)]


def clip(opset):
    if opset < 11:
        return [node("Clip", ["x"], min=0.2, max=0.8)], []
    return [node("Clip", ["x", "lo", "hi"])], [const("lo", 0.2), const("hi", 0.8)]


def topk(opset):
    return [node("TopK", ["x", "k"], ["y", "i"], axis=-1)], [const("k", [4], np.int64)]


def grid_sample(opset):
    grid = RNG.uniform(-1, 1, (1, 8, 8, 2))
    return [node("GridSample", ["x", "grid"], align_corners=0)], [const("grid", grid)]


def layer_norm(opset):
    return [node("LayerNormalization", ["x", "s", "b"], axis=-1)], [
        weights("s", (SIZE,)), weights("b", (SIZE,))]


def einsum(opset):
    return [node("Einsum", ["x", "w"], equation="bchw,wk->bchk")], [weights("w", (SIZE, 8))]


def cast_int(opset):
    return [node("Cast", ["x"], ["c"], to=TensorProto.INT64), node("Cast", ["c"], to=TensorProto.FLOAT)], []


# name: (first opset here, builder)
OPERATORS = {
    "Conv": (11, conv), "ConvTranspose": (11, conv_transpose),
    "BatchNormalization": (11, batch_norm), "Relu": (11, unary("Relu")),
    "Sigmoid": (11, unary("Sigmoid")), "Tanh": (11, unary("Tanh")), "Exp": (11, unary("Exp")),
    "Sqrt": (11, unary("Sqrt")), "Abs": (11, unary("Abs")), "Softmax": (11, softmax),
    "MaxPool": (11, pool("MaxPool")), "AveragePool": (11, pool("AveragePool")),
    "GlobalAveragePool": (11, unary("GlobalAveragePool")), "Reshape": (11, reshape),
    "Shape+Gather+Reshape": (11, dynamic_reshape), "Transpose": (11, transpose),
    "Flatten": (11, flatten), "Concat": (11, concat), "Slice": (11, slice_op),
    "Gather": (11, gather), "Unsqueeze": (11, unsqueeze_axes([1])),
    "Unsqueeze(negative axis)": (11, unsqueeze_axes([-1])), "Unsqueeze(2 axes)": (11, unsqueeze_axes([0, 5])),
    "Unsqueeze(computed axes)": (13, unsqueeze_computed_axes), "Squeeze": (11, squeeze),
    "Resize(nearest)": (11, resize("nearest")), "Resize(linear)": (11, resize("linear")),
    "MatMul": (11, matmul), "Gemm": (11, gemm), "Add(broadcast)": (11, broadcast("Add")),
    "Mul(broadcast)": (11, broadcast("Mul")), "Div(broadcast)": (11, broadcast("Div")),
    "ReduceMean": (11, reduce("ReduceMean")), "ReduceL2": (11, reduce("ReduceL2")),
    "ReduceMax": (11, reduce("ReduceMax")), "LpNormalization": (11, lp_norm),
    "Erf(GELU)": (11, gelu), "Pow": (11, pow_op), "Clip": (11, clip), "Cast": (11, cast_int),
    "TopK": (11, topk), "Einsum": (12, einsum), "GridSample": (16, grid_sample),
    "LayerNormalization": (17, layer_norm),
}


def file_name(op, opset):
    safe = "".join(c if c.isalnum() else "_" for c in op).strip("_")
    return "%s_opset%d.onnx" % (safe, opset)


# Outputs whose shape ONNX's shape inference cannot work out (computed shapes).
DECLARED_SHAPES = {"Shape+Gather+Reshape": [1, SIZE * SIZE],
                   "Unsqueeze(computed axes)": [1, 1, 1, SIZE, SIZE]}


def save(op, opset, nodes, inits, path):
    outputs = [helper.make_tensor_value_info("y", TensorProto.FLOAT, DECLARED_SHAPES.get(op))]
    if op == "TopK":
        outputs.append(helper.make_tensor_value_info("i", TensorProto.INT64, None))
    graph = helper.make_graph(
        nodes, op, [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, 1, SIZE, SIZE])],
        outputs, inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", opset)],
                              producer_name="air_hloc make_op_models.py")
    model.ir_version = 8
    # The outputs' shapes as ONNX's shape inference gives them (the checker needs one).
    model = onnx.shape_inference.infer_shapes(model, check_type=True, strict_mode=True)
    onnx.checker.check_model(model, full_check=True)
    tmp = path + ".tmp"
    onnx.save(model, tmp)
    os.replace(tmp, path)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", required=True, help="folder for the models and op.cfg")
    parser.add_argument("--opsets", default="11,13,17", help="comma-separated opsets")
    parser.add_argument("--list", action="store_true",
                        help="print 'OPERATOR<TAB>OPSET<TAB>FILE' lines for the models written")
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    for op, (first, build) in OPERATORS.items():
        # Each opset asked for that has the operator, and the operator's first one.
        for opset in sorted({int(o) for o in args.opsets.split(",") if int(o) >= first} | {first}):
            nodes, inits = build(opset)
            save(op, opset, nodes, inits, os.path.join(args.out, file_name(op, opset)))
            if args.list:
                print("%s\t%d\t%s" % (op, opset, file_name(op, opset)))
    # Last, so that the build can take it as the sign that all models are there.
    with open(os.path.join(args.out, "op.cfg"), "w") as f:
        f.write("input_width=%d\ninput_height=%d\ncolor=gray\n" % (SIZE, SIZE))


if __name__ == "__main__":
    main()
