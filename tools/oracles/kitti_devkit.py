#!/usr/bin/env python3
"""Test oracle: a port of the KITTI odometry devkit's evaluate_odometry.cpp (and the parts of
its matrix.cpp it uses), written to do the same arithmetic operation by operation: the devkit
keeps poses and matrices in double, but distances, errors, speeds and their sums in float, and
calls the C library's float acosf/sqrtf. Here every float of the devkit is a numpy float32, every
double a Python float, and acosf comes from the same libm through ctypes. Shares no code with
vo-eval.

  kitti_devkit.py GT.txt EST.txt
      Prints JSON: the segments (first, r_err, t_err, len, speed as float32 bit patterns and
      values) and the sequence's stats as the devkit's getStats computes them (t_err in m/m,
      r_err in rad/m), also as stats.txt would print them ("%f %f").
"""
import ctypes
import json
import math
import sys

import numpy as np

f32 = np.float32
LIBM = ctypes.CDLL("libm.so.6")
LIBM.acosf.restype = ctypes.c_float
LIBM.acosf.argtypes = [ctypes.c_float]
LIBM.sqrtf.restype = ctypes.c_float
LIBM.sqrtf.argtypes = [ctypes.c_float]

LENGTHS = [f32(v) for v in (100, 200, 300, 400, 500, 600, 700, 800)]


def load_poses(path):
    """loadPoses: 12 doubles a row into a 4x4 identity (rows of fewer numbers are skipped)."""
    poses = []
    with open(path) as f:
        for line in f:
            v = line.split()
            if len(v) < 12:
                continue
            p = [[0.0] * 4 for _ in range(4)]
            for i in range(3):
                for j in range(4):
                    p[i][j] = float(v[4 * i + j])
            p[3][3] = 1.0
            poses.append(p)
    return poses


def matmul(a, b):
    """Matrix::operator*: C starts at zero, C[i][j] += A[i][k]*B[k][j] for k in order."""
    c = [[0.0] * 4 for _ in range(4)]
    for i in range(4):
        for j in range(4):
            for k in range(4):
                c[i][j] += a[i][k] * b[k][j]
    return c


def inv(m):
    """Matrix::inv: Gauss-Jordan elimination with full pivoting on a copy, B = eye (solve)."""
    n = 4
    a = [row[:] for row in m]
    b = [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]
    indxc, indxr, ipiv = [0] * n, [0] * n, [0] * n
    for i in range(n):
        big = 0.0
        irow = icol = 0
        for j in range(n):
            if ipiv[j] != 1:
                for k in range(n):
                    if ipiv[k] == 0 and abs(a[j][k]) >= big:
                        big = abs(a[j][k])
                        irow, icol = j, k
        ipiv[icol] += 1
        if irow != icol:
            a[irow], a[icol] = a[icol], a[irow]
            b[irow], b[icol] = b[icol], b[irow]
        indxr[i], indxc[i] = irow, icol
        if abs(a[icol][icol]) < 1e-20:
            raise ValueError("singular pose")
        pivinv = 1.0 / a[icol][icol]
        a[icol][icol] = 1.0
        a[icol] = [x * pivinv for x in a[icol]]
        b[icol] = [x * pivinv for x in b[icol]]
        for ll in range(n):
            if ll != icol:
                dum = a[ll][icol]
                a[ll][icol] = 0.0
                a[ll] = [a[ll][l] - a[icol][l] * dum for l in range(n)]
                b[ll] = [b[ll][l] - b[icol][l] * dum for l in range(n)]
    # The column unscrambling touches only A; the inverse is B.
    return b


def trajectory_distances(poses):
    dist = [f32(0.0)]
    for i in range(1, len(poses)):
        p1, p2 = poses[i - 1], poses[i]
        dx = f32(p1[0][3] - p2[0][3])
        dy = f32(p1[1][3] - p2[1][3])
        dz = f32(p1[2][3] - p2[2][3])
        dist.append(f32(dist[i - 1] + f32(LIBM.sqrtf(dx * dx + dy * dy + dz * dz))))
    return dist


def last_frame(dist, first, length):
    target = f32(dist[first] + length)
    for i in range(first, len(dist)):
        if dist[i] > target:
            return i
    return -1


def rotation_error(pe):
    a, b, c = f32(pe[0][0]), f32(pe[1][1]), f32(pe[2][2])
    # float + float + float, then "- 1.0" and "0.5 *" in double, stored in a float
    d = f32(0.5 * (float(a + b + c) - 1.0))
    return f32(LIBM.acosf(max(min(d, f32(1.0)), f32(-1.0))))


def translation_error(pe):
    dx, dy, dz = f32(pe[0][3]), f32(pe[1][3]), f32(pe[2][3])
    return f32(LIBM.sqrtf(dx * dx + dy * dy + dz * dz))


def sequence_errors(gt, est):
    dist = trajectory_distances(gt)
    err = []
    for first in range(0, len(gt), 10):
        for length in LENGTHS:
            last = last_frame(dist, first, length)
            if last == -1:
                continue
            d_gt = matmul(inv(gt[first]), gt[last])
            d_est = matmul(inv(est[first]), est[last])
            pe = matmul(inv(d_est), d_gt)
            r = rotation_error(pe)
            t = translation_error(pe)
            frames = f32(last - first + 1)
            speed = f32(float(length) / (0.1 * float(frames)))
            err.append((first, f32(r / length), f32(t / length), length, speed))
    return err


def bits(x):
    return int(np.array(x, dtype=np.float32).view(np.uint32))


def main():
    gt, est = load_poses(sys.argv[1]), load_poses(sys.argv[2])
    if len(gt) != len(est):
        sys.exit(f"{len(gt)} ground-truth poses for {len(est)} estimates")
    err = sequence_errors(gt, est)
    t_sum, r_sum = f32(0.0), f32(0.0)
    for e in err:
        t_sum = f32(t_sum + e[2])
        r_sum = f32(r_sum + e[1])
    num = f32(len(err))
    t_err, r_err = f32(t_sum / num), f32(r_sum / num)
    out = {
        "segments": [
            {"first": e[0], "r_err": bits(e[1]), "t_err": bits(e[2]), "len": float(e[3]), "speed": bits(e[4])}
            for e in err
        ],
        "t_err": float(t_err),
        "r_err": float(r_err),
        "t_err_bits": bits(t_err),
        "r_err_bits": bits(r_err),
        "stats_txt": "%f %f" % (float(t_err), float(r_err)),
    }
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main()
