//! 2-D convolution as GEMM: `out[cout, pixels] = W[cout, cin·k·k] · col[cin·k·k, pixels]`.
//!
//! The column matrix is built a tile of output pixels at a time so that it stays in L2 while
//! the GEMM consumes it, and bias + activation are applied to each tile right after its GEMM.
//! Many pixels: threads take whole tiles from a shared counter. Few pixels (late layers): one
//! column matrix, threads split the output channels.

use crate::chw::ChwRef;
use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use std::sync::atomic::{AtomicUsize, Ordering};

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Activation {
    None,
    Relu,
    LeakyRelu(f32),
}

impl Activation {
    #[inline]
    pub fn apply(self, v: f32) -> f32 {
        match self {
            Activation::None => v,
            Activation::Relu => v.max(0.0),
            Activation::LeakyRelu(a) => {
                if v >= 0.0 {
                    v
                } else {
                    a * v
                }
            }
        }
    }
}

/// A convolution with its (folded) weights.
#[derive(Clone, Debug)]
pub struct Conv2d {
    pub cin: usize,
    pub cout: usize,
    pub kernel: usize,
    pub stride: usize,
    pub padding: usize,
    /// `cout x (cin · k · k)`, row-major, PyTorch's `[cout, cin, k, k]` flattened.
    pub weight: Vec<f32>,
    pub bias: Vec<f32>,
    pub activation: Activation,
}

/// Per-thread column buffers, reused across layers and frames.
#[derive(Default)]
pub struct ConvScratch {
    cols: Vec<Vec<f32>>,
}

/// Column-tile budget: 1 MiB of f32 per thread keeps the tile in L2 next to faer's packing.
fn tile_floats() -> usize {
    std::env::var("VO_CNN_TILE_FLOATS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1 << 18)
}

/// `v = act(v + b)` over a row, the activation chosen once per row.
pub(crate) fn epilogue(row: &mut [f32], b: f32, act: Activation) {
    match act {
        Activation::None => row.iter_mut().for_each(|v| *v += b),
        Activation::Relu => row.iter_mut().for_each(|v| *v = (*v + b).max(0.0)),
        Activation::LeakyRelu(a) => row.iter_mut().for_each(|v| {
            let x = *v + b;
            *v = if x >= 0.0 { x } else { a * x };
        }),
    }
}

/// `dst[j] = src[2 j]`, written over exact pairs so that the compiler emits shuffles instead
/// of one scalar load per element (stride-2 layers spend most of their im2col time here).
fn every_other(src: &[f32], dst: &mut [f32]) {
    let Some((last, head)) = dst.split_last_mut() else {
        return;
    };
    for (d, pair) in head.iter_mut().zip(src.chunks_exact(2)) {
        *d = pair[0];
    }
    *last = src[2 * head.len()];
}

impl Conv2d {
    pub fn out_hw(&self, h: usize, w: usize) -> (usize, usize) {
        (
            (h + 2 * self.padding - self.kernel) / self.stride + 1,
            (w + 2 * self.padding - self.kernel) / self.stride + 1,
        )
    }

    fn depth(&self) -> usize {
        self.cin * self.kernel * self.kernel
    }

    /// `input`: `cin x h x w`; `out`: `cout x oh x ow`.
    pub fn forward(&self, input: ChwRef<'_>, out: &mut [f32], scratch: &mut ConvScratch, threads: usize) {
        let (h, w) = (input.h(), input.w());
        let (oh, ow) = self.out_hw(h, w);
        let n = oh * ow;
        let kk = self.depth();
        assert_eq!(input.c(), self.cin, "conv input channels");
        assert_eq!(out.len(), self.cout * n, "conv output length");
        let threads = threads.max(1);
        let tile = (tile_floats() / kk).clamp(16, 4096) / 16 * 16;
        if scratch.cols.len() < threads {
            scratch.cols.resize_with(threads, Vec::new);
        }
        let tiles = n.div_ceil(tile);
        if tiles >= 2 * threads || threads == 1 {
            self.forward_tiles(input, out, scratch, threads, tile);
        } else {
            self.forward_rows(input, out, scratch, threads);
        }
    }

    /// Pixel tiles, taken from a shared counter: when another process holds a core (the LSTM
    /// stage in the pipeline), the thread that runs takes more tiles instead of waiting for the
    /// one that does not. Every tile is computed the same way whichever thread takes it, so the
    /// output does not depend on the schedule.
    fn forward_tiles(
        &self,
        input: ChwRef<'_>,
        out: &mut [f32],
        scratch: &mut ConvScratch,
        threads: usize,
        tile: usize,
    ) {
        let (oh, ow) = self.out_hw(input.h(), input.w());
        let (n, kk) = (oh * ow, self.depth());
        let tiles = n.div_ceil(tile);
        let weight = MatRef::from_row_major_slice(&self.weight, self.cout, kk);
        let out = vo_threads::Disjoint::new(out);
        let out = &out;
        let next = AtomicUsize::new(0);
        let next = &next;
        for col in scratch.cols.iter_mut().take(threads) {
            col.resize(kk * tile, 0.0);
        }
        let cols = vo_threads::Disjoint::new(&mut scratch.cols[..threads]);
        vo_threads::run(threads, &|t| {
            // SAFETY: column buffer t is thread t's alone.
            let col = unsafe { cols.item_mut(t) };
            loop {
                let ti = next.fetch_add(1, Ordering::Relaxed);
                if ti >= tiles {
                    break;
                }
                let (p0, p1) = (ti * tile, ((ti + 1) * tile).min(n));
                let tn = p1 - p0;
                self.im2col(input, p0..p1, &mut col[..kk * tn]);
                let rhs = MatRef::from_row_major_slice(&col[..kk * tn], kk, tn);
                let at = out.ptr(p0, (self.cout - 1) * n + tn);
                // SAFETY: columns p0..p1 of the `cout x n` row-major output belong
                // to this tile alone; the view stays inside `out` (checked by `ptr`).
                let dst = unsafe { MatMut::from_raw_parts_mut(at, self.cout, tn, n as isize, 1) };
                matmul(dst, Accum::Replace, weight, rhs, 1.0f32, Par::Seq);
                for co in 0..self.cout {
                    // SAFETY: as above, row co of this tile's columns.
                    let row = unsafe { out.slice_mut(co * n + p0, tn) };
                    epilogue(row, self.bias[co], self.activation);
                }
            }
        });
    }

    /// Few pixels: one column matrix, output channels split across threads.
    fn forward_rows(&self, input: ChwRef<'_>, out: &mut [f32], scratch: &mut ConvScratch, threads: usize) {
        let (oh, ow) = self.out_hw(input.h(), input.w());
        let (n, kk) = (oh * ow, self.depth());
        let col = &mut scratch.cols[0];
        col.resize(kk * n, 0.0);
        self.im2col(input, 0..n, &mut col[..kk * n]);
        let col = &scratch.cols[0][..kk * n];
        let rhs = MatRef::from_row_major_slice(col, kk, n);
        let rows_per = self.cout.div_ceil(threads);
        let out = vo_threads::Disjoint::new(out);
        let out = &out;
        vo_threads::run(threads, &|t| {
            let r0 = (t * rows_per).min(self.cout);
            let rows = rows_per.min(self.cout - r0);
            if rows == 0 {
                return;
            }
            // SAFETY: rows r0..r0 + rows of the output are thread t's alone.
            let chunk = unsafe { out.slice_mut(r0 * n, rows * n) };
            let lhs = MatRef::from_row_major_slice(&self.weight[r0 * kk..(r0 + rows) * kk], rows, kk);
            let dst = MatMut::from_row_major_slice_mut(chunk, rows, n);
            matmul(dst, Accum::Replace, lhs, rhs, 1.0f32, Par::Seq);
            for (r, row) in chunk.chunks_mut(n).enumerate() {
                epilogue(row, self.bias[r0 + r], self.activation);
            }
        });
    }

    /// Columns for output pixels `pixels`: `col[r * pixels.len() + j]`, r = (ci, ky, kx).
    pub fn im2col(&self, input: ChwRef<'_>, pixels: std::ops::Range<usize>, col: &mut [f32]) {
        let (k, tn) = (self.kernel, pixels.len());
        let ow = self.out_hw(input.h(), input.w()).1;
        for ci in 0..self.cin {
            for ky in 0..k {
                for kx in 0..k {
                    let r = (ci * k + ky) * k + kx;
                    self.im2col_row(input, ow, r, pixels.start, &mut col[r * tn..(r + 1) * tn]);
                }
            }
        }
    }

    /// Row `r` = (ci, ky, kx) of the column matrix for output pixels `p0..p0 + dst.len()` of
    /// an output `ow` wide (a consumer that packs rows as they come needs no whole matrix).
    pub fn im2col_row(&self, input: ChwRef<'_>, ow: usize, r: usize, p0: usize, dst: &mut [f32]) {
        let (k, s, pad) = (self.kernel, self.stride, self.padding as isize);
        let (h, w) = (input.h(), input.w());
        let (ci, ky, kx) = (r / (k * k), (r / k) % k, r % k);
        let plane = input.plane(ci);
        let p1 = p0 + dst.len();
        let mut j = 0;
        let mut p = p0;
        while p < p1 {
            let (oy, ox0) = (p / ow, p % ow);
            let run = (ow - ox0).min(p1 - p);
            let iy = (oy * s) as isize + ky as isize - pad;
            let seg = &mut dst[j..j + run];
            if iy < 0 || iy >= h as isize {
                seg.fill(0.0);
            } else {
                let src = &plane[iy as usize * w..(iy as usize + 1) * w];
                // Output columns q whose input column ox·s + kx - pad lies in 0..w.
                let off = kx as isize - pad;
                let ceil_div = |a: isize, b: isize| (a + b - 1).div_euclid(b);
                let (si, x0) = (s as isize, ox0 as isize);
                let qa = (ceil_div(-off, si) - x0).clamp(0, run as isize) as usize;
                let qb = (ceil_div(w as isize - off, si) - x0).clamp(qa as isize, run as isize) as usize;
                seg[..qa].fill(0.0);
                seg[qb..].fill(0.0);
                if qb > qa {
                    let start = (((ox0 + qa) * s) as isize + off) as usize;
                    let len = qb - qa;
                    if s == 1 {
                        seg[qa..qb].copy_from_slice(&src[start..start + len]);
                    } else if s == 2 {
                        every_other(&src[start..start + 2 * len - 1], &mut seg[qa..qb]);
                    } else {
                        for (d, v) in seg[qa..qb].iter_mut().zip(src[start..].iter().step_by(s)) {
                            *d = *v;
                        }
                    }
                }
            }
            j += run;
            p += run;
        }
    }
}

impl Conv2d {
    /// The adjoint of [`Conv2d::im2col`] over all output pixels: scatters `col` (K x N) back
    /// onto the input grid, summing overlaps. Training uses it for the input gradient.
    pub fn col2im(&self, col: &[f32], h: usize, w: usize, grad_input: &mut [f32]) {
        let (oh, ow) = self.out_hw(h, w);
        let n = oh * ow;
        let (k, s, pad) = (self.kernel, self.stride as isize, self.padding as isize);
        grad_input.fill(0.0);
        for ci in 0..self.cin {
            let plane = &mut grad_input[ci * h * w..(ci + 1) * h * w];
            for ky in 0..k {
                for kx in 0..k {
                    let row = &col[((ci * k + ky) * k + kx) * n..((ci * k + ky) * k + kx + 1) * n];
                    for oy in 0..oh {
                        let iy = oy as isize * s + ky as isize - pad;
                        if iy < 0 || iy >= h as isize {
                            continue;
                        }
                        let dst = &mut plane[iy as usize * w..(iy as usize + 1) * w];
                        for ox in 0..ow {
                            let ix = ox as isize * s + kx as isize - pad;
                            if ix >= 0 && ix < w as isize {
                                dst[ix as usize] += row[oy * ow + ox];
                            }
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
pub(crate) mod tests;
