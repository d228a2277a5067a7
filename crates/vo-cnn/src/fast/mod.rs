//! The `fast` encoder: the same network as [`crate::Encoder`] computed with fewer
//! multiplications and better loops — Winograd F(4x4, 3x3) for the stride-1 3 x 3 layers and,
//! through a space-to-depth split, for the stride-2 5 x 5 ones; packed GEMMs with weights
//! packed once at load for the rest — on the best micro-kernels this CPU runs
//! ([`crate::kernels::Isa`]). Checked against the reference and against onnxruntime.

pub mod cook_toom;
pub mod direct;
pub mod layer;
pub mod phased;
pub mod winograd;

use crate::chw::ChwMut;
use crate::kernels::{AlignedBuf, Isa};
use crate::{Encoder, Pair, PairEncoder, Result};
use direct::{DirectConv, DirectScratch};
use layer::ConvLayer;
use phased::{PhasedConv, PhasedScratch};
use winograd::{WinogradConv, WinogradScratch};

/// How one layer is computed.
enum Layer {
    Direct(DirectConv),
    Phased(PhasedConv),
    Winograd(WinogradConv),
}

impl Layer {
    /// Winograd where the layer's shape takes it and its `h x w` input has enough tiles, the
    /// phased direct kernel for a stride-2 layer with few input channels, else packed GEMMs.
    ///
    /// Winograd's weights are 4x the direct ones (36 transform positions for 9 taps); with
    /// few tiles they are read for little work, and packed GEMMs win where the FMAs are fast
    /// (conv5_1 at 608 x 184, 10 tiles, AVX-512 Xeon: 4.3 ms direct vs 4.6 Winograd on 1
    /// thread, 2.7 vs 3.1 on 2) but not on AVX2, whose FMAs are half as wide (Zen 3: 7.2-7.5
    /// vs 5.9-6.1 ms, 3.8 vs 2.9-3.2 on 2), so the threshold depends on the ISA.
    fn of(c: &crate::Conv2d, isa: Isa, (h, w): (usize, usize)) -> Self {
        let min_tiles = match isa {
            Isa::Avx512 => 16,
            _ => 8,
        };
        if let Some(wg) = WinogradConv::new(c).filter(|wg| wg.tiles(h, w) >= min_tiles) {
            return Layer::Winograd(wg);
        }
        match PhasedConv::new(c, isa) {
            Some(p) => Layer::Phased(p),
            None => Layer::Direct(DirectConv::new(c)),
        }
    }

    fn cout(&self) -> usize {
        match self {
            Layer::Direct(d) => d.cout(),
            Layer::Phased(p) => p.cout(),
            Layer::Winograd(w) => w.cout(),
        }
    }

    pub fn kind(&self) -> &'static str {
        match self {
            Layer::Direct(_) => "packed GEMM",
            Layer::Phased(_) => "direct on stride phases",
            Layer::Winograd(_) => "Winograd F(4x4,3x3)",
        }
    }
}

pub struct FastEncoder {
    /// Shared by the encoders [`PairEncoder::fork`] makes.
    layers: std::sync::Arc<[Layer]>,
    /// Input size and conv6's shape.
    height: usize,
    width: usize,
    shapes: Vec<(usize, usize, usize)>,
    isa: Isa,
    a: AlignedBuf,
    b: AlignedBuf,
    direct: DirectScratch,
    phased: PhasedScratch,
    winograd: WinogradScratch,
}

impl FastEncoder {
    pub const NAME: &'static str = "fast";

    /// Builds the fast layers from the reference encoder's (folded) weights.
    pub fn new(enc: &Encoder) -> Self {
        let shapes = enc.shapes();
        let isa = Isa::selected();
        let inputs = std::iter::once((enc.height, enc.width)).chain(shapes.iter().map(|&(_, h, w)| (h, w)));
        let layers: std::sync::Arc<[Layer]> = enc
            .layers
            .iter()
            .zip(inputs)
            .map(|(c, hw)| Layer::of(c, isa, hw))
            .collect();
        let max = shapes.iter().map(|(c, h, w)| c * h * w).max().unwrap_or(0);
        debug_assert!(layers.iter().zip(&shapes).all(|(l, s)| l.cout() == s.0));
        Self {
            layers,
            height: enc.height,
            width: enc.width,
            shapes,
            isa,
            a: AlignedBuf::zeroed(max),
            b: AlignedBuf::zeroed(max),
            direct: DirectScratch::default(),
            phased: PhasedScratch::default(),
            winograd: WinogradScratch::default(),
        }
    }

    /// Runs the layers, calling `each(layer, seconds, output)` after each (benchmarks, and
    /// the per-layer comparison with the reference).
    pub fn encode_each(
        &mut self,
        pair: Pair<'_>,
        feature: &mut [f32],
        threads: usize,
        mut each: impl FnMut(usize, f64, &[f32]),
    ) -> Result<()> {
        crate::encoder::check_lengths(
            pair.len(),
            6 * self.height * self.width,
            feature.len(),
            self.feature_len(),
        )?;
        let (mut h, mut w) = (self.height, self.width);
        let n = self.layers.len();
        let layers = &*self.layers;
        let Self {
            shapes,
            a,
            b,
            direct,
            phased,
            winograd,
            isa,
            ..
        } = self;
        for (i, (layer, &(c, oh, ow))) in layers.iter().zip(shapes.iter()).enumerate() {
            let len = c * oh * ow;
            let cin = if i == 0 { 6 } else { shapes[i - 1].0 };
            let (x, dst) = crate::encoder::layer_io((i, n), pair, [a, b], &mut feature[..], (cin, h, w), len);
            let t0 = std::time::Instant::now();
            let y = ChwMut::new(dst, c, oh, ow);
            match layer {
                Layer::Direct(d) => d.forward(*isa, x, y, direct, threads),
                Layer::Phased(p) => p.forward(*isa, x, y, phased, threads),
                Layer::Winograd(wg) => wg.forward(*isa, x, y, winograd, threads),
            }
            each(i, t0.elapsed().as_secs_f64(), dst);
            (h, w) = (oh, ow);
        }
        Ok(())
    }

    /// How each layer is computed.
    pub fn plan(&self) -> Vec<&'static str> {
        self.layers.iter().map(Layer::kind).collect()
    }

    /// The micro-kernels in use.
    pub fn isa(&self) -> Isa {
        self.isa
    }
}

impl PairEncoder for FastEncoder {
    fn name(&self) -> &'static str {
        Self::NAME
    }

    fn input_len(&self) -> usize {
        6 * self.height * self.width
    }

    fn feature_shape(&self) -> (usize, usize, usize) {
        *self.shapes.last().expect("nine layers")
    }

    fn encode(&mut self, pair: Pair<'_>, feature: &mut [f32], threads: usize) -> Result<()> {
        self.encode_each(pair, feature, threads, |_, _, _| {})
    }

    fn fork(&self) -> Box<dyn PairEncoder> {
        Box::new(self.fork_fast())
    }
}

impl FastEncoder {
    /// Another encoder on the same weights with its own buffers (benchmarks time its layers).
    pub fn fork_fast(&self) -> Self {
        let max = self.a.len();
        Self {
            layers: self.layers.clone(),
            height: self.height,
            width: self.width,
            shapes: self.shapes.clone(),
            isa: self.isa,
            a: AlignedBuf::zeroed(max),
            b: AlignedBuf::zeroed(max),
            direct: DirectScratch::default(),
            phased: PhasedScratch::default(),
            winograd: WinogradScratch::default(),
        }
    }
}
