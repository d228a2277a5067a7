//! `C = A · B` over packed operands, with the bias and activation of a convolution fused.
//!
//! A (weights, `m x k`) is packed once at load: per block of [`KC`] k's, per panel of [`MR`]
//! rows, the `MR` values of each k side by side. B (`k x n`, the input side) is packed by the
//! layer that produces it (im2col, a Winograd input transform) straight into panels of [`NR`]
//! columns: per KC block, per panel, the `NR` values of each k. Nothing is re-packed per call,
//! and a micro-kernel streams one A panel against up to three B panels, the `MR x 48`
//! accumulators staying in registers over a whole KC block.
//!
//! Every output is the same sequence of operations (its k's in order) whichever thread or
//! tile computed it; the ISAs differ only in whether a multiply and an add are fused.

use super::Isa;

/// Rows of an A panel (output channels per micro-kernel).
pub const MR: usize = 8;
/// Columns of a B panel (output pixels or tiles per vector).
pub const NR: usize = 16;
/// K's per packed block: an A panel (8 KB) and three B panels (48 KB) of a block stay in L1/L2.
pub const KC: usize = 128;

pub use crate::conv::Activation;

/// What is done to each output after the last block: nothing, or `act(v + bias[row])`.
#[derive(Clone, Copy, Debug)]
pub enum Epilogue<'a> {
    None,
    BiasAct(&'a [f32], Activation),
}

/// Blocks of `k`: `(start, len)`.
pub fn k_blocks(k: usize) -> impl Iterator<Item = (usize, usize)> {
    (0..k.div_ceil(KC)).map(move |b| (b * KC, KC.min(k - b * KC)))
}

/// A packed once (see the module doc); rows beyond `m` are zero.
#[derive(Clone, Debug)]
pub struct PackedA {
    pub m: usize,
    pub k: usize,
    data: super::AlignedBuf,
}

impl PackedA {
    /// From a row-major `m x k` matrix.
    pub fn new(a: &[f32], m: usize, k: usize) -> Self {
        assert_eq!(a.len(), m * k, "PackedA: matrix size");
        Self::from_fn(m, k, |r, c| a[r * k + c])
    }

    /// From `value(row, col)`.
    pub fn from_fn(m: usize, k: usize, value: impl Fn(usize, usize) -> f32) -> Self {
        let panels = m.div_ceil(MR);
        let mut data = super::AlignedBuf::zeroed(panels * MR * k);
        vo_core::memory::advise_huge_pages(&mut data);
        for (k0, kc) in k_blocks(k) {
            for p in 0..panels {
                let base = k0 * panels * MR + p * kc * MR;
                for kk in 0..kc {
                    for r in 0..MR {
                        let row = p * MR + r;
                        if row < m {
                            data[base + kk * MR + r] = value(row, k0 + kk);
                        }
                    }
                }
            }
        }
        Self { m, k, data }
    }

    pub fn panels(&self) -> usize {
        self.m.div_ceil(MR)
    }

    /// The panel `p` of the block starting at `k0` (`kc * MR` floats).
    fn panel(&self, k0: usize, kc: usize, p: usize) -> &[f32] {
        let base = k0 * self.panels() * MR + p * kc * MR;
        &self.data[base..base + kc * MR]
    }

    pub fn bytes(&self) -> usize {
        self.data.len() * 4
    }
}

/// Where B's element (row `kk`, column `col`) goes in its packed buffer, for `k` rows and
/// `panels` panels of [`NR`] columns.
#[inline]
pub fn b_index(k: usize, panels: usize, kk: usize, col: usize) -> usize {
    let (b, kin) = (kk / KC, kk % KC);
    let kc = KC.min(k - b * KC);
    b * KC * panels * NR + ((col / NR) * kc + kin) * NR + col % NR
}

/// Floats of a packed B of `k` rows and `n` columns (padded to whole panels).
pub fn b_len(k: usize, n: usize) -> usize {
    k * n.div_ceil(NR) * NR
}

/// Packs a row-major `k x n` matrix (row stride `ld`) into `dst` (tests and small layers).
pub fn pack_b_rows(src: &[f32], k: usize, n: usize, ld: usize, dst: &mut [f32]) {
    let panels = n.div_ceil(NR);
    assert!(dst.len() >= b_len(k, n));
    dst[..b_len(k, n)].fill(0.0);
    for kk in 0..k {
        for col in 0..n {
            dst[b_index(k, panels, kk, col)] = src[kk * ld + col];
        }
    }
}

/// One micro-kernel call: an A panel against `np` (1..=3) B panels over one KC block.
pub(crate) struct Tile<'a> {
    pub kc: usize,
    pub a: &'a [f32],
    /// The A panel the next call reads (fetched meanwhile: the first pass over a block's
    /// panels comes from memory).
    pub a_next: *const f32,
    pub b: [&'a [f32]; 3],
    pub np: usize,
    /// Top-left output; row stride `ldc`.
    pub c: *mut f32,
    pub ldc: usize,
    /// Valid rows (≤ MR) and columns (≤ np · NR) of the output.
    pub rows: usize,
    pub cols: usize,
    pub accumulate: bool,
    /// Bias of the valid rows and the activation, on the last block.
    pub epi: Option<(&'a [f32], Activation)>,
}

/// The part of C a [`gemm`] writes: `n` columns of every row of its panels, at row stride
/// `ldc`, from the first row of its first panel.
pub struct COut<'a> {
    pub data: &'a mut [f32],
    pub n: usize,
    pub ldc: usize,
}

/// `C[rows of panels, 0..n] = A · B`, applying `epi` after the last block; `b` is packed for
/// `c.n` columns. Panics if `c` does not hold the panels' rows.
pub fn gemm(isa: Isa, a: &PackedA, b: &[f32], c: COut<'_>, panels: std::ops::Range<usize>, epi: Epilogue<'_>) {
    let COut { data, n, ldc } = c;
    let rows = (panels.end * MR).min(a.m).saturating_sub(panels.start * MR);
    assert!(
        n <= ldc && (rows == 0 || data.len() >= (rows - 1) * ldc + n),
        "C too short"
    );
    let bp = n.div_ceil(NR);
    assert!(b.len() >= b_len(a.k, n), "packed B too short");
    for (bi, (k0, _)) in k_blocks(a.k).enumerate() {
        // SAFETY: `data` holds every row of the panels (checked), and is ours alone.
        unsafe {
            let out = CPtr {
                c: data.as_mut_ptr(),
                n,
                ldc,
            };
            gemm_block(isa, (a, bi), &b[k0 * bp * NR..], out, panels.clone(), epi)
        };
    }
}

/// [`COut`] as a pointer, for threads that write disjoint parts of one output
/// ([`gemm_block`]'s callers hold it through `vo_threads::Disjoint`).
#[derive(Clone, Copy, Debug)]
pub struct CPtr {
    pub c: *mut f32,
    pub n: usize,
    pub ldc: usize,
}

/// One KC block of [`gemm`]: `b` holds only that block of B (`kc x n`, packed), so a layer
/// can pack B a block at a time and keep it in L2. Block 0 overwrites C, later ones add to it;
/// `epi` is applied after the last.
///
/// # Safety
/// `out.c` must be valid for writes of every row of the panels in `panels` (bounded by
/// `a.m`) and `out.n` columns at stride `out.ldc`, and not written by anyone else meanwhile.
pub unsafe fn gemm_block(
    isa: Isa,
    (a, block): (&PackedA, usize),
    b: &[f32],
    out: CPtr,
    panels: std::ops::Range<usize>,
    epi: Epilogue<'_>,
) {
    let CPtr { c, n, ldc } = out;
    let bp = n.div_ceil(NR);
    let (k0, kc) = k_blocks(a.k).nth(block).expect("block index");
    assert!(b.len() >= kc * bp * NR, "packed B block too short");
    let last = block + 1 == a.k.div_ceil(KC);
    // B panels outer: three of them (the tile's columns) stay in L1 while every A panel of
    // the block streams past them from L2.
    let mut j = 0;
    while j < bp {
        let np = 3.min(bp - j);
        let panel = |q: usize| {
            let q = (j + q).min(bp - 1);
            &b[q * kc * NR..(q + 1) * kc * NR]
        };
        for p in panels.clone() {
            let rows = MR.min(a.m - p * MR);
            let epi = match (last, epi) {
                (true, Epilogue::BiasAct(bias, act)) => Some((&bias[p * MR..p * MR + rows], act)),
                _ => None,
            };
            let next = if p + 1 < panels.end { p + 1 } else { panels.start };
            let t = Tile {
                kc,
                a: a.panel(k0, kc, p),
                a_next: a.panel(k0, kc, next).as_ptr(),
                b: [panel(0), panel(1), panel(2)],
                np,
                // SAFETY: inside the rows of panel p and column j·NR of the caller's C.
                c: unsafe { c.add((p - panels.start) * MR * ldc + j * NR) },
                ldc,
                rows,
                cols: (n - j * NR).min(np * NR),
                accumulate: block > 0,
                epi,
            };
            // SAFETY: the tile lies inside the caller's C; the ISA was checked.
            unsafe { run(isa, &t) };
        }
        j += np;
    }
}

unsafe fn run(isa: Isa, t: &Tile<'_>) {
    match isa {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: Isa::Avx512 is only chosen where the CPU has it; the tile is in bounds.
        Isa::Avx512 => unsafe { super::x86_64::avx512::gemm::tile(t) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as above, for AVX2 + FMA.
        Isa::Avx2 => unsafe { super::x86_64::avx2::gemm::tile(t) },
        // SAFETY: the tile is in bounds.
        _ => unsafe { super::generic::gemm::tile(t) },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vo_core::rng::SplitMix64;

    fn random(rng: &mut SplitMix64, n: usize) -> Vec<f32> {
        (0..n).map(|_| rng.range(-1.0, 1.0) as f32).collect()
    }

    /// Every ISA this CPU has, against f64, for sizes off every block and panel.
    #[test]
    fn matches_f64_for_odd_sizes_on_every_isa() {
        let mut rng = SplitMix64::new(3);
        for (m, k, n) in [
            (8, 16, 16),
            (13, 300, 37),
            (64, 513, 100),
            (5, 1, 3),
            (24, 256, 48),
            (17, 700, 129),
        ] {
            let a = random(&mut rng, m * k);
            let b = random(&mut rng, k * n);
            let bias = random(&mut rng, m);
            let pa = PackedA::new(&a, m, k);
            let mut pb = vec![0.0; b_len(k, n)];
            pack_b_rows(&b, k, n, n, &mut pb);
            for act in [Activation::None, Activation::Relu, Activation::LeakyRelu(0.1)] {
                let want: Vec<f64> = (0..m * n)
                    .map(|i| {
                        let (r, c) = (i / n, i % n);
                        let v = bias[r] as f64 + (0..k).map(|q| a[r * k + q] as f64 * b[q * n + c] as f64).sum::<f64>();
                        act.apply(v as f32) as f64
                    })
                    .collect();
                for isa in [Isa::Generic, Isa::Avx2, Isa::Avx512]
                    .into_iter()
                    .filter(|i| i.available())
                {
                    let mut c = vec![f32::NAN; m * n];
                    let out = COut {
                        data: &mut c,
                        n,
                        ldc: n,
                    };
                    gemm(isa, &pa, &pb, out, 0..pa.panels(), Epilogue::BiasAct(&bias, act));
                    let worst = c
                        .iter()
                        .zip(&want)
                        .map(|(x, y)| (*x as f64 - y).abs())
                        .fold(0.0, f64::max);
                    assert!(worst < 1e-4 * (k as f64).sqrt(), "{isa:?} {m}x{k}x{n} {act:?}: {worst}");
                }
            }
        }
    }

    /// A subset of panels writes only its rows (threads split the rows this way).
    #[test]
    fn a_range_of_panels_writes_only_its_rows() {
        let mut rng = SplitMix64::new(4);
        let (m, k, n) = (40, 70, 20);
        let pa = PackedA::new(&random(&mut rng, m * k), m, k);
        let mut pb = vec![0.0; b_len(k, n)];
        pack_b_rows(&random(&mut rng, k * n), k, n, n, &mut pb);
        let mut whole = vec![0.0; m * n];
        let mut split = vec![7.0; m * n];
        let out = COut {
            data: &mut whole,
            n,
            ldc: n,
        };
        gemm(Isa::selected(), &pa, &pb, out, 0..5, Epilogue::None);
        // From panel 2's first row.
        let out = COut {
            data: &mut split[2 * MR * n..],
            n,
            ldc: n,
        };
        gemm(Isa::selected(), &pa, &pb, out, 2..5, Epilogue::None);
        assert!(split[..2 * MR * n].iter().all(|v| *v == 7.0));
        assert_eq!(split[2 * MR * n..], whole[2 * MR * n..]);
    }
}
