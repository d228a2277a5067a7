//! AMX's tile unit in plain Rust: four C tiles and `TDPBF16PS` as the Bochs model computes
//! it (`kernels/bf16/tiled`), so the tile blocking is tested on every CPU. (Subnormals
//! are not flushed as the unit flushes them: the tests keep clear of them, as for
//! `VDPBF16PS`.)

use crate::kernels::bf16::tiled::{Accumulators, T, TileRef, TileUnit};
use crate::kernels::bf16::widen;

pub struct TileModel {
    c: Accumulators,
}

impl TileModel {
    pub fn new() -> Self {
        Self { c: [[0.0; T * T]; 4] }
    }
}

impl TileUnit for TileModel {
    fn zero(&mut self) {
        self.c = [[0.0; T * T]; 4];
    }

    fn step(&mut self, a: [TileRef<'_>; 2], b: [TileRef<'_>; 2]) {
        for (t, c) in self.c.iter_mut().enumerate() {
            let (a, b) = (a[t / 2], b[t % 2]);
            for (m, row) in c.chunks_exact_mut(T).enumerate() {
                for (n, out) in row.iter_mut().enumerate() {
                    let (mut even, mut odd) = (0.0f32, 0.0f32);
                    for (k, x) in a.row(m).iter().enumerate() {
                        let y = b.row(k)[n];
                        even += widen(*x as u16) * widen(y as u16);
                        odd += widen((*x >> 16) as u16) * widen((y >> 16) as u16);
                    }
                    *out += even + odd;
                }
            }
        }
    }

    fn store(&mut self, c: &mut Accumulators) {
        *c = self.c;
    }
}
