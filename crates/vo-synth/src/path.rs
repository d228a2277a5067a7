//! A car-like drive through a street grid: straights along the streets, quarter-circle turns
//! at intersections, speed between about 3 and 15 m/s (slowing for turns), small pitch and roll.

use vo_io::Se3;
use vo_io::geometry::{Mat3, matrix_from_euler};
use vo_io::rng::SplitMix64;

/// Camera height above the road (KITTI: 1.65 m). World y points down, the road is `y = +H`.
pub const CAMERA_HEIGHT: f64 = 1.65;
/// Frame interval of the synthetic camera (10 Hz, as KITTI).
pub const FRAME_DT: f64 = 0.1;

/// The street grid the drive follows: streets along z at `x = i·pitch`, along x at
/// `z = z0 + j·pitch`; roads are `2·half_width` wide.
#[derive(Clone, Copy, Debug)]
pub struct Grid {
    pub pitch: f64,
    pub z0: f64,
    pub half_width: f64,
}

#[derive(Clone, Copy, Debug)]
struct Piece {
    s0: f64,
    len: f64,
    /// Signed curvature (1/m); positive turns right (towards +x when heading +z).
    kappa: f64,
    x0: f64,
    z0: f64,
    heading0: f64,
    speed: f64,
}

#[derive(Clone, Debug)]
pub struct CarPath {
    pieces: Vec<Piece>,
}

impl CarPath {
    /// Enough road for `min_len` metres.
    pub fn generate(grid: &Grid, rng: &mut SplitMix64, min_len: f64) -> Self {
        let mut pieces: Vec<Piece> = Vec::new();
        let (mut x, mut z, mut h, mut s) = (0.0, 0.0, 0.0f64, 0.0);
        let mut push = |len: f64, kappa: f64, speed: f64, x: &mut f64, z: &mut f64, h: &mut f64, s: &mut f64| {
            pieces.push(Piece {
                s0: *s,
                len,
                kappa,
                x0: *x,
                z0: *z,
                heading0: *h,
                speed,
            });
            let (nx, nz, nh) = advance(*x, *z, *h, kappa, len);
            (*x, *z, *h, *s) = (nx, nz, nh, *s + len);
        };
        let mut to_intersection = grid.z0;
        while s < min_len + 50.0 {
            to_intersection += grid.pitch * rng.range_usize(0, 2) as f64;
            let radius = rng.range(9.0, 13.0);
            let sign = if rng.next_f64() < 0.5 { -1.0 } else { 1.0 };
            push(
                to_intersection - radius,
                0.0,
                rng.range(7.0, 14.5),
                &mut x,
                &mut z,
                &mut h,
                &mut s,
            );
            push(
                std::f64::consts::FRAC_PI_2 * radius,
                sign / radius,
                rng.range(3.0, 5.0),
                &mut x,
                &mut z,
                &mut h,
                &mut s,
            );
            to_intersection = grid.pitch - radius;
        }
        Self { pieces }
    }

    fn piece(&self, s: f64) -> usize {
        match self.pieces.binary_search_by(|p| p.s0.partial_cmp(&s).expect("finite")) {
            Ok(i) => i,
            Err(i) => i.saturating_sub(1),
        }
    }

    /// Position on the ground plane, heading and curvature at arc length `s`.
    pub fn at(&self, s: f64) -> (f64, f64, f64, f64) {
        let p = &self.pieces[self.piece(s)];
        let (x, z, h) = advance(p.x0, p.z0, p.heading0, p.kappa, s - p.s0);
        (x, z, h, p.kappa)
    }

    /// Speed the driver aims for at `s`: the piece's cruise speed, capped so that braking at
    /// 2 m/s² reaches the next turn's speed at its start.
    fn target_speed(&self, s: f64) -> f64 {
        let i = self.piece(s);
        let p = &self.pieces[i];
        let mut v = p.speed;
        if let Some(next) = self.pieces.get(i + 1) {
            let d = (next.s0 - s).max(0.0);
            v = v.min((next.speed * next.speed + 2.0 * 2.0 * d).sqrt());
        }
        v
    }

    pub fn end(&self) -> f64 {
        self.pieces.last().map(|p| p.s0 + p.len).unwrap_or(0.0)
    }
}

fn advance(x: f64, z: f64, h: f64, kappa: f64, u: f64) -> (f64, f64, f64) {
    if kappa == 0.0 {
        (x + u * h.sin(), z + u * h.cos(), h)
    } else {
        let h1 = h + kappa * u;
        (x + (h.cos() - h1.cos()) / kappa, z + (h1.sin() - h.sin()) / kappa, h1)
    }
}

/// Camera-to-world poses at 10 Hz along `path` (world = the street grid frame), `keep_right`
/// metres right of it (0: on it, as the plain drives are).
pub fn drive_poses(path: &CarPath, frames: usize, keep_right: f64, rng: &mut SplitMix64) -> Vec<Se3> {
    let (phase_p, phase_r, phase_h) = (rng.range(0.0, 6.3), rng.range(0.0, 6.3), rng.range(0.0, 6.3));
    let mut poses = Vec::with_capacity(frames);
    let (mut s, mut v) = (0.0f64, rng.range(3.0, 6.0));
    for k in 0..frames {
        let (mut x, mut z, heading, kappa) = path.at(s.min(path.end()));
        if keep_right != 0.0 {
            // The car's right on the ground, heading h being the direction (sin h, cos h).
            (x, z) = (x + keep_right * heading.cos(), z - keep_right * heading.sin());
        }
        let target = path.target_speed(s);
        let accel = ((target - v) / FRAME_DT).clamp(-2.5, 1.5);
        let t = k as f64 * FRAME_DT;
        // Braking pitches the nose down; turning rolls the body outwards; road undulation.
        let pitch = -0.006 * accel + 0.004 * (0.7 * t + phase_p).sin();
        let roll = 0.012 * v * v * kappa + 0.003 * (1.1 * t + phase_r).sin();
        let bump = 0.015 * (0.9 * s + phase_h).sin();
        let r = compose3(
            &matrix_from_euler([0.0, heading, 0.0]),
            &compose3(
                &matrix_from_euler([pitch, 0.0, 0.0]),
                &matrix_from_euler([0.0, 0.0, roll]),
            ),
        );
        poses.push(Se3::new(r, [x, bump, z]));
        v = (v + accel * FRAME_DT).max(0.5);
        s += v * FRAME_DT;
    }
    poses
}

fn compose3(a: &Mat3, b: &Mat3) -> Mat3 {
    Se3::new(*a, [0.0; 3]).compose(&Se3::new(*b, [0.0; 3])).r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drive_looks_like_a_car() {
        let grid = Grid {
            pitch: 60.0,
            z0: 30.0,
            half_width: 7.0,
        };
        let mut rng = SplitMix64::new(5);
        let path = CarPath::generate(&grid, &mut rng, 3000.0);
        let poses = drive_poses(&path, 2000, 0.0, &mut rng);
        let speeds: Vec<f64> = poses
            .windows(2)
            .map(|w| {
                let d: Vec<f64> = (0..3).map(|i| w[1].t[i] - w[0].t[i]).collect();
                (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() / FRAME_DT
            })
            .collect();
        let max = speeds.iter().cloned().fold(0.0, f64::max);
        let min = speeds.iter().cloned().fold(f64::MAX, f64::min);
        assert!(max < 15.5 && max > 10.0 && min < 6.0 && min > 0.3, "{min} {max}");
        // Both turn directions occur and the path stays on streets (x or z on the grid lines).
        let yaws: Vec<f64> = poses
            .windows(2)
            .map(|w| vo_io::geometry::relative_pose(&w[0], &w[1]))
            .map(|r| vo_io::geometry::PoseVector::from_se3(&r).0[1])
            .collect();
        assert!(yaws.iter().any(|y| *y > 0.02) && yaws.iter().any(|y| *y < -0.02));
        for p in poses.iter().step_by(7) {
            let dx = (p.t[0] / grid.pitch - (p.t[0] / grid.pitch).round()).abs() * grid.pitch;
            let zz = p.t[2] - grid.z0;
            let dz = (zz / grid.pitch - (zz / grid.pitch).round()).abs() * grid.pitch;
            assert!(dx.min(dz) < grid.half_width, "off road at {:?}", p.t);
        }
    }
}
