//! The axes a trajectory is written in. The network, KITTI and our files use camera axes
//! (x right, y down, z forward); ROS (REP 103) uses body axes (x forward, y left, z up).
//! Converting is a signed permutation of rows and columns, so it is exact both ways.

use super::Se3;

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Axes {
    /// x right, y down, z forward (KITTI's camera).
    #[default]
    Camera,
    /// x forward, y left, z up (ROS REP 103), the world being frame 0's body axes.
    Ros,
}

/// Body axis i is camera axis `P[i]` times `S[i]`: forward = z, left = -x, up = -y.
const P: [usize; 3] = [2, 0, 1];
const S: [f64; 3] = [1.0, -1.0, -1.0];

impl Axes {
    /// A camera-axes pose in these axes.
    pub fn from_camera(self, p: &Se3) -> Se3 {
        match self {
            Axes::Camera => *p,
            // `Cᵀ T C` with `C` the body-to-camera rotation; `+ 0.0` keeps zeros unsigned.
            Axes::Ros => Se3 {
                r: std::array::from_fn(|i| std::array::from_fn(|j| S[i] * S[j] * p.r[P[i]][P[j]] + 0.0)),
                t: std::array::from_fn(|i| S[i] * p.t[P[i]] + 0.0),
            },
        }
    }

    /// A pose in these axes back in camera axes.
    pub fn to_camera(self, p: &Se3) -> Se3 {
        match self {
            Axes::Camera => *p,
            Axes::Ros => {
                let mut q = Se3::IDENTITY;
                for i in 0..3 {
                    q.t[P[i]] = S[i] * p.t[i] + 0.0;
                    for j in 0..3 {
                        q.r[P[i]][P[j]] = S[i] * S[j] * p.r[i][j] + 0.0;
                    }
                }
                q
            }
        }
    }
}

impl std::fmt::Display for Axes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Axes::Camera => "camera",
            Axes::Ros => "ros",
        })
    }
}

impl std::str::FromStr for Axes {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "camera" => Ok(Axes::Camera),
            "ros" => Ok(Axes::Ros),
            _ => Err(format!("{s}: camera or ros")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::matrix_from_euler;

    #[test]
    fn forward_and_a_left_turn_read_as_ros_expects() {
        // One metre forward (camera z) while turning left by 0.3 rad: about camera -y.
        let cam = Se3::new(matrix_from_euler([0.0, -0.3, 0.0]), [0.0, 0.0, 1.0]);
        let ros = Axes::Ros.from_camera(&cam);
        assert_eq!(ros.t, [1.0, 0.0, 0.0], "forward is ROS x");
        // A left turn is a positive rotation about ROS z (up).
        let (c, s) = (0.3f64.cos(), 0.3f64.sin());
        let want = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
        let worst = ros
            .r
            .iter()
            .flatten()
            .zip(want.iter().flatten())
            .fold(0.0f64, |w, (a, b)| w.max((a - b).abs()));
        assert!(worst < 1e-15, "{:?}", ros.r);
        // Up (camera -y) is ROS z; the identity stays the identity, without negative zeros.
        assert_eq!(
            Axes::Ros
                .from_camera(&Se3::new(crate::geometry::mat3::IDENTITY, [0.0, -2.0, 0.0]))
                .t,
            [0.0, 0.0, 2.0]
        );
        let id = Axes::Ros.from_camera(&Se3::IDENTITY);
        assert!(id.to_kitti_row().iter().all(|v| v.to_bits() != (-0.0f64).to_bits()));
        assert_eq!(id, Se3::IDENTITY);
    }

    #[test]
    fn round_trip_is_exact() {
        let p = Se3::new(matrix_from_euler([0.1, -0.7, 0.25]), [1.5, -2.25, 3.125]);
        assert_eq!(Axes::Ros.to_camera(&Axes::Ros.from_camera(&p)), p);
        assert_eq!(Axes::Camera.from_camera(&p), p);
        assert_eq!("ros".parse::<Axes>(), Ok(Axes::Ros));
        assert!("enu".parse::<Axes>().is_err());
    }
}
