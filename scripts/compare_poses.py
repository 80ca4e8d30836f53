#!/usr/bin/env python3
"""Compares two results files (hloc format: name qw qx qy qz tx ty tz, cam_from_world).

Prints the largest camera-centre and rotation differences over the queries both localised
and the queries only one localised. Exits 1 when a difference exceeds the tolerance or the
localised sets differ. Usage: compare_poses.py [--tol-m M] [--tol-deg D] A B
"""
import argparse
import math
import sys


def read(path):
    poses = {}
    with open(path) as f:
        for line in f:
            fields = line.split()
            if len(fields) != 8:
                continue
            q = [float(v) for v in fields[1:5]]
            t = [float(v) for v in fields[5:8]]
            poses[fields[0]] = (q, t)
    return poses


def rotation(q):
    w, x, y, z = q
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    return [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]


def centre(q, t):  # world position of the camera: -R^T t
    r = rotation(q)
    return [-sum(r[i][j] * t[i] for i in range(3)) for j in range(3)]


def angle_deg(qa, qb):
    na = math.sqrt(sum(v * v for v in qa))
    nb = math.sqrt(sum(v * v for v in qb))
    dot = abs(sum(a * b for a, b in zip(qa, qb))) / (na * nb)
    return math.degrees(2 * math.acos(min(1.0, dot)))


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--tol-m", type=float, default=0.01)
    parser.add_argument("--tol-deg", type=float, default=0.1)
    parser.add_argument("a")
    parser.add_argument("b")
    args = parser.parse_args()
    a, b = read(args.a), read(args.b)
    common = sorted(set(a) & set(b))
    only = sorted(set(a) ^ set(b))
    worst_m = worst_deg = 0.0
    worst_m_name = worst_deg_name = "-"
    over = []
    for name in common:
        ca, cb = centre(*a[name]), centre(*b[name])
        d_m = math.dist(ca, cb)
        d_deg = angle_deg(a[name][0], b[name][0])
        if d_m > worst_m:
            worst_m, worst_m_name = d_m, name
        if d_deg > worst_deg:
            worst_deg, worst_deg_name = d_deg, name
        if d_m > args.tol_m or d_deg > args.tol_deg:
            over.append(f"{name} ({d_m:.4f} m, {d_deg:.4f} deg)")
    print(f"compare_poses: {len(common)} queries in both, {len(only)} localised by one only; "
          f"largest difference {worst_m:.2e} m ({worst_m_name}), "
          f"{worst_deg:.2e} deg ({worst_deg_name}); tolerance {args.tol_m} m, "
          f"{args.tol_deg} deg: {len(over)} over")
    for line in over[:20]:
        print(f"  over: {line}")
    for name in only[:20]:
        print(f"  only in {'A' if name in a else 'B'}: {name}")
    return 0 if not over and not only and common else 1


if __name__ == "__main__":
    sys.exit(main())
