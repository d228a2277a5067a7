//! The boxes of one block of the city: buildings on lots, parked cars, poles.

use super::noise::hash2;
use super::path::{CAMERA_HEIGHT, Grid};
use super::world::{Block, Kind, SIDEWALK};
use vo_io::rng::SplitMix64;

/// The boxes of block (i, j): buildings on lots, parked cars along the kerbs, poles, all
/// drawn from one seeded generator in this order (the drives rendered so far depend on it).
pub(super) fn make_block(seed: u64, g: &Grid, i: i64, j: i64, with_trees: bool) -> Vec<Block> {
    let mut rng = SplitMix64::new(hash2(seed, i, j));
    let p = g.pitch;
    let at = BlockAt {
        bx: i as f64 * p,
        bz: g.z0 + j as f64 * p,
        m: g.half_width + SIDEWALK,
        p,
        half_width: g.half_width,
    };
    let mut out = Vec::new();
    let park = rng.next_f64() < 0.15;
    if !park {
        buildings(&mut rng, &at, &mut out);
    }
    // Parked cars on the kerb strips of the two streets that bound this block on its low sides
    // (x = bx along z, z = bz along x), clear of the intersections.
    parked_cars(&mut rng, &at, &mut out, true);
    parked_cars(&mut rng, &at, &mut out, false);
    poles(&mut rng, &at, &mut out);
    if with_trees {
        // A generator of their own: the boxes above are those of a city without trees.
        let mut rng = SplitMix64::new(hash2(seed ^ 0x7433_5EED, i, j));
        super::trees::trees(&mut rng, &at, park, &mut out);
    }
    out
}

/// Where a block lies: its low corner, the kerb margin, the street pitch and half width.
#[derive(Clone, Copy)]
pub(super) struct BlockAt {
    pub bx: f64,
    pub bz: f64,
    pub m: f64,
    pub p: f64,
    pub half_width: f64,
}

/// Buildings on 2 x 2 or 3 x 3 lots, a few left empty.
fn buildings(rng: &mut SplitMix64, at: &BlockAt, out: &mut Vec<Block>) {
    let BlockAt { bx, bz, m, p, .. } = *at;
    let ground = CAMERA_HEIGHT;
    let lots = rng.range_usize(2, 3);
    let inner = p - 2.0 * m;
    let lot = inner / lots as f64;
    for a in 0..lots {
        for c in 0..lots {
            if rng.next_f64() < 0.12 {
                continue;
            }
            let x0 = bx + m + a as f64 * lot + rng.range(0.0, 2.5);
            let x1 = bx + m + (a + 1) as f64 * lot - rng.range(0.0, 2.5);
            let z0 = bz + m + c as f64 * lot + rng.range(0.0, 2.5);
            let z1 = bz + m + (c + 1) as f64 * lot - rng.range(0.0, 2.5);
            let h = rng.range(5.0, 28.0);
            let hue = rng.next_f64() as f32;
            let colour = [
                0.45 + 0.35 * hue,
                0.38 + 0.25 * (1.0 - hue),
                0.30 + 0.25 * rng.next_f64() as f32,
            ];
            out.push(Block {
                min: [x0, ground - h, z0],
                max: [x1, ground, z1],
                colour,
                kind: Kind::Building {
                    floor: rng.range(2.8, 3.6),
                    bay: rng.range(2.0, 3.4),
                    glass: [0.2, 0.25 + 0.1 * hue, 0.32],
                },
                tex_seed: rng.next_u64(),
            });
        }
    }
}

/// Cars parked along one kerb strip (along z at x = bx, or along x at z = bz).
fn parked_cars(rng: &mut SplitMix64, at: &BlockAt, out: &mut Vec<Block>, along_z: bool) {
    let BlockAt {
        bx,
        bz,
        m,
        p,
        half_width,
    } = *at;
    let ground = CAMERA_HEIGHT;
    let mut s = m + rng.range(1.0, 6.0);
    while s < p - m - 4.5 {
        if rng.next_f64() < 0.45 {
            let off = half_width - rng.range(1.05, 1.25);
            let (lat0, lat1) = (off - 0.9, off + 0.9);
            let colour = car_colour(rng);
            let (min, max) = if along_z {
                ([bx + lat0, ground - 1.45, bz + s], [bx + lat1, ground, bz + s + 4.3])
            } else {
                ([bx + s, ground - 1.45, bz + lat0], [bx + s + 4.3, ground, bz + lat1])
            };
            out.push(Block {
                min,
                max,
                colour,
                kind: Kind::Car,
                tex_seed: rng.next_u64(),
            });
        }
        s += rng.range(5.5, 9.0);
    }
}

/// Poles on the sidewalk every ~18 m.
fn poles(rng: &mut SplitMix64, at: &BlockAt, out: &mut Vec<Block>) {
    let BlockAt {
        bx,
        bz,
        m,
        p,
        half_width,
    } = *at;
    let ground = CAMERA_HEIGHT;
    let mut s = m + rng.range(0.0, 8.0);
    while s < p - m {
        let lat = half_width + 0.6;
        for (min, max) in [
            (
                [bx + lat, ground - 4.5, bz + s],
                [bx + lat + 0.25, ground, bz + s + 0.25],
            ),
            (
                [bx + s, ground - 4.5, bz + lat],
                [bx + s + 0.25, ground, bz + lat + 0.25],
            ),
        ] {
            out.push(Block {
                min,
                max,
                colour: [0.3, 0.3, 0.32],
                kind: Kind::Pole,
                tex_seed: rng.next_u64(),
            });
        }
        s += rng.range(14.0, 22.0);
    }
}

fn car_colour(rng: &mut SplitMix64) -> [f32; 3] {
    const PALETTE: [[f32; 3]; 6] = [
        [0.75, 0.1, 0.1],
        [0.9, 0.9, 0.9],
        [0.1, 0.1, 0.12],
        [0.2, 0.3, 0.6],
        [0.6, 0.6, 0.62],
        [0.85, 0.7, 0.2],
    ];
    PALETTE[rng.range_usize(0, PALETTE.len() - 1)]
}
