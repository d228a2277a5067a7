//! What an AMX tile's `TDPBF16PS` computes, bit for bit: the AMX kernel (`Bf16Kernel::Amx`)
//! is tested against a model of the tile unit that sums as the Bochs emulator does (the
//! fifth candidate below), and the SDM's pseudo-code (even product first) is neither that
//! nor what `VDPBF16PS` does (odd product first, each sum rounded: probed on a Zen 4).
//!
//!   cargo run --release -p vo-cnn --example amx_probe
//!
//! Random 16 x 16 tiles of bf16 pairs (no subnormals anywhere: AMX flushes them) through
//! one `TDPBF16PS`, each lane compared with four candidate orders computed here in plain
//! Rust; prints how many lanes each matches. On a CPU without AMX-BF16 (or a kernel that
//! refuses the tile state) it says so and exits 0. Written on CPUs without AMX: not yet run.

#[cfg(target_arch = "x86_64")]
mod amx {
    use std::arch::asm;

    /// Rows, pairs of k and columns of one tile product: A 16 x 16 pairs, B 16 pairs x 16.
    pub const M: usize = 16;
    pub const KP: usize = 16;
    pub const N: usize = 16;

    /// Why the tiles cannot be used here, if they cannot (vo-cnn asks Linux for them).
    pub fn unavailable() -> Option<String> {
        vo_cnn::kernels::bf16::Bf16Kernel::Amx
            .missing()
            .map(|f| format!("this machine lacks {f}"))
    }

    /// `c += a · b` by one `TDPBF16PS`: `a` row-major M x 2KP bf16, `b` KP rows of N pairs
    /// (the VNNI layout), `c` M x N f32.
    pub fn tdpbf16ps(a: &[u16; M * 2 * KP], b: &[u16; KP * 2 * N], c: &mut [f32; M * N]) {
        let mut cfg = [0u8; 64];
        cfg[0] = 1; // palette 1
        for t in 0..3 {
            cfg[16 + 2 * t..18 + 2 * t].copy_from_slice(&64u16.to_le_bytes()); // 64 bytes a row
            cfg[48 + t] = 16; // 16 rows
        }
        // SAFETY: `unavailable()` returned None (the CPU has the tiles and the process may use
        // them); each tile row is 64 bytes at a 64-byte stride inside its array; the tiles are
        // released before the block ends, so no tile state outlives it.
        unsafe {
            asm!(
                "ldtilecfg [{cfg}]",
                "tileloadd tmm0, [{c} + {s}*1]",
                "tileloadd tmm1, [{a} + {s}*1]",
                "tileloadd tmm2, [{b} + {s}*1]",
                "tdpbf16ps tmm0, tmm1, tmm2",
                "tilestored [{c} + {s}*1], tmm0",
                "tilerelease",
                cfg = in(reg) cfg.as_ptr(),
                c = in(reg) c.as_mut_ptr(),
                a = in(reg) a.as_ptr(),
                b = in(reg) b.as_ptr(),
                s = in(reg) 64usize,
                options(nostack),
            );
        }
    }
}

/// The candidate sums of one lane: `acc` and the pairs `(a0, a1) · (b0, b1)` in order of p.
fn candidates(acc: f32, a: &[(f32, f32)], b: &[(f32, f32)]) -> [f32; 5] {
    let (mut odd, mut even, mut pair) = (acc, acc, acc);
    let (mut evens, mut odds) = (0.0f32, 0.0f32);
    for (&(a0, a1), &(b0, b1)) in a.iter().zip(b) {
        odd = (odd + a1 * b1) + a0 * b0; // VDPBF16PS (our reference)
        even = (even + a0 * b0) + a1 * b1; // the SDM's pseudo-code
        pair = (pair as f64 + (a0 * b0) as f64 + (a1 * b1) as f64) as f32; // a pair rounded once
        evens += a0 * b0; // the Bochs model: even and odd products apart, from zero
        odds += a1 * b1;
    }
    let exact: f64 = acc as f64
        + a.iter()
            .zip(b)
            .map(|(x, y)| (x.0 * y.0) as f64 + (x.1 * y.1) as f64)
            .sum::<f64>();
    [odd, even, pair, exact as f32, acc + (evens + odds)]
}

const NAMES: [&str; 5] = [
    "odd product first, each sum rounded (VDPBF16PS, the bf16 reference)",
    "even product first, each sum rounded (the SDM's pseudo-code)",
    "each pair summed exactly, rounded once as it is added",
    "the whole row exact, rounded once",
    "even and odd products summed apart from zero, joined, then added (Bochs; Bf16Kernel::Tiles)",
];

/// One probe: A (M x 2KP bf16, row-major), B (KP rows of N pairs), C's starting values.
#[cfg(target_arch = "x86_64")]
struct Tiles {
    a: [u16; amx::M * 2 * amx::KP],
    b: [u16; amx::KP * 2 * amx::N],
    c: [f32; amx::M * amx::N],
}

#[cfg(target_arch = "x86_64")]
impl Tiles {
    /// Row m of A as its pairs.
    fn row(&self, m: usize) -> Vec<(f32, f32)> {
        let at = |k: usize| vo_cnn::kernels::bf16::widen(self.a[m * 2 * amx::KP + k]);
        (0..amx::KP).map(|p| (at(2 * p), at(2 * p + 1))).collect()
    }

    /// Column n of B as its pairs.
    fn col(&self, n: usize) -> Vec<(f32, f32)> {
        let at = |p: usize, j: usize| vo_cnn::kernels::bf16::widen(self.b[p * 2 * amx::N + 2 * n + j]);
        (0..amx::KP).map(|p| (at(p, 0), at(p, 1))).collect()
    }

    /// From a zero C, the first candidate is vo-cnn's bf16 reference GEMM and the fifth its
    /// tile model's, bit for bit.
    fn reference_agrees(&self) -> bool {
        use amx::{KP, M, N};
        use vo_cnn::kernels::bf16::{Bf16Kernel, PackedA16, PackedB16, widen};
        let a: Vec<f32> = self.a.iter().map(|&h| widen(h)).collect();
        // Row-major 2KP x N: element (k, n) is pair k / 2, half k % 2, of column n.
        let b: Vec<f32> = (0..2 * KP * N)
            .map(|i| widen(self.b[(i / N / 2) * 2 * N + 2 * (i % N) + (i / N) % 2]))
            .collect();
        let (pa, pb) = (PackedA16::new(&a, M, 2 * KP), PackedB16::new(&b, 2 * KP, N));
        let (mut c, mut t) = (vec![0.0; M * N], vec![0.0; M * N]);
        Bf16Kernel::Reference.gemm(&pa, &pb, &mut c);
        Bf16Kernel::Tiles.gemm(&pa, &pb, &mut t);
        (0..M * N).all(|i| {
            let want = candidates(0.0, &self.row(i / N), &self.col(i % N));
            want[0].to_bits() == c[i].to_bits() && want[4].to_bits() == t[i].to_bits()
        })
    }
}

#[cfg(target_arch = "x86_64")]
fn main() {
    use vo_cnn::kernels::bf16::{round, widen};
    let mut rng = vo_core::rng::SplitMix64::new(7);
    // Normal bf16 over 2^-8 .. 2^8, either sign: products and sums stay far from subnormal.
    let mut value = || {
        let sign = if rng.range(0.0, 1.0) < 0.5 { -1.0 } else { 1.0 };
        round((sign * rng.range(1.0, 2.0) * 2f64.powi(rng.range(-8.0, 8.0) as i32)) as f32)
    };
    let tiles: Vec<Tiles> = (0..400)
        .map(|_| Tiles {
            a: std::array::from_fn(|_| value()),
            b: std::array::from_fn(|_| value()),
            c: std::array::from_fn(|_| widen(value())),
        })
        .collect();
    assert!(
        tiles.iter().all(Tiles::reference_agrees),
        "the first or fifth candidate is not vo-cnn's reference or tile model: the probe is wrong"
    );
    println!(
        "self-check: the first and fifth candidates give vo-cnn's bf16 reference and tile model bits on {} tiles",
        tiles.len()
    );
    if let Some(why) = amx::unavailable() {
        println!("skipped: {why}; run this on an AMX Xeon (Sapphire Rapids or later)");
        return;
    }
    let (mut matches, mut lanes) = ([0usize; 5], 0usize);
    for t in &tiles {
        let mut c = t.c;
        amx::tdpbf16ps(&t.a, &t.b, &mut c);
        for (i, got) in c.iter().enumerate() {
            let want = candidates(t.c[i], &t.row(i / amx::N), &t.col(i % amx::N));
            for (k, w) in want.iter().enumerate() {
                matches[k] += usize::from(w.to_bits() == got.to_bits());
            }
            lanes += 1;
        }
    }
    println!("TDPBF16PS on {lanes} lanes ({} pairs each), bit-equal to:", amx::KP);
    for (name, k) in NAMES.iter().zip(matches) {
        println!("  {k:>7} ({:5.1} %)  {name}", 100.0 * k as f64 / lanes as f64);
    }
}

#[cfg(not(target_arch = "x86_64"))]
fn main() {
    let _ = (candidates, NAMES);
    println!("skipped: AMX is x86_64 only");
}
