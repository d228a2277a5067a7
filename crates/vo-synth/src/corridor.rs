//! The road a given trajectory drives on: the city is laid around the path (no box within
//! the road and its sidewalks), and the ground under it is asphalt with a kerb.

use std::collections::HashMap;

/// Cell size of the spatial hash, metres.
const CELL: f64 = 8.0;

/// The path on the ground plane as points at most 0.5 m apart, hashed by cell.
pub struct Corridor {
    pub half_width: f64,
    pts: Vec<[f64; 2]>,
    cells: HashMap<(i64, i64), Vec<u32>>,
}

fn key(x: f64, z: f64) -> (i64, i64) {
    ((x / CELL).floor() as i64, (z / CELL).floor() as i64)
}

impl Corridor {
    /// The corridor of half width `half_width` along the ground-plane points `path` (x, z).
    pub fn new(path: &[[f64; 2]], half_width: f64) -> Self {
        let mut pts: Vec<[f64; 2]> = Vec::new();
        for w in path.windows(2) {
            let (a, b) = (w[0], w[1]);
            let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
            let n = (len / 0.5).ceil().max(1.0) as usize;
            pts.extend((0..n).map(|i| {
                let f = i as f64 / n as f64;
                [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]
            }));
        }
        pts.extend(path.last());
        let mut cells: HashMap<(i64, i64), Vec<u32>> = HashMap::new();
        for (i, p) in pts.iter().enumerate() {
            cells.entry(key(p[0], p[1])).or_default().push(i as u32);
        }
        Self { half_width, pts, cells }
    }

    /// Distance from (x, z) to the path, or `f64::INFINITY` beyond one cell from it.
    pub fn distance(&self, x: f64, z: f64) -> f64 {
        self.nearest(x, z, 1, f64::INFINITY)
            .map_or(f64::INFINITY, |(d2, _)| d2.sqrt())
    }

    /// The path point nearest (x, z) among the cells within `r` of its own, closer than
    /// `sqrt(within2)`: its squared distance and index.
    fn nearest(&self, x: f64, z: f64, r: i64, within2: f64) -> Option<(f64, usize)> {
        let (cx, cz) = key(x, z);
        let mut best: Option<(f64, usize)> = None;
        for i in cx - r..=cx + r {
            for j in cz - r..=cz + r {
                for &k in self.cells.get(&(i, j)).into_iter().flatten() {
                    let p = self.pts[k as usize];
                    let d = (p[0] - x).powi(2) + (p[1] - z).powi(2);
                    if d < best.map_or(within2, |b| b.0) {
                        best = Some((d, k as usize));
                    }
                }
            }
        }
        best
    }

    /// Which side of the path (x, z) lies on, by its nearest path point: +1 on the right
    /// (towards +x when heading +z), -1 on the left, 0 when no path point is within `reach`.
    pub fn side(&self, x: f64, z: f64, reach: f64) -> f64 {
        let r = (reach / CELL).ceil() as i64 + 1;
        let Some((_, k)) = self.nearest(x, z, r, reach * reach).filter(|_| self.pts.len() >= 2) else {
            return 0.0;
        };
        let k = k.min(self.pts.len() - 2);
        let (a, b) = (self.pts[k], self.pts[k + 1]);
        let (dx, dz) = (b[0] - a[0], b[1] - a[1]);
        let cross = dz * (x - a[0]) - dx * (z - a[1]);
        if cross >= 0.0 { 1.0 } else { -1.0 }
    }

    /// Whether the ground rectangle [x0, x1] x [z0, z1] comes within `clear` of the path.
    pub fn near(&self, (x0, x1): (f64, f64), (z0, z1): (f64, f64), clear: f64) -> bool {
        let (lo, hi) = (key(x0 - clear, z0 - clear), key(x1 + clear, z1 + clear));
        (lo.0..=hi.0).any(|i| {
            (lo.1..=hi.1).any(|j| {
                self.cells.get(&(i, j)).into_iter().flatten().any(|&k| {
                    let p = self.pts[k as usize];
                    let dx = (x0 - p[0]).max(p[0] - x1).max(0.0);
                    let dz = (z0 - p[1]).max(p[1] - z1).max(0.0);
                    dx * dx + dz * dz < clear * clear
                })
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances_to_a_bent_path() {
        let c = Corridor::new(&[[0.0, 0.0], [0.0, 20.0], [20.0, 20.0]], 7.0);
        assert!(c.distance(0.0, 10.0) < 1e-9);
        assert!((c.distance(3.0, 10.0) - 3.0).abs() < 1e-9);
        assert!((c.distance(10.0, 16.0) - 4.0).abs() < 1e-9);
        assert!(c.distance(100.0, 100.0).is_infinite());
        assert!(c.near((2.0, 5.0), (5.0, 6.0), 3.0) && !c.near((12.0, 15.0), (5.0, 6.0), 3.0));
    }

    #[test]
    fn sides_of_a_bent_path() {
        // North along z, then east along x: right is +x on the first leg, -z on the second.
        let c = Corridor::new(&[[0.0, 0.0], [0.0, 20.0], [20.0, 20.0]], 7.0);
        assert_eq!(c.side(3.0, 10.0, 5.0), 1.0);
        assert_eq!(c.side(-3.0, 10.0, 5.0), -1.0);
        assert_eq!(c.side(-25.0, 10.0, 30.0), -1.0);
        assert_eq!(c.side(12.0, 17.0, 5.0), 1.0);
        assert_eq!(c.side(12.0, 23.0, 5.0), -1.0);
        assert_eq!(c.side(100.0, 100.0, 30.0), 0.0);
    }
}
