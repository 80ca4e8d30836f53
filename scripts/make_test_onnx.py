#!/usr/bin/env python3
"""Writes tiny ONNX models with fixed weights for air_hloc's tests (no downloaded weights).

Only operators that OpenCV 4.6's ONNX importer handles (Conv, Mul, Relu, AveragePool,
Flatten; the sparse model also Reshape, Transpose, Softmax, MatMul, Add, MaxPool), opset 11.

  dense.onnx   SuperPoint-style local features. Input "image" 1x1xHxW (grey, [0, 1]).
               "scores" 1x65x(H/8)x(W/8): cell logits of a squared difference-of-Gaussians
               response (64 one-hot channels = the cell's pixels in row-major order, then
               a constant dustbin); "descriptors" 1xDx(H/8)x(W/8): zero-mean random
               projections of the 16x16 patch around each cell.
  sparse.onnx  Sparse local features, as XFeat / ALIKED exports give them: one keypoint per
               8x8 cell (N = H/8 * W/8), at the soft-argmax of the cell's squared
               difference-of-Gaussians response (softmax of SPARSE_SOFTMAX_GAIN x the
               response over the cell's 64 pixels, times their coordinates). Outputs
               "keypoints" 1xNx2 (x, y in input pixels, pixel centres at integers),
               "scores" 1xN (the cell's largest response), "descriptors" 1xNx35 (DCT
               terms of the 16x16 patch around the cell, dct_basis()); the same values as
               "keypoints_unbatched" Nx2 and "descriptors_dn" 1xDxN, for the other layouts.
  global.onnx  Global descriptor. Input "image" 1x3xHxW (RGB, normalised): random 8x8
               stride-8 filters, ReLU, 5x5 average pooling, flattened.
Each model's backend configuration goes next to it (dense.cfg, sparse.cfg, global.cfg).
The C++ references in test/onnx_test.cc and test/onnx_sparse_test.cc recompute dense.onnx's
and sparse.onnx's outputs from the constants below, so keep them in step.
"""
import argparse
import os
import sys

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

# Shared with test/support/onnx_reference.h.
DOG_SIGMA_1 = 1.0
DOG_SIGMA_2 = 2.0
DOG_RADIUS = 4  # 9x9 kernel
RESPONSE_GAIN = 400.0  # multiplies the squared response in the cell logits
DUSTBIN_LOGIT = 2.0
DESCRIPTOR_DIM = 32
SPARSE_SOFTMAX_GAIN = 4000.0  # sharp: close to the cell's argmax, but sub-pixel
SPARSE_FREQUENCIES = 6  # sparse descriptors: the 16x16 patch's 6x6 lowest DCT terms but DC
SPARSE_DIM = SPARSE_FREQUENCIES ** 2 - 1
# sparse.cfg's score threshold: about half the cells of the generated scenes' images.
SPARSE_THRESHOLD = 0.002
GLOBAL_CHANNELS = 16


def gaussian(sigma, radius):
    x = np.arange(-radius, radius + 1, dtype=np.float64)
    g = np.exp(-(x ** 2) / (2 * sigma ** 2))
    g /= g.sum()
    return np.outer(g, g)


def dog_kernel():
    return (gaussian(DOG_SIGMA_1, DOG_RADIUS) - gaussian(DOG_SIGMA_2, DOG_RADIUS)).astype(np.float32)


def dct_basis():
    """SPARSE_DIM x 16 x 16: cos(pi (x + 0.5) u / 16) cos(pi (y + 0.5) v / 16) for v, u in
    0..SPARSE_FREQUENCIES-1 (v-major), DC left out, so brightness offsets do not count."""
    t = (np.arange(16) + 0.5) * np.pi / 16
    basis = [np.outer(np.cos(t * v), np.cos(t * u)) for v in range(SPARSE_FREQUENCIES)
             for u in range(SPARSE_FREQUENCIES) if u or v]
    return np.array(basis, np.float32)


def conv(name, inp, out, weight, bias, stride=1, pad=0):
    inits = [numpy_helper.from_array(weight.astype(np.float32), name + "_w"),
             numpy_helper.from_array(bias.astype(np.float32), name + "_b")]
    node = helper.make_node("Conv", [inp, name + "_w", name + "_b"], [out],
                            kernel_shape=list(weight.shape[2:]), strides=[stride, stride],
                            pads=[pad, pad, pad, pad])
    return node, inits


def dog_energy(nodes, inits):
    """image -> "energy", the squared difference-of-Gaussians response (both local models)."""
    node, i = conv("dog", "image", "response", dog_kernel()[None, None], np.zeros(1),
                   pad=DOG_RADIUS)
    nodes += [node, helper.make_node("Mul", ["response", "response"], ["energy"])]
    inits += i


def cell_pixels(channels, gain):
    """Stride-8 Conv weights: channel c < 64 is gain x pixel (c // 8, c % 8) of the 8x8 cell
    (space-to-depth); any further channel is zero."""
    weights = np.zeros((channels, 1, 8, 8), np.float32)
    for c in range(64):
        weights[c, 0, c // 8, c % 8] = gain
    return weights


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
    dog_energy(nodes, inits)
    bias = np.zeros(65, np.float32)
    bias[64] = DUSTBIN_LOGIT
    n, i = conv("cells", "energy", "scores", cell_pixels(65, RESPONSE_GAIN), bias, stride=8)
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


def const(name, array):
    return numpy_helper.from_array(np.asarray(array), name)


def sparse_model(path, width, height):
    """Space-to-depth by a one-hot Conv (Reshape/Transpose of 5-D tensors is riskier in
    OpenCV 4.6), then per cell: Softmax, MatMul by the pixels' (x, y), plus the cell origin."""
    cells_w, cells_h = width // 8, height // 8
    n = cells_w * cells_h
    nodes, inits = [], []
    dog_energy(nodes, inits)
    node, i = conv("cells", "energy", "cell_logits", cell_pixels(64, SPARSE_SOFTMAX_GAIN),
                   np.zeros(64), stride=8)
    nodes.append(node)
    inits += i
    offsets = np.array([[c % 8, c // 8] for c in range(64)], np.float32)
    origins = np.array([[(k % cells_w) * 8, (k // cells_w) * 8] for k in range(n)], np.float32)
    inits += [const("logits_shape", np.array([1, 64, n], np.int64)),
              const("pixel_xy", offsets), const("cell_origin", origins[None]),
              const("scores_shape", np.array([1, n], np.int64)),
              const("desc_shape", np.array([1, SPARSE_DIM, n], np.int64)),
              const("unbatched_shape", np.array([n, 2], np.int64))]
    nodes += [
        helper.make_node("Reshape", ["cell_logits", "logits_shape"], ["logits_dn"]),
        helper.make_node("Transpose", ["logits_dn"], ["logits"], perm=[0, 2, 1]),
        helper.make_node("Softmax", ["logits"], ["weights"], axis=2),
        helper.make_node("MatMul", ["weights", "pixel_xy"], ["in_cell"]),
        helper.make_node("Add", ["in_cell", "cell_origin"], ["keypoints"]),
        helper.make_node("Reshape", ["keypoints", "unbatched_shape"], ["keypoints_unbatched"]),
        helper.make_node("MaxPool", ["energy"], ["cell_max"], kernel_shape=[8, 8], strides=[8, 8]),
        helper.make_node("Reshape", ["cell_max", "scores_shape"], ["scores"]),
    ]
    node, i = conv("desc", "image", "desc_map", dct_basis()[:, None], np.zeros(SPARSE_DIM),
                   stride=8, pad=4)
    nodes.append(node)
    inits += i
    nodes += [helper.make_node("Reshape", ["desc_map", "desc_shape"], ["descriptors_dn"]),
              helper.make_node("Transpose", ["descriptors_dn"], ["descriptors"], perm=[0, 2, 1])]
    def out(name, shape):
        return helper.make_tensor_value_info(name, TensorProto.FLOAT, shape)

    graph = helper.make_graph(
        nodes, "air_hloc_test_sparse", [out("image", [1, 1, height, width])],
        [out("keypoints", [1, n, 2]), out("scores", [1, n]),
         out("descriptors", [1, n, SPARSE_DIM]), out("keypoints_unbatched", [n, 2]),
         out("descriptors_dn", [1, SPARSE_DIM, n])], inits)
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


def write_configs(out, width, height):
    """The backend configuration of each model (docs/onnx.md) as the tests use it."""
    size = "input_width=%d\ninput_height=%d\n" % (width, height)
    configs = {
        "dense.cfg": size + "color=gray\nmax_keypoints=512\nthreshold=0.02\n",
        "sparse.cfg": size + "color=gray\nmax_keypoints=512\nthreshold=%g\n" % SPARSE_THRESHOLD,
        "global.cfg": size + "color=rgb\nmean=0.485,0.456,0.406\nstd=0.229,0.224,0.225\n",
    }
    for name, text in configs.items():
        path = os.path.join(out, name)
        with open(path + ".tmp", "w") as f:
            f.write(text)
        os.replace(path + ".tmp", path)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", required=True,
                        help="folder for dense.onnx, sparse.onnx, global.onnx and their .cfg")
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    args = parser.parse_args()
    if args.width % 40 or args.height % 40:
        sys.exit("make_test_onnx.py: --width and --height must be multiples of 40")
    os.makedirs(args.out, exist_ok=True)
    dense_model(os.path.join(args.out, "dense.onnx"), args.width, args.height)
    sparse_model(os.path.join(args.out, "sparse.onnx"), args.width, args.height)
    global_model(os.path.join(args.out, "global.onnx"), args.width, args.height)
    write_configs(args.out, args.width, args.height)


if __name__ == "__main__":
    main()
