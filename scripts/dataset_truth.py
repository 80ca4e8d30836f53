#!/usr/bin/env python3
"""Writes a 7-Scenes-layout dataset's query poses as a results file (hloc's format, `name qw
qx qy qz tx ty tz`, cam_from_world), e.g. for air_hloc_localise --sim-prior-poses.
--shift-half gives every query the pose of the frame half its sequence away (wrapping): a
kidnapped robot whose VIO believes it is elsewhere on the path.
Usage: dataset_truth.py DATASET OUT [--shift-half]"""
import argparse
import glob
import os
import sys

import numpy as np


def quaternion(r):
    """(w, x, y, z) of a rotation matrix, w >= 0 (Shepperd's method)."""
    t = np.trace(r)
    if t > 0:
        s = 2.0 * np.sqrt(1.0 + t)
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        q = [0.0] * 4
        q[0] = (r[k, j] - r[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (r[j, i] + r[i, j]) / s
        q[1 + k] = (r[k, i] + r[i, k]) / s
    q = np.array(q)
    return q if q[0] >= 0 else -q


def main(dataset, out, shift_half):
    lines = []
    for seq in open(os.path.join(dataset, "TestSplit.txt")).read().split():
        folder = os.path.join(dataset, f"seq-{int(seq.replace('sequence', '')):02d}")
        paths = sorted(glob.glob(os.path.join(folder, "*.pose.txt")))
        shift = len(paths) // 2 if shift_half else 0
        for i, path in enumerate(paths):
            world_from_cam = np.loadtxt(paths[(i + shift) % len(paths)])
            cam_from_world = np.linalg.inv(world_from_cam)
            name = os.path.relpath(path, dataset).replace(".pose.txt", ".color.jpg")
            q, t = quaternion(cam_from_world[:3, :3]), cam_from_world[:3, 3]
            lines.append(name + " " + " ".join(f"{v:.12g}" for v in (*q, *t)))
    if not lines:
        sys.exit(f"dataset_truth.py: no query poses under {dataset}")
    tmp = out + ".tmp"
    with open(tmp, "w") as f:
        f.write("\n".join(lines) + "\n")
    os.replace(tmp, out)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("dataset")
    parser.add_argument("out")
    parser.add_argument("--shift-half", action="store_true")
    args = parser.parse_args()
    main(args.dataset, args.out, args.shift_half)
