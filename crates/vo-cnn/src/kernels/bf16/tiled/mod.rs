//! The bf16 GEMM the way AMX's tile unit computes it, apart from the unit itself: C in
//! blocks of 32 x 32 (four 16 x 16 f32 tiles), each step adding two tiles of A (16 rows x
//! 16 pairs) times two of B (16 pairs x 16 columns) into them. The unit is a [`TileUnit`]:
//! `TDPBF16PS` on a CPU with AMX (`x86_64/amx`), or its twin in plain Rust
//! (`generic/tmul.rs`), so this blocking, staging and tail handling is tested on every CPU.
//!
//! What a step adds to an output (the Bochs model of `TDPBF16PS`, written by Intel's
//! emulator maintainer): the even and the odd products of its 16 pairs summed apart from
//! zero, each sum rounded; the two joined, rounded; that added to C, rounded. Zero pairs
//! pad k to whole tiles (adding them changes no sum), so an output's sum is
//! `generic/bf16.rs`'s `dot_tiled`, whatever the blocking.

use super::{PackedA16, PairsB};

mod unit;

pub use unit::{Accumulators, T, TileRef, TileUnit};

thread_local! {
    /// B as tiles, kept from call to call (every element is written before it is read).
    static STAGED: std::cell::RefCell<Vec<u32>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// Rows `rows` of `A · B` into `c` (row-major, `rows.len() x n`) with `unit`. All of B is
/// staged first, so each block of A's rows is fetched from memory once and reused, from
/// cache, for every group of 32 columns.
pub fn gemm(unit: &mut impl TileUnit, a: &PackedA16, rows: std::ops::Range<usize>, b: PairsB<'_>, c: &mut [f32]) {
    let (n, chunks) = (b.n(), a.kp.div_ceil(T));
    if chunks == 0 {
        return c.fill(0.0);
    }
    // Group g, chunk q, tile j (columns 32 g + 16 j ..) at ((g chunks + q) 2 + j) T².
    let group = 2 * chunks * T * T;
    STAGED.with_borrow_mut(|staged| {
        staged.resize(n.div_ceil(2 * T) * group, 0);
        for (g, tiles) in staged.chunks_exact_mut(group).enumerate() {
            stage_b(b, 2 * T * g, tiles);
        }
        let mut a_tail = [[0u32; T * T]; 2];
        let mut out: Accumulators = [[0.0; T * T]; 4];
        for r0 in rows.clone().step_by(2 * T) {
            for (g, tiles) in staged.chunks_exact(group).enumerate() {
                unit.zero();
                for q in 0..chunks {
                    let [t0, t1] = &mut a_tail;
                    let at = [tile_a(a, r0, q, t0), tile_a(a, r0 + T, q, t1)];
                    let bt = [0, 1].map(|j| TileRef::new(&tiles[(2 * q + j) * T * T..][..T * T], T));
                    unit.step(at, bt);
                }
                unit.store(&mut out);
                scatter(&out, rows.start..rows.end, r0, 2 * T * g, n, c);
            }
        }
    });
}

/// B's pair rows, columns `c0 .. c0 + 32` (zero past n and past k), as tiles.
fn stage_b(b: PairsB<'_>, c0: usize, staged: &mut [u32]) {
    let (n, kp) = (b.n(), b.kp());
    for (t, tile) in staged.chunks_exact_mut(T * T).enumerate() {
        let (q, j) = (t / 2, t % 2);
        let from = c0 + j * T;
        let w = n.saturating_sub(from).min(T);
        for (r, row) in tile.chunks_exact_mut(T).enumerate() {
            let p = q * T + r;
            copy_padded(row, if p < kp { &b.row(p)[from.min(n)..][..w] } else { &[] });
        }
    }
}

/// A's tile of rows `r0 ..` and pairs of chunk q: read where it lies when whole, else
/// copied into `tail` with zeros past A's rows and pairs.
fn tile_a<'a>(a: &'a PackedA16, r0: usize, q: usize, tail: &'a mut [u32; T * T]) -> TileRef<'a> {
    let k0 = q * T;
    if r0 + T <= a.m && k0 + T <= a.kp {
        return TileRef::new(&a.pairs[r0 * a.kp + k0..], a.kp);
    }
    let w = a.kp.saturating_sub(k0).min(T);
    for (r, row) in tail.chunks_exact_mut(T).enumerate() {
        copy_padded(
            row,
            if r0 + r < a.m {
                &a.pairs[(r0 + r) * a.kp + k0..][..w]
            } else {
                &[]
            },
        );
    }
    TileRef::new(&tail[..], T)
}

/// `src` at the start of a tile row, zeros after it.
fn copy_padded(row: &mut [u32], src: &[u32]) {
    row[..src.len()].copy_from_slice(src);
    row[src.len()..].fill(0);
}

/// The block at rows `r0 ..`, columns `c0 ..` into C, only where C has rows and columns.
fn scatter(out: &Accumulators, rows: std::ops::Range<usize>, r0: usize, c0: usize, n: usize, c: &mut [f32]) {
    for (t, tile) in out.iter().enumerate() {
        let (top, left) = (r0 + (t / 2) * T, c0 + (t % 2) * T);
        let w = n.saturating_sub(left).min(T);
        if w == 0 {
            continue;
        }
        for (r, row) in tile.chunks_exact(T).enumerate().take(rows.end.saturating_sub(top)) {
            let at = (top + r - rows.start) * n + left;
            c[at..at + w].copy_from_slice(&row[..w]);
        }
    }
}

#[cfg(test)]
mod tests;
