"""The mean-motion predictor: the training drives' mean frame-to-frame motion (mean
translation, chordal mean rotation), applied at every step. A baseline that sees no image.

Usage: mean_motion.py --train DIR[,DIR...] --frames N --out FILE.txt   (KITTI rows)
"""

import argparse

import numpy as np


def read(path):
    rows = np.loadtxt(path).reshape(-1, 3, 4)
    out = np.tile(np.eye(4), (len(rows), 1, 1))
    out[:, :3, :] = rows
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--train", required=True)
    ap.add_argument("--frames", type=int, required=True)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    steps = []
    for d in a.train.split(","):
        p = read(f"{d}/poses.txt")
        steps += [np.linalg.inv(p[k]) @ p[k + 1] for k in range(len(p) - 1)]
    steps = np.array(steps)
    u, _, vt = np.linalg.svd(steps[:, :3, :3].mean(axis=0))
    step = np.eye(4)
    step[:3, :3] = u @ np.diag([1, 1, np.linalg.det(u @ vt)]) @ vt
    step[:3, 3] = steps[:, :3, 3].mean(axis=0)
    pose = np.eye(4)
    with open(a.out, "w") as f:
        for _ in range(a.frames):
            f.write(" ".join(f"{v:.9e}" for v in pose[:3, :].reshape(-1)) + "\n")
            pose = pose @ step


if __name__ == "__main__":
    main()
