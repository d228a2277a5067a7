//! bf16 GEMM: weights and inputs rounded to bf16 (nearest even), products summed in f32.
//!
//! The arithmetic is fixed by the hardware's dot product of bf16 pairs (`VDPBF16PS`, and the
//! AMX tiles' `TDPBF16PS` are built on the same pairs): an output is the sum over k in pairs
//! (2p, 2p + 1), in order of p, each pair added as `(acc + a[2p+1]·b[2p+1]) + a[2p]·b[2p]`,
//! every addition rounded to f32 (the products of two bf16 are exact in f32).
//! `generic/bf16.rs` is that in plain Rust, for every CPU; `x86_64/avx512/bf16.rs` gives its
//! bits with `VDPBF16PS` wherever the values stay out of f32's subnormal range (where the
//! instruction flushes to zero).
//!
//! AMX's `TDPBF16PS` sums in another order (per 16 pairs, even and odd products apart:
//! [`tiled`]), so its kernels are a second family: [`Bf16Kernel::Tiles`], the tile blocking
//! with the tile unit in plain Rust, and [`Bf16Kernel::Amx`], the same blocking on the tiles.
//! Whether the hardware sums as the model says is what `examples/amx_probe.rs` and the
//! tests find out on a CPU that has it.
//!
//! Layouts: A (weights, `m x k`) as one u32 per row and k pair (even k in the low half), k
//! padded to even with zero; B (`k x n`) as one u32 per k pair and column ("VNNI" order), so
//! one vector load gives 16 columns' pairs.

use super::generic::bf16 as reference;
use super::generic::tmul::TileModel;
#[cfg(target_arch = "x86_64")]
use super::x86_64::{amx, avx512::bf16 as avx512};

mod operands;
pub mod tiled;

use operands::pairs_portable;
pub use operands::{PackedA16, PairsB, round, widen};

/// B packed for the bf16 GEMM: the pair of k's (2p, 2p + 1) of column c is `pairs[p * n + c]`.
#[derive(Clone, Debug)]
pub struct PackedB16 {
    pub k: usize,
    pub n: usize,
    pub pairs: Vec<u32>,
    /// `p * n` for each pair row p (what [`PairsB`] reads).
    rows: Vec<usize>,
}

impl PackedB16 {
    /// Rounds row-major `b` (`k x n`) to bf16 pairs.
    pub fn new(b: &[f32], k: usize, n: usize) -> Self {
        let mut p = Self {
            k: 0,
            n: 0,
            pairs: Vec::new(),
            rows: Vec::new(),
        };
        p.fill(b, k, n);
        p
    }

    /// [`PackedB16::new`] into this one's buffer.
    pub fn fill(&mut self, b: &[f32], k: usize, n: usize) {
        assert_eq!(b.len(), k * n, "B is k x n");
        self.fill_rows(Bf16Kernel::Reference, k, n, &mut Vec::new(), |r, row| {
            row.copy_from_slice(&b[r * n..(r + 1) * n]);
        });
    }

    /// B's `k` rows of `n` from `row(r, dst)`, two at a time into `rows` (grown to `2 n`), so
    /// no `k x n` f32 matrix is ever written. `kernel` only picks how the pairs are rounded;
    /// every kernel gives the same bits.
    pub fn fill_rows(
        &mut self,
        kernel: Bf16Kernel,
        k: usize,
        n: usize,
        rows: &mut Vec<f32>,
        mut row: impl FnMut(usize, &mut [f32]),
    ) {
        (self.k, self.n) = (k, n);
        self.pairs.resize(k.div_ceil(2) * n, 0);
        self.rows = (0..k.div_ceil(2)).map(|p| p * n).collect();
        rows.resize(2 * n, 0.0);
        let (even, odd) = rows.split_at_mut(n);
        for (p, out) in self.pairs.chunks_exact_mut(n.max(1)).enumerate() {
            row(2 * p, even);
            if 2 * p + 1 < k {
                row(2 * p + 1, odd);
            } else {
                odd.fill(0.0);
            }
            kernel.pairs(even, odd, out);
        }
    }

    pub fn view(&self) -> PairsB<'_> {
        PairsB::new(&self.pairs, &self.rows, 0, self.n)
    }
}

/// The kernels: two families of one sum order each, a portable kernel in both. `Reference`
/// and `Avx512Bf16` (`VDPBF16PS`) give each other's bits, as `Tiles` and `Amx` should.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Bf16Kernel {
    Reference,
    Avx512Bf16,
    /// AMX's blocking and sums, the tile unit in plain Rust.
    Tiles,
    /// AMX's blocking and sums on the tiles (`TDPBF16PS`).
    Amx,
}

impl Bf16Kernel {
    /// The fastest this CPU has of the `VDPBF16PS` order (the AMX kernel is chosen by name
    /// until a CPU with the tiles has proven it).
    pub fn best() -> Self {
        if Self::Avx512Bf16.available() {
            Self::Avx512Bf16
        } else {
            Self::Reference
        }
    }

    /// Whether this CPU runs it; `VO_ISA` below `avx512` rules out `VDPBF16PS` and the
    /// tiles too.
    pub fn available(self) -> bool {
        self.missing().is_none()
    }

    /// The feature this CPU (or `VO_ISA`, or the OS) lacks for it, if any.
    pub fn missing(self) -> Option<&'static str> {
        let avx512 = vo_core::Isa::Avx512.enabled();
        match self {
            Self::Reference | Self::Tiles => None,
            #[cfg(target_arch = "x86_64")]
            Self::Avx512Bf16 => {
                (!(std::arch::is_x86_feature_detected!("avx512bf16") && avx512)).then_some("AVX512-BF16")
            }
            #[cfg(target_arch = "x86_64")]
            Self::Amx => match amx::unusable() {
                None if avx512 => None,
                None => Some("AMX-BF16"),
                Some(why) => Some(why),
            },
            #[cfg(not(target_arch = "x86_64"))]
            Self::Avx512Bf16 => Some("AVX512-BF16"),
            #[cfg(not(target_arch = "x86_64"))]
            Self::Amx => Some("AMX-BF16"),
        }
    }

    /// `out[i]` = the pair (`even[i]`, `odd[i]`) rounded as [`round`] does (bits equal on
    /// every kernel: the SIMD rounding is the same integer arithmetic).
    pub fn pairs(self, even: &[f32], odd: &[f32], out: &mut [u32]) {
        assert!(even.len() == out.len() && odd.len() == out.len(), "one pair per output");
        match self {
            Self::Reference | Self::Tiles => pairs_portable(even, odd, out),
            #[cfg(target_arch = "x86_64")]
            Self::Avx512Bf16 | Self::Amx => {
                assert!(vo_core::Isa::Avx512.enabled(), "this CPU has no AVX-512F");
                // SAFETY: the CPU has AVX-512F; lengths checked.
                unsafe { avx512::pairs(even, odd, out) }
            }
            #[cfg(not(target_arch = "x86_64"))]
            Self::Avx512Bf16 | Self::Amx => unreachable!("not an x86_64 CPU"),
        }
    }

    /// `c = A · B` (`m x n`, row-major, replaced).
    pub fn gemm(self, a: &PackedA16, b: &PackedB16, c: &mut [f32]) {
        self.gemm_rows(a, 0..a.m, b.view(), c);
    }

    /// Rows `rows` of `A · B` into `c` (`rows.len() x n`): a layer with fewer column tiles
    /// than threads splits its output channels too. Each output is summed as in the whole.
    pub fn gemm_rows(self, a: &PackedA16, rows: std::ops::Range<usize>, b: PairsB<'_>, c: &mut [f32]) {
        assert_eq!(a.kp, b.kp(), "A's k is B's");
        assert!(rows.end <= a.m, "rows of A");
        assert_eq!(c.len(), rows.len() * b.n(), "C is rows x n");
        match self {
            Self::Reference => reference::gemm(a, rows, b, c),
            #[cfg(target_arch = "x86_64")]
            Self::Avx512Bf16 => {
                assert!(self.available(), "this CPU has no AVX512-BF16");
                // SAFETY: the CPU has AVX512-BF16 (and AVX-512F with it); shapes checked.
                unsafe { avx512::gemm(a, rows, b, c) }
            }
            Self::Tiles => tiled::gemm(&mut TileModel::new(), a, rows, b, c),
            #[cfg(target_arch = "x86_64")]
            Self::Amx => {
                assert!(self.available(), "no AMX tiles here");
                // SAFETY: the CPU has the tiles and Linux granted them (`available`).
                tiled::gemm(&mut unsafe { amx::Tiles::new() }, a, rows, b, c)
            }
            #[cfg(not(target_arch = "x86_64"))]
            Self::Avx512Bf16 | Self::Amx => unreachable!("not an x86_64 CPU"),
        }
    }
}

#[cfg(test)]
mod tests;
