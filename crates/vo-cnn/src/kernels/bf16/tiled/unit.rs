//! What the tile blocking asks of a tile unit, and the tiles it hands one: the one
//! interface the AMX instructions and their twin in plain Rust both implement. (Depends on
//! `core` only, so the unit's two implementations can also be run against each other
//! outside this crate: under an emulator, bare metal.)

/// Rows, pairs and columns of a tile.
pub const T: usize = 16;

/// A tile of pairs in memory: row r is `data[r * stride..][..T]`.
#[derive(Clone, Copy, Debug)]
pub struct TileRef<'a> {
    data: &'a [u32],
    stride: usize,
}

impl<'a> TileRef<'a> {
    /// Panics unless all 16 rows lie in `data`.
    pub fn new(data: &'a [u32], stride: usize) -> Self {
        assert!(
            stride >= T && data.len() >= (T - 1) * stride + T,
            "a tile's rows lie in its data"
        );
        Self { data, stride }
    }

    pub fn row(&self, r: usize) -> &'a [u32] {
        &self.data[r * self.stride..][..T]
    }

    /// The first pair and the distance between rows, in pairs (for the tile loads).
    pub fn parts(&self) -> (*const u32, usize) {
        (self.data.as_ptr(), self.stride)
    }
}

/// Four f32 tiles of C, `c[2 i + j]` the product of A tile i and B tile j, row-major.
pub type Accumulators = [[f32; T * T]; 4];

/// What the blocking needs of a tile unit.
pub trait TileUnit {
    /// C's four tiles set to zero.
    fn zero(&mut self);
    /// `c[2 i + j] += a[i] · b[j]` for i, j in 0..2.
    fn step(&mut self, a: [TileRef<'_>; 2], b: [TileRef<'_>; 2]);
    /// C's four tiles out.
    fn store(&mut self, c: &mut Accumulators);
}
