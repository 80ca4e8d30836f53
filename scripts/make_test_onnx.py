#!/usr/bin/env python3
"""Writes tiny ONNX models with fixed weights for air_hloc's tests (no downloaded weights).

Only operators that OpenCV 4.6's ONNX importer handles (Conv, Mul, Relu, AveragePool,
Flatten), opset 11.

  dense.onnx   SuperPoint-style local features. Input "image" 1x1xHxW (grey, [0, 1]).
               "scores" 1x65x(H/8)x(W/8): cell logits of a squared difference-of-Gaussians
               response (64 one-hot channels = the cell's pixels in row-major order, then
               a constant dustbin); "descriptors" 1xDx(H/8)x(W/8): zero-mean random
               projections of the 16x16 patch around each cell.
  global.onnx  Global descriptor. Input "image" 1x3xHxW (RGB, normalised): random 8x8
               stride-8 filters, ReLU, 5x5 average pooling, flattened.
The C++ reference in test/onnx_test.cc recomputes dense.onnx's response from the
constants printed by --print-constants, so keep the two in step.
"""
import argparse
import os
import sys

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

# Shared with test/onnx_test.cc.
DOG_SIGMA_1 = 1.0
DOG_SIGMA_2 = 2.0
DOG_RADIUS = 4  # 9x9 kernel
RESPONSE_GAIN = 400.0  # multiplies the squared response in the cell logits
DUSTBIN_LOGIT = 2.0
DESCRIPTOR_DIM = 32
GLOBAL_CHANNELS = 16


def gaussian(sigma, radius):
    x = np.arange(-radius, radius + 1, dtype=np.float64)
    g = np.exp(-(x ** 2) / (2 * sigma ** 2))
    g /= g.sum()
    return np.outer(g, g)


def dog_kernel():
    return (gaussian(DOG_SIGMA_1, DOG_RADIUS) - gaussian(DOG_SIGMA_2, DOG_RADIUS)).astype(np.float32)


def conv(name, inp, out, weight, bias, stride=1, pad=0):
    inits = [numpy_helper.from_array(weight.astype(np.float32), name + "_w"),
             numpy_helper.from_array(bias.astype(np.float32), name + "_b")]
    node = helper.make_node("Conv", [inp, name + "_w", name + "_b"], [out],
                            kernel_shape=list(weight.shape[2:]), strides=[stride, stride],
                            pads=[pad, pad, pad, pad])
    return node, inits


def save(graph, path):
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 11)],
                              producer_name="air_hloc make_test_onnx.py")
    model.ir_version = 7
    onnx.checker.check_model(model)
    tmp = path + ".tmp"
    onnx.save(model, tmp)
    os.replace(tmp, path)


def dense_model(path, width, height):
    rng = np.random.default_rng(11)
    nodes, inits = [], []
    n, i = conv("dog", "image", "response", dog_kernel()[None, None], np.zeros(1), pad=DOG_RADIUS)
    nodes.append(n)
    inits += i
    nodes.append(helper.make_node("Mul", ["response", "response"], ["energy"]))
    cells = np.zeros((65, 1, 8, 8), np.float32)
    for c in range(64):
        cells[c, 0, c // 8, c % 8] = RESPONSE_GAIN
    bias = np.zeros(65, np.float32)
    bias[64] = DUSTBIN_LOGIT
    n, i = conv("cells", "energy", "scores", cells, bias, stride=8)
    nodes.append(n)
    inits += i
    proj = rng.standard_normal((DESCRIPTOR_DIM, 1, 16, 16)).astype(np.float32)
    proj -= proj.mean(axis=(2, 3), keepdims=True)  # blind to brightness offsets
    n, i = conv("desc", "image", "descriptors", proj, np.zeros(DESCRIPTOR_DIM), stride=8, pad=4)
    nodes.append(n)
    inits += i
    graph = helper.make_graph(
        nodes, "air_hloc_test_dense",
        [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 1, height, width])],
        [helper.make_tensor_value_info("scores", TensorProto.FLOAT, [1, 65, height // 8, width // 8]),
         helper.make_tensor_value_info("descriptors", TensorProto.FLOAT,
                                       [1, DESCRIPTOR_DIM, height // 8, width // 8])],
        inits)
    save(graph, path)


def global_model(path, width, height):
    rng = np.random.default_rng(12)
    w = rng.standard_normal((GLOBAL_CHANNELS, 3, 8, 8)).astype(np.float32)
    w -= w.mean(axis=(1, 2, 3), keepdims=True)
    nodes, inits = [], []
    n, i = conv("feat", "image", "feat", w, np.zeros(GLOBAL_CHANNELS), stride=8)
    nodes.append(n)
    inits += i
    nodes.append(helper.make_node("Relu", ["feat"], ["relu"]))
    nodes.append(helper.make_node("AveragePool", ["relu"], ["pooled"], kernel_shape=[5, 5],
                                  strides=[5, 5]))
    nodes.append(helper.make_node("Flatten", ["pooled"], ["global"], axis=1))
    dim = GLOBAL_CHANNELS * (height // 8 // 5) * (width // 8 // 5)
    graph = helper.make_graph(
        nodes, "air_hloc_test_global",
        [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, height, width])],
        [helper.make_tensor_value_info("global", TensorProto.FLOAT, [1, dim])], inits)
    save(graph, path)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", required=True, help="folder for dense.onnx and global.onnx")
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    args = parser.parse_args()
    if args.width % 40 or args.height % 40:
        sys.exit("make_test_onnx.py: --width and --height must be multiples of 40")
    os.makedirs(args.out, exist_ok=True)
    dense_model(os.path.join(args.out, "dense.onnx"), args.width, args.height)
    global_model(os.path.join(args.out, "global.onnx"), args.width, args.height)


if __name__ == "__main__":
    main()
