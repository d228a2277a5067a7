//! A pose as the ROS 2 messages carry it: ROS body axes, a quaternion, the twist from the
//! motion since the previous pose.

use super::msgs::*;
use vo_io::Se3;
use vo_io::geometry::{Axes, Quat};

fn vector(t: [f64; 3]) -> Vector3 {
    Vector3 {
        x: t[0],
        y: t[1],
        z: t[2],
    }
}

fn quaternion(p: &Se3) -> Quaternion {
    let q = Quat::from_matrix(&p.r);
    Quaternion {
        x: q.x,
        y: q.y,
        z: q.z,
        w: q.w,
    }
}

/// The rotation vector (axis times angle) of `r`.
fn rotation_vector(p: &Se3) -> [f64; 3] {
    let r = &p.r;
    let angle = p.rotation_angle();
    let v = [r[2][1] - r[1][2], r[0][2] - r[2][0], r[1][0] - r[0][1]];
    let s = angle.sin();
    // Near 0 the skew part is 2 sin(angle) axis ≈ 2 angle axis.
    let k = if s.abs() < 1e-9 { 0.5 } else { angle / (2.0 * s) };
    v.map(|c| c * k)
}

/// The twist of the child frame from `prev` to `now` (camera axes, as the stream is), over
/// `dt_s` seconds, in the child frame's ROS axes; zero without a previous pose or time.
fn twist(prev: Option<(&Se3, f64)>, now: &Se3) -> Twist {
    let Some((prev, dt)) = prev.filter(|(_, dt)| *dt > 0.0) else {
        return Twist::default();
    };
    let rel = Axes::Ros.from_camera(&prev.affine_inverse().compose(now));
    let w = rotation_vector(&rel);
    Twist {
        linear: vector(rel.t.map(|c| c / dt)),
        angular: vector(w.map(|c| c / dt)),
    }
}

/// `nav_msgs/msg/Odometry` of the camera-axes pose `pose` at `stamp_ns`.
pub fn odometry(stamp_ns: u64, pose: &Se3, prev: Option<(&Se3, f64)>, odom: &str, child: &str) -> Odometry {
    let p = Axes::Ros.from_camera(pose);
    Odometry {
        header: Header {
            stamp: Time::from_ns(stamp_ns),
            frame_id: odom.to_owned(),
        },
        child_frame_id: child.to_owned(),
        pose: PoseWithCovariance {
            pose: Pose {
                position: vector(p.t),
                orientation: quaternion(&p),
            },
            covariance: Covariance::UNKNOWN,
        },
        twist: TwistWithCovariance {
            twist: twist(prev, pose),
            covariance: Covariance::UNKNOWN,
        },
    }
}

/// `odom → child` of the same pose, for `/tf`.
pub fn transform(stamp_ns: u64, pose: &Se3, odom: &str, child: &str) -> TransformStamped {
    let p = Axes::Ros.from_camera(pose);
    TransformStamped {
        header: Header {
            stamp: Time::from_ns(stamp_ns),
            frame_id: odom.to_owned(),
        },
        child_frame_id: child.to_owned(),
        transform: Transform {
            translation: vector(p.t),
            rotation: quaternion(&p),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vo_io::geometry::matrix_from_euler;

    #[test]
    fn camera_forward_is_ros_x_and_the_twist_is_the_motion_per_second() {
        // One metre along the camera's z (forward) in 0.1 s, turning 0.05 rad about its y.
        let prev = Se3::IDENTITY;
        let now = Se3::new(matrix_from_euler([0.0, 0.05, 0.0]), [0.0, 0.0, 1.0]);
        let o = odometry(1_500_000_000, &now, Some((&prev, 0.1)), "odom", "camera");
        assert_eq!(
            o.header.stamp,
            Time {
                sec: 1,
                nanosec: 500_000_000
            }
        );
        let p = o.pose.pose.position;
        assert!(
            (p.x - 1.0).abs() < 1e-12 && p.y.abs() < 1e-12 && p.z.abs() < 1e-12,
            "{p:?}"
        );
        let t = o.twist.twist;
        assert!((t.linear.x - 10.0).abs() < 1e-9, "{t:?}");
        // Camera y points down: a turn about it is a turn about ROS -z.
        assert!((t.angular.z + 0.5).abs() < 1e-9, "{t:?}");
        let q = o.pose.pose.orientation;
        assert!(((q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w) - 1.0).abs() < 1e-12);
        assert_eq!(o.pose.covariance.0[0], -1.0);
        let tf = transform(0, &now, "odom", "camera");
        assert_eq!(tf.transform.translation, o.pose.pose.position);
        assert_eq!(odometry(0, &now, None, "o", "c").twist.twist, Twist::default());
    }
}
