//! Street trees, and trees in the parks: a trunk and a leafy canopy box each. Real streets
//! are lined with foliage — fine, high-contrast texture that moves with depth — where the
//! plain city has smooth walls; opt in with [`crate::Scenery::trees`].

use super::blocks::BlockAt;
use super::path::CAMERA_HEIGHT;
use super::world::{Block, Kind, SIDEWALK};
use vo_io::rng::SplitMix64;

/// Trees along the four kerbs of a block (on the outer edge of its sidewalks), and scattered
/// over it when it is a park. Every box stays inside the block's cell.
pub(super) fn trees(rng: &mut SplitMix64, at: &BlockAt, park: bool, out: &mut Vec<Block>) {
    let BlockAt {
        bx,
        bz,
        m,
        p,
        half_width,
    } = *at;
    let lat = half_width + SIDEWALK - 0.6;
    for side in 0..4 {
        if rng.next_f64() > 0.6 {
            continue;
        }
        let mut s = m + rng.range(1.0, 5.0);
        while s < p - m - 1.0 {
            if rng.next_f64() < 0.85 {
                let (x, z) = match side {
                    0 => (bx + lat, bz + s),
                    1 => (bx + p - lat, bz + s),
                    2 => (bx + s, bz + lat),
                    _ => (bx + s, bz + p - lat),
                };
                tree(rng, x, z, out);
            }
            s += rng.range(6.0, 10.0);
        }
    }
    if park {
        for _ in 0..rng.range_usize(6, 16) {
            let (x, z) = (
                bx + rng.range(m + 3.0, p - m - 3.0),
                bz + rng.range(m + 3.0, p - m - 3.0),
            );
            tree(rng, x, z, out);
        }
    }
}

/// A trunk at (x, z), then its canopy (the order [`crate::world::World::lay_road`] relies on).
fn tree(rng: &mut SplitMix64, x: f64, z: f64, out: &mut Vec<Block>) {
    let ground = CAMERA_HEIGHT;
    let (crown, r) = (rng.range(2.2, 3.4), rng.range(1.4, 2.5));
    let top = crown + rng.range(2.5, 5.5);
    let t = rng.range(0.12, 0.2);
    out.push(Block {
        min: [x - t, ground - crown - 0.3, z - t],
        max: [x + t, ground, z + t],
        colour: [0.28, 0.24, 0.2],
        kind: Kind::Trunk,
        tex_seed: rng.next_u64(),
    });
    let g = rng.next_f64() as f32;
    out.push(Block {
        min: [x - r, ground - top, z - r * rng.range(0.8, 1.2)],
        max: [x + r, ground - crown, z + r * rng.range(0.8, 1.2)],
        colour: [0.16 + 0.14 * g, 0.28 + 0.16 * g, 0.08 + 0.08 * (1.0 - g)],
        kind: Kind::Foliage,
        tex_seed: rng.next_u64(),
    });
}

#[cfg(test)]
mod tests {
    use crate::path::Grid;
    use crate::world::{Kind, World};
    use vo_io::rng::SplitMix64;

    fn world(trees: bool) -> World {
        let grid = Grid {
            pitch: 60.0,
            z0: 30.0,
            half_width: 7.0,
        };
        let scenery = crate::Scenery {
            trees,
            ..crate::Scenery::default()
        };
        World::new(9, grid, (-50.0, 50.0, 0.0, 120.0), &scenery, &mut SplitMix64::new(9))
    }

    /// Trees add trunks and canopies, each canopy right after its trunk and above it, inside
    /// the trunk's cell; the other boxes are the plain city's, unchanged.
    #[test]
    fn trees_come_in_pairs_beside_the_plain_city() {
        let (plain, treed) = (world(false), world(true));
        let others: Vec<_> = treed
            .boxes()
            .filter(|b| !matches!(b.kind, Kind::Trunk | Kind::Foliage))
            .collect();
        let plain: Vec<_> = plain.boxes().collect();
        assert_eq!(others.len(), plain.len());
        assert!(
            others
                .iter()
                .zip(&plain)
                .all(|(a, b)| a.min == b.min && a.max == b.max && a.kind == b.kind)
        );
        let all: Vec<_> = treed.boxes().collect();
        let mut trunks = 0;
        for (i, b) in all.iter().enumerate() {
            match b.kind {
                Kind::Trunk => {
                    let c = all[i + 1];
                    assert_eq!(c.kind, Kind::Foliage, "a canopy after each trunk");
                    let (x, z) = ((b.min[0] + b.max[0]) / 2.0, (b.min[2] + b.max[2]) / 2.0);
                    assert!(
                        c.min[0] < x && x < c.max[0] && c.min[2] < z && z < c.max[2],
                        "the canopy over its trunk"
                    );
                    assert!(c.max[1] <= b.min[1] + 0.31, "the canopy on top of the trunk");
                    trunks += 1;
                }
                Kind::Foliage => assert_eq!(all[i - 1].kind, Kind::Trunk),
                _ => {}
            }
        }
        assert!(trunks > 20, "only {trunks} trees");
    }
}
