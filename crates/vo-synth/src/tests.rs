use super::*;

#[test]
fn deterministic_and_seed_dependent() {
    let cfg = SynthConfig {
        width: 64,
        height: 32,
        frames: 5,
        seed: 3,
    };
    let a = Drive::generate(cfg).unwrap();
    let b = Drive::generate(cfg).unwrap();
    let c = Drive::generate(SynthConfig { seed: 4, ..cfg }).unwrap();
    let (mut ia, mut ib, mut ic) = (vec![0; 64 * 32 * 3], vec![0; 64 * 32 * 3], vec![0; 64 * 32 * 3]);
    a.render_rgb(4, &mut ia);
    b.render_rgb(4, &mut ib);
    c.render_rgb(4, &mut ic);
    assert_eq!(ia, ib);
    assert_ne!(ia, ic);
    assert_eq!(a.poses, b.poses);
    assert_ne!(a.poses[4], c.poses[4]);
    assert!(a.poses[0].max_abs_diff(&Se3::IDENTITY) < 1e-12);
}

#[test]
fn consecutive_frames_differ_and_have_texture() {
    let d = Drive::generate(SynthConfig {
        width: 128,
        height: 64,
        frames: 12,
        seed: 1,
    })
    .unwrap();
    let (mut a, mut b) = (vec![0; 128 * 64 * 3], vec![0; 128 * 64 * 3]);
    d.render_rgb(10, &mut a);
    d.render_rgb(11, &mut b);
    let mad = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (*x as f64 - *y as f64).abs())
        .sum::<f64>()
        / a.len() as f64;
    assert!(mad > 1.0, "frames barely differ: {mad}");
    let mean = a.iter().map(|&v| v as f64).sum::<f64>() / a.len() as f64;
    let var = a.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / a.len() as f64;
    assert!(var.sqrt() > 15.0, "flat image: std {}", var.sqrt());
}

/// A curve through the city: 40 frames of 1 m, turning 1° a frame, `climb` metres of y a frame.
fn curve(climb: f64) -> Vec<Se3> {
    (0..40)
        .map(|k| {
            let yaw = (k as f64).to_radians();
            let r = vo_io::geometry::matrix_from_euler([0.0, yaw, 0.0]);
            Se3::new(r, [(1.0 - yaw.cos()) * 57.3, climb * k as f64, yaw.sin() * 57.3])
        })
        .collect()
}

#[test]
fn a_drive_along_given_poses_renders_them_on_a_clear_road() {
    // 8 m up a hill at the end.
    let path = curve(-0.2);
    let cfg = SynthConfig {
        width: 96,
        height: 32,
        frames: 40,
        seed: 7,
    };
    let d = Drive::along(cfg, &path, Scenery::default()).unwrap();
    assert_eq!(d.len(), 40);
    for (got, want) in d.poses.iter().zip(&path) {
        assert!((got.t[0] - want.t[0]).abs() < 1e-9 && got.t[1] == 0.0 && (got.t[2] - want.t[2]).abs() < 1e-9);
    }
    // Straight ahead, just below the horizon, is open road (no box stands on it).
    let mut rgb = vec![0; 96 * 32 * 3];
    for k in [0, 20, 39] {
        d.render_rgb(k, &mut rgb);
        let o = 3 * (20 * 96 + 48);
        let (r, g, b) = (rgb[o] as i32, rgb[o + 1] as i32, rgb[o + 2] as i32);
        assert!(
            (r - g).abs() < 12 && (g - b).abs() < 16 && r < 170,
            "frame {k}: {r} {g} {b} is not asphalt"
        );
    }
    assert!(Drive::along(SynthConfig { frames: 39, ..cfg }, &path, Scenery::default()).is_err());
}

/// `keep_right` lays the road's centre line that far to the car's left: every camera position
/// is that far from it, on its right (or its left for a negative value); past 4 m, refused.
#[test]
fn keeping_right_puts_the_road_to_the_cars_left() {
    let path = curve(0.0);
    let cfg = SynthConfig {
        width: 64,
        height: 32,
        frames: 40,
        seed: 7,
    };
    for (keep, side) in [(3.0, 1.0), (-2.5, -1.0), (0.0, 0.0)] {
        let scenery = Scenery {
            keep_right: keep,
            ..Scenery::default()
        };
        let d = Drive::along(cfg, &path, scenery).unwrap();
        let road = d.world.corridor().expect("a road along the path");
        for p in &d.world_poses {
            let dist = road.distance(p.t[0], p.t[2]);
            assert!(
                (dist - f64::abs(keep)).abs() < 0.1,
                "keep {keep}: {dist} m from the centre"
            );
            if side != 0.0 {
                assert_eq!(road.side(p.t[0], p.t[2], 10.0), side, "keep {keep}");
            }
        }
    }
    let bad = Scenery {
        keep_right: 4.5,
        ..Scenery::default()
    };
    assert!(Drive::along(cfg, &path, bad).is_err());
}

/// In the grid, `keep_right` moves every camera that far to its right of the plain drive's
/// (the same seed: the same streets, speeds and turns), clear of every box of the city;
/// past 3 m (the parked cars), refused.
#[test]
fn keeping_right_in_the_grid_moves_the_car_to_its_right() {
    let cfg = SynthConfig {
        width: 64,
        height: 32,
        frames: 250,
        seed: 5,
    };
    let plain = Drive::generate(cfg).unwrap();
    let keep = |k: f64| Scenery {
        keep_right: k,
        ..Scenery::default()
    };
    let right = Drive::generate_in(cfg, keep(2.5)).unwrap();
    let mut turned = 0.0f64;
    for (p, q) in plain.world_poses.iter().zip(&right.world_poses) {
        // The camera's x axis on the ground is its right.
        let (rx, rz) = (p.r[0][0], p.r[2][0]);
        let (dx, dz) = (q.t[0] - p.t[0], q.t[2] - p.t[2]);
        assert!((dx * rx + dz * rz - 2.5).abs() < 0.05, "{dx} {dz} against ({rx}, {rz})");
        assert!((dx * rz - dz * rx).abs() < 0.05, "moved along the road: {dx} {dz}");
        assert_eq!(p.r, q.r);
        turned = turned.max(p.r[0][2].abs());
        for b in right.world.boxes() {
            let inside = (0..3).all(|i| q.t[i] > b.min[i] - 0.3 && q.t[i] < b.max[i] + 0.3);
            assert!(!inside, "camera at {:?} in a box {:?}..{:?}", q.t, b.min, b.max);
        }
    }
    assert!(turned > 0.9, "the drive never turned: {turned}");
    assert!(Drive::generate_in(cfg, keep(3.5)).is_err());
    assert!(Drive::generate_in(cfg, keep(f64::NAN)).is_err());
}

/// An open side keeps nothing standing within its metres beyond the sidewalk, and the
/// other side as it was.
#[test]
fn an_open_side_is_cleared_and_the_other_kept() {
    let path: Vec<Se3> = (0..60)
        .map(|k| Se3::new(Se3::IDENTITY.r, [0.0, 0.0, k as f64]))
        .collect();
    let cfg = SynthConfig {
        width: 32,
        height: 16,
        frames: 60,
        seed: 5,
    };
    // With trees: they are cleared as the rest, and a canopy never outlives its trunk.
    let walled = Drive::along(
        cfg,
        &path,
        Scenery {
            trees: true,
            ..Scenery::default()
        },
    )
    .unwrap();
    let open = Scenery {
        open: OpenSides { left: 25.0, right: 0.0 },
        trees: true,
        ..Scenery::default()
    };
    let d = Drive::along(cfg, &path, open).unwrap();
    let boxes: Vec<_> = d.world.boxes().collect();
    assert!(
        boxes
            .windows(2)
            .all(|w| w[1].kind != world::Kind::Foliage || w[0].kind == world::Kind::Trunk)
    );
    assert!(
        boxes.iter().any(|b| b.kind == world::Kind::Foliage),
        "trees are left on the right"
    );
    let kerb = d.world.grid.half_width + world::SIDEWALK;
    // Heading +z, the left is -x: boxes along the path's length, by side and distance.
    let near = |b: &world::Block, side: f64| {
        let x = if side < 0.0 { -b.max[0] } else { b.min[0] };
        b.max[2] > 0.0 && b.min[2] < 59.0 && (0.0..kerb + 25.0).contains(&x)
    };
    let count = |d: &Drive, side| d.world.boxes().filter(|b| near(b, side)).count();
    assert_eq!(count(&d, -1.0), 0, "the open left side");
    assert!(count(&walled, -1.0) > 0, "seed 5 has boxes there when walled");
    assert_eq!(count(&d, 1.0), count(&walled, 1.0), "the right side unchanged");
    let bad = Scenery {
        open: OpenSides { left: -1.0, right: 0.0 },
        ..Scenery::default()
    };
    assert!(Drive::along(cfg, &path, bad).is_err());
}
