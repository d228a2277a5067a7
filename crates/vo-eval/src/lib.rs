//! Trajectory evaluation (KITTI odometry metrics, ATE/RPE, plots). Filled by issue #3.
