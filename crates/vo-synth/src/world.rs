//! The procedural city: textured road grid, buildings, parked cars and poles as boxes, sky with
//! clouds. Ray cast per pixel with a 2D walk over the grid's blocks.

use super::blocks::make_block;
use super::corridor::Corridor;
use super::noise::{band, fbm, hash2, interval, value2};
use super::path::{CAMERA_HEIGHT, Grid};
use super::textures::Texture;
use super::{OpenSides, Scenery};
use vo_io::rng::SplitMix64;

const FAR: f64 = 260.0;
pub(super) const SIDEWALK: f64 = 3.0;

#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Kind {
    Building {
        floor: f64,
        bay: f64,
        glass: [f32; 3],
    },
    Car,
    Pole,
    Trunk,
    /// A tree's canopy: always right after its trunk.
    Foliage,
}

#[derive(Clone, Copy, Debug)]
pub(super) struct Block {
    pub(super) min: [f64; 3],
    pub(super) max: [f64; 3],
    pub(super) colour: [f32; 3],
    pub(super) kind: Kind,
    pub(super) tex_seed: u64,
}

/// Everything of a world that depends on the seed.
pub struct World {
    seed: u64,
    pub grid: Grid,
    cell_lo: (i64, i64),
    cell_dims: (usize, usize),
    cells: Vec<Vec<Block>>,
    sun: [f64; 3],
    sky_top: [f32; 3],
    sky_horizon: [f32; 3],
    grass: [f32; 3],
    /// The road of a given trajectory (`Drive::along`), when there is one.
    corridor: Option<Corridor>,
    /// Trees in the city, and finer grass.
    trees: bool,
    /// Every surface its own random texture ([`textures`](crate::textures)).
    textures: bool,
    /// Where the textured ground's 17 m patches start, metres (from the seed).
    patch_offset: f64,
}

pub struct Hit {
    pub t: f64,
    pub rgb: [f32; 3],
}

impl World {
    /// A world whose blocks cover the ground-plane box `[x0, x1] x [z0, z1]` plus a margin.
    pub fn new(seed: u64, grid: Grid, extent: (f64, f64, f64, f64), scenery: &Scenery, rng: &mut SplitMix64) -> Self {
        let p = grid.pitch;
        let (x0, x1, z0, z1) = extent;
        let lo = (
            ((x0 - FAR) / p).floor() as i64,
            ((z0 - grid.z0 - FAR) / p).floor() as i64,
        );
        let hi = (((x1 + FAR) / p).ceil() as i64, ((z1 - grid.z0 + FAR) / p).ceil() as i64);
        let dims = ((hi.0 - lo.0) as usize, (hi.1 - lo.1) as usize);
        let mut cells = Vec::with_capacity(dims.0 * dims.1);
        for j in 0..dims.1 as i64 {
            for i in 0..dims.0 as i64 {
                cells.push(make_block(seed, &grid, lo.0 + i, lo.1 + j, scenery.trees));
            }
        }
        let sun_el = rng.range(0.35, 0.9);
        let sun_az = rng.range(0.0, std::f64::consts::TAU);
        let tint = rng.range(-0.05, 0.05) as f32;
        Self {
            seed,
            grid,
            cell_lo: lo,
            cell_dims: dims,
            cells,
            sun: [sun_el.cos() * sun_az.sin(), -sun_el.sin(), sun_el.cos() * sun_az.cos()],
            sky_top: [0.30 + tint, 0.48, 0.80 - tint],
            sky_horizon: [0.78, 0.84 + tint, 0.92],
            grass: [0.28 + tint, 0.38, 0.18],
            corridor: None,
            trees: scenery.trees,
            textures: scenery.textures,
            patch_offset: (hash2(seed, 0x6D0D, 0) >> 40) as f64 / (1u64 << 24) as f64 * 17.0,
        }
    }

    /// Lays the road of `corridor` through the city: every box on it or its sidewalks goes,
    /// and on each side every box within that side's `open` metres beyond the sidewalk. A
    /// trunk may stand on a sidewalk's outer metre and a canopy reach over it (not over the
    /// road); a canopy goes with its trunk.
    pub fn lay_road(&mut self, corridor: Corridor, open: OpenSides) {
        let kerb = corridor.half_width + SIDEWALK;
        let reach = kerb + open.left.max(open.right) + 40.0;
        let keeps = |b: &Block| {
            let (cx, cz) = ((b.min[0] + b.max[0]) / 2.0, (b.min[2] + b.max[2]) / 2.0);
            // Which side, only where a side is open (it searches far).
            let extra = if open.is_none() {
                0.0
            } else {
                match corridor.side(cx, cz, reach) {
                    s if s > 0.0 => open.right,
                    s if s < 0.0 => open.left,
                    _ => 0.0,
                }
            };
            let clear = match b.kind {
                Kind::Trunk => kerb - 1.0,
                Kind::Foliage => corridor.half_width,
                _ => kerb,
            } + extra;
            !corridor.near((b.min[0], b.max[0]), (b.min[2], b.max[2]), clear)
        };
        for blocks in &mut self.cells {
            let mut trunk_kept = false;
            blocks.retain(|b| {
                let keep = keeps(b) && (b.kind != Kind::Foliage || trunk_kept);
                trunk_kept = b.kind == Kind::Trunk && keep;
                keep
            });
        }
        self.corridor = Some(corridor);
    }

    /// The road laid by [`World::lay_road`], if any.
    #[cfg(test)]
    pub(super) fn corridor(&self) -> Option<&Corridor> {
        self.corridor.as_ref()
    }

    /// Every box of the city.
    #[cfg(test)]
    pub(super) fn boxes(&self) -> impl Iterator<Item = &Block> {
        self.cells.iter().flatten()
    }

    fn cell(&self, i: i64, j: i64) -> Option<&[Block]> {
        let (ci, cj) = (i - self.cell_lo.0, j - self.cell_lo.1);
        if ci < 0 || cj < 0 || ci as usize >= self.cell_dims.0 || cj as usize >= self.cell_dims.1 {
            return None;
        }
        Some(&self.cells[cj as usize * self.cell_dims.0 + ci as usize])
    }

    /// Colour seen along the ray `o + t·d`; `px_angle` is the angle one pixel spans (for
    /// texture filtering).
    pub fn shade(&self, o: [f64; 3], d: [f64; 3], px_angle: f64) -> [f32; 3] {
        let t_ground = if d[1] > 1e-9 {
            (CAMERA_HEIGHT - o[1]) / d[1]
        } else {
            f64::INFINITY
        };
        let t_max = t_ground.min(FAR);
        let hit = self.cast_blocks(o, d, t_max, px_angle).or_else(|| {
            (t_ground <= FAR).then(|| {
                let x = o[0] + t_ground * d[0];
                let z = o[2] + t_ground * d[2];
                let fw = t_ground * px_angle / d[1].max(0.05);
                Hit {
                    t: t_ground,
                    rgb: self.ground(x, z, fw),
                }
            })
        });
        let sky = self.sky(d);
        match hit {
            Some(h) => {
                let fog = (1.0 - (-h.t / 400.0).exp()) as f32;
                mix(h.rgb, self.sky_horizon, fog)
            }
            None if d[1] > 0.0 => self.sky_horizon,
            None => sky,
        }
    }

    fn sky(&self, d: [f64; 3]) -> [f32; 3] {
        let up = (-d[1]).max(0.0);
        let g = (up.sqrt()) as f32;
        let base = mix(self.sky_horizon, self.sky_top, g);
        if up < 1e-3 {
            return base;
        }
        // Clouds on a plane 600 m up: texture at infinity, a pure rotation cue.
        let k = 600.0 / up;
        let c = fbm(self.seed ^ 0xC10D, d[0] * k, d[2] * k, 400.0, 4, 0.0);
        let cover = ((c - 0.5) * 3.0).clamp(0.0, 1.0) * (up as f32 * 4.0).min(1.0);
        mix(base, [0.96, 0.96, 0.97], cover)
    }

    fn ground(&self, x: f64, z: f64, fw: f64) -> [f32; 3] {
        let c = self.plain_ground(x, z, fw);
        if !self.textures {
            return c;
        }
        // A texture per 17 m patch of ground (patched asphalt, worn paving, uneven grass), the
        // patches' edges shifted by the seed: not always under the camera's path (x = 0).
        let patch = |a: f64| ((a + self.patch_offset) / 17.0).floor() as i64;
        let seed = hash2(self.seed ^ 0x6D0D, patch(x), patch(z));
        Texture::draw(seed).shade(c, x, z, fw)
    }

    fn plain_ground(&self, x: f64, z: f64, fw: f64) -> [f32; 3] {
        if let Some(c) = &self.corridor {
            let d = c.distance(x, z);
            if d < c.half_width + SIDEWALK {
                return self.corridor_ground(x, z, d, fw);
            }
        }
        let g = &self.grid;
        let p = g.pitch;
        let lx = x - (x / p).round() * p; // lateral offset from the nearest street along z
        let zz = z - g.z0;
        let lz = zz - (zz / p).round() * p; // from the nearest street along x
        let (ax, az) = (lx.abs(), lz.abs());
        let w = g.half_width;
        let grain = fbm(self.seed ^ 0xA5, x, z, 1.5, 6, fw);
        if ax < w || az < w {
            let asphalt = 0.24 + 0.16 * grain + 0.05 * value2(self.seed ^ 0x77, x * 0.08, z * 0.08);
            let mut c = [asphalt, asphalt, asphalt * 1.03];
            let in_x = ax < w && az >= w; // on a street along z, not in an intersection
            let in_z = az < w && ax >= w;
            let mut paint = 0.0f32;
            if in_x {
                paint += band(z, 0.0, 3.0, 9.0, fw) * interval(ax, 3.4, 3.6, fw);
                paint += interval(ax, w - 0.5, w - 0.35, fw);
            }
            if in_z {
                paint += band(x, 0.0, 3.0, 9.0, fw) * interval(az, 3.4, 3.6, fw);
                paint += interval(az, w - 0.5, w - 0.35, fw);
            }
            // Stop lines at the entries of each intersection.
            if in_x && az < w + 1.2 {
                paint += interval(az, w + 0.4, w + 1.0, fw);
            }
            if in_z && ax < w + 1.2 {
                paint += interval(ax, w + 0.4, w + 1.0, fw);
            }
            let paint = paint.min(1.0) * 0.85;
            c = mix(c, [0.92, 0.92, 0.88], paint);
            return c;
        }
        if ax < w + SIDEWALK || az < w + SIDEWALK {
            let tiles = band(x, 0.0, 0.05, 1.0, fw).max(band(z, 0.0, 0.05, 1.0, fw));
            let v = 0.55 + 0.12 * grain - 0.2 * tiles;
            return [v, v * 0.98, v * 0.94];
        }
        let patch = value2(self.seed ^ 0x5EED, x * 0.05, z * 0.05);
        let soil = [0.42f32, 0.34, 0.24];
        let base = mix(self.grass, soil, (patch - 0.35).clamp(0.0, 0.6));
        let blades = if self.trees {
            0.75 + 0.5 * fbm(self.seed ^ 0x6A55, x, z, 0.25, 3, fw)
        } else {
            1.0
        };
        scale(base, (0.7 + 0.6 * grain) * blades)
    }

    /// The trajectory's road at distance `d` from its centre line: asphalt with edge lines,
    /// then the sidewalk.
    fn corridor_ground(&self, x: f64, z: f64, d: f64, fw: f64) -> [f32; 3] {
        let w = self.corridor.as_ref().map_or(7.0, |c| c.half_width);
        let grain = fbm(self.seed ^ 0xA5, x, z, 1.5, 6, fw);
        if d < w {
            let asphalt = 0.24 + 0.16 * grain + 0.05 * value2(self.seed ^ 0x77, x * 0.08, z * 0.08);
            let paint = interval(d, w - 0.5, w - 0.35, fw) * 0.85;
            return mix([asphalt, asphalt, asphalt * 1.03], [0.92, 0.92, 0.88], paint);
        }
        let tiles = band(x, 0.0, 0.05, 1.0, fw).max(band(z, 0.0, 0.05, 1.0, fw));
        let v = 0.55 + 0.12 * grain - 0.2 * tiles;
        [v, v * 0.98, v * 0.94]
    }

    /// Walks the blocks the ray crosses on the ground plane (Amanatides-Woo) and returns the
    /// nearest box hit before `t_max`.
    fn cast_blocks(&self, o: [f64; 3], d: [f64; 3], t_max: f64, px_angle: f64) -> Option<Hit> {
        let p = self.grid.pitch;
        let (ox, oz) = (o[0] / p, (o[2] - self.grid.z0) / p);
        let (mut i, mut j) = (ox.floor() as i64, oz.floor() as i64);
        let (dx, dz) = (d[0] / p, d[2] / p);
        let step_i: i64 = if dx > 0.0 { 1 } else { -1 };
        let step_j: i64 = if dz > 0.0 { 1 } else { -1 };
        let next = |f: f64, c: i64, dv: f64, s: i64| {
            if dv == 0.0 {
                f64::INFINITY
            } else {
                let edge = if s > 0 { (c + 1) as f64 } else { c as f64 };
                (edge - f) / dv
            }
        };
        let (mut t_i, mut t_j) = (next(ox, i, dx, step_i), next(oz, j, dz, step_j));
        let (dt_i, dt_j) = (
            if dx == 0.0 { f64::INFINITY } else { 1.0 / dx.abs() },
            if dz == 0.0 { f64::INFINITY } else { 1.0 / dz.abs() },
        );
        let inv = [1.0 / d[0], 1.0 / d[1], 1.0 / d[2]];
        let mut t_enter = 0.0;
        while t_enter < t_max {
            let cell = self.cell(i, j)?;
            let mut best: Option<(f64, usize, usize)> = None;
            for (bi, b) in cell.iter().enumerate() {
                if let Some((t, axis)) = slab(o, inv, b)
                    && t < t_max
                    && best.is_none_or(|(bt, _, _)| t < bt)
                {
                    best = Some((t, bi, axis));
                }
            }
            if let Some((t, bi, axis)) = best {
                let pt = [o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]];
                let cos = d[axis].abs().max(0.05);
                let fw = t * px_angle / cos;
                return Some(Hit {
                    t,
                    rgb: self.shade_block(&cell[bi], axis, d, pt, fw),
                });
            }
            if t_i < t_j {
                t_enter = t_i;
                t_i += dt_i;
                i += step_i;
            } else {
                t_enter = t_j;
                t_j += dt_j;
                j += step_j;
            }
        }
        None
    }

    fn shade_block(&self, b: &Block, axis: usize, d: [f64; 3], pt: [f64; 3], fw: f64) -> [f32; 3] {
        let mut n = [0.0; 3];
        n[axis] = -d[axis].signum();
        let lambert = (-(n[0] * self.sun[0] + n[1] * self.sun[1] + n[2] * self.sun[2])).max(0.0) as f32;
        let light = 0.45 + 0.55 * lambert;
        // Face coordinates: u along the face, v height above the road.
        let u = if axis == 0 { pt[2] } else { pt[0] };
        let v = CAMERA_HEIGHT - pt[1];
        let grain = fbm(b.tex_seed, u, v, 2.0, 3, fw);
        let rgb = match b.kind {
            Kind::Building { floor, bay, glass } if axis != 1 => {
                let win = band(u - b.min[0] - b.min[2], 0.25 * bay, 0.75 * bay, bay, fw)
                    * band(v, 0.35 * floor, 0.8 * floor, floor, fw)
                    * if v > 1.0 { 1.0 } else { 0.0 };
                let wall = self.surface(b, u, v, fw, scale(b.colour, 0.8 + 0.4 * grain));
                let lit = value2(b.tex_seed ^ 0xF1, (u / bay).floor() * 3.1, (v / floor).floor() * 1.7);
                mix(wall, scale(glass, 0.6 + 0.5 * lit), win)
            }
            Kind::Car if axis != 1 => {
                let glass = interval(v, 0.95, 1.35, fw);
                let body = self.surface(b, u, v, fw, scale(b.colour, 0.85 + 0.3 * grain));
                mix(body, [0.1, 0.12, 0.15], glass)
            }
            Kind::Foliage => {
                // Leaves: fine blobs of light and shadow, on every face (from below too).
                let (a, c) = match axis {
                    0 => (pt[2], v),
                    2 => (pt[0], v),
                    _ => (pt[0], pt[2]),
                };
                let leaf = fbm(b.tex_seed, a, c, 0.35, 4, fw);
                let lit = ((leaf - 0.35) * 2.5).clamp(0.0, 1.0);
                mix(scale(b.colour, 0.3), scale(b.colour, 1.25), lit)
            }
            _ => self.surface(b, u, v, fw, scale(b.colour, 0.85 + 0.3 * grain)),
        };
        scale(rgb, light)
    }

    /// A face's colour before windows and light: the plain city's grain, or with `textures`
    /// the block's own random texture.
    fn surface(&self, b: &Block, u: f64, v: f64, fw: f64, plain: [f32; 3]) -> [f32; 3] {
        if self.textures {
            Texture::draw(b.tex_seed).shade(b.colour, u, v, fw)
        } else {
            plain
        }
    }
}

/// Ray-box entry distance and the axis of the face hit; `None` when missed or inside.
#[inline]
fn slab(o: [f64; 3], inv: [f64; 3], b: &Block) -> Option<(f64, usize)> {
    let mut t0 = 1e-6;
    let mut t1 = f64::INFINITY;
    let mut axis = 0;
    for a in [0, 2, 1] {
        let (mut n, mut f) = ((b.min[a] - o[a]) * inv[a], (b.max[a] - o[a]) * inv[a]);
        if n > f {
            std::mem::swap(&mut n, &mut f);
        }
        if n > t0 {
            t0 = n;
            axis = a;
        }
        t1 = t1.min(f);
        if t0 > t1 {
            return None;
        }
    }
    Some((t0, axis))
}

#[inline]
fn mix(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

#[inline]
fn scale(a: [f32; 3], s: f32) -> [f32; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}
