#!/usr/bin/env python3
"""Independent oracle: APE / RPE statistics computed by evo's own Python API, printed as JSON.

usage: evo_metrics.py kitti|tum GT EST DELTA_M
Prints {"ape_se3": stats, "ape_sim3": stats, "ape_none": stats, "rpe_t_1f": stats, "rpe_r_1f": stats,
        "rpe_t_m": stats}, where stats are evo's get_all_statistics() keys.
"""
import copy
import json
import sys

from evo.core import metrics, sync
from evo.tools import file_interface


def load(fmt, gt, est):
    if fmt == "kitti":
        return file_interface.read_kitti_poses_file(gt), file_interface.read_kitti_poses_file(est)
    ref = file_interface.read_tum_trajectory_file(gt)
    e = file_interface.read_tum_trajectory_file(est)
    return sync.associate_trajectories(ref, e, max_diff=0.01)


def ape(ref, est, align, scale):
    est = copy.deepcopy(est)
    if align:
        est.align(ref, correct_scale=scale)
    m = metrics.APE(metrics.PoseRelation.translation_part)
    m.process_data((ref, est))
    return m.get_all_statistics()


def rpe(ref, est, relation, delta, unit):
    m = metrics.RPE(relation, delta=delta, delta_unit=unit, all_pairs=False)
    m.process_data((ref, est))
    return m.get_all_statistics()


def main():
    fmt, gt, est, delta_m = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
    ref, e = load(fmt, gt, est)
    out = {
        "poses": ref.num_poses,
        "ape_none": ape(ref, e, False, False),
        "ape_se3": ape(ref, e, True, False),
        "ape_sim3": ape(ref, e, True, True),
        "rpe_t_1f": rpe(ref, e, metrics.PoseRelation.translation_part, 1, metrics.Unit.frames),
        "rpe_r_1f": rpe(ref, e, metrics.PoseRelation.rotation_angle_deg, 1, metrics.Unit.frames),
        "rpe_t_m": rpe(ref, e, metrics.PoseRelation.translation_part, delta_m, metrics.Unit.meters),
    }
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main()
