//! bf16 values and the GEMM's operands every kernel reads: the rounding, A packed in pairs,
//! B as pair rows anywhere in a buffer. (Depends on `core` and `alloc` only, as the tile
//! unit's interface does, so the AMX GEMM can also be run outside this crate, bare metal
//! under an emulator: `tools/check/amx_bochs`.)

/// The bf16 bits of `x`, rounded to nearest, ties to even (a NaN stays a quiet NaN).
pub fn round(x: f32) -> u16 {
    let b = x.to_bits();
    if x.is_nan() {
        return ((b >> 16) | 0x40) as u16;
    }
    ((b + 0x7fff + ((b >> 16) & 1)) >> 16) as u16
}

/// The f32 a bf16 stands for (exact).
pub fn widen(h: u16) -> f32 {
    f32::from_bits((h as u32) << 16)
}

/// Two bf16 as one pair: `lo` in the low half (the even k), `hi` in the high half.
fn pair(lo: f32, hi: f32) -> u32 {
    round(lo) as u32 | (round(hi) as u32) << 16
}

/// A packed for the bf16 GEMM: row r's pairs are `pairs[r * kp .. (r + 1) * kp]`.
#[derive(Clone, Debug)]
pub struct PackedA16 {
    pub m: usize,
    pub k: usize,
    /// Pairs per row: `ceil(k / 2)`.
    pub kp: usize,
    pub pairs: Vec<u32>,
}

impl PackedA16 {
    /// Rounds row-major `a` (`m x k`) to bf16 pairs.
    pub fn new(a: &[f32], m: usize, k: usize) -> Self {
        assert_eq!(a.len(), m * k, "A is m x k");
        let kp = k.div_ceil(2);
        let at = |r: usize, c: usize| if c < k { a[r * k + c] } else { 0.0 };
        let pairs = (0..m)
            .flat_map(|r| (0..kp).map(move |p| (r, p)))
            .map(|(r, p)| pair(at(r, 2 * p), at(r, 2 * p + 1)))
            .collect();
        Self { m, k, kp, pairs }
    }
}

/// B (`2 rows.len() x n`) as rows of pairs anywhere in one buffer: the pairs of row p are
/// `pairs[base + rows[p] ..][..n]`. A convolution's B is its input's pair planes read at
/// each tap's offset, so no im2col matrix is ever made (rows may overlap).
#[derive(Clone, Copy, Debug)]
pub struct PairsB<'a> {
    pairs: &'a [u32],
    rows: &'a [usize],
    base: usize,
    n: usize,
}

impl<'a> PairsB<'a> {
    /// Panics unless every row's `n` pairs lie inside `pairs`.
    pub fn new(pairs: &'a [u32], rows: &'a [usize], base: usize, n: usize) -> Self {
        let last = rows.iter().max().map_or(0, |r| base + r + n);
        assert!(
            last <= pairs.len(),
            "B's rows end at {last}, past its {} pairs",
            pairs.len()
        );
        Self { pairs, rows, base, n }
    }

    /// Pair rows (`k / 2`).
    pub fn kp(&self) -> usize {
        self.rows.len()
    }

    pub fn n(&self) -> usize {
        self.n
    }

    /// `(pairs, rows, base)` for a SIMD kernel's own loop: row p's `n` pairs start at
    /// `pairs[base + rows[p]]` (checked by [`PairsB::new`]; the fields stay private so
    /// nothing else makes a view unchecked).
    pub(crate) fn parts(&self) -> (&'a [u32], &'a [usize], usize) {
        (self.pairs, self.rows, self.base)
    }

    /// Row p's `n` pairs.
    pub fn row(&self, p: usize) -> &'a [u32] {
        let at = self.base + self.rows[p];
        &self.pairs[at..at + self.n]
    }
}

/// `out[i]` = the pair (`even[i]`, `odd[i]`), each rounded to bf16.
pub(super) fn pairs_portable(even: &[f32], odd: &[f32], out: &mut [u32]) {
    for ((o, e), d) in out.iter_mut().zip(even).zip(odd) {
        *o = pair(*e, *d);
    }
}
