//! Table I of the paper: the encoder's layers, shapes and cost.

/// One convolution of Table I.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConvSpec {
    pub name: &'static str,
    pub kernel: usize,
    pub stride: usize,
    pub padding: usize,
    pub out_channels: usize,
}

/// Table I of the paper, input 6 channels (two stacked RGB frames).
pub const TABLE_I: [ConvSpec; 9] = [
    ConvSpec {
        name: "conv1",
        kernel: 7,
        stride: 2,
        padding: 3,
        out_channels: 64,
    },
    ConvSpec {
        name: "conv2",
        kernel: 5,
        stride: 2,
        padding: 2,
        out_channels: 128,
    },
    ConvSpec {
        name: "conv3",
        kernel: 5,
        stride: 2,
        padding: 2,
        out_channels: 256,
    },
    ConvSpec {
        name: "conv3_1",
        kernel: 3,
        stride: 1,
        padding: 1,
        out_channels: 256,
    },
    ConvSpec {
        name: "conv4",
        kernel: 3,
        stride: 2,
        padding: 1,
        out_channels: 512,
    },
    ConvSpec {
        name: "conv4_1",
        kernel: 3,
        stride: 1,
        padding: 1,
        out_channels: 512,
    },
    ConvSpec {
        name: "conv5",
        kernel: 3,
        stride: 2,
        padding: 1,
        out_channels: 512,
    },
    ConvSpec {
        name: "conv5_1",
        kernel: 3,
        stride: 1,
        padding: 1,
        out_channels: 512,
    },
    ConvSpec {
        name: "conv6",
        kernel: 3,
        stride: 2,
        padding: 1,
        out_channels: 1024,
    },
];

/// Table I's output channels, conv1 … conv6.
pub const TABLE_I_CHANNELS: [usize; 9] = {
    let mut c = [0; 9];
    let mut i = 0;
    while i < 9 {
        c[i] = TABLE_I[i].out_channels;
        i += 1;
    }
    c
};

/// Output (C, H, W) of each layer for a 6 x `height` x `width` input (Table I channels).
pub fn layer_shapes(height: usize, width: usize) -> Vec<(usize, usize, usize)> {
    layer_shapes_with(height, width, &TABLE_I_CHANNELS)
}

/// [`layer_shapes`] with other output channels (a narrower model).
pub fn layer_shapes_with(height: usize, width: usize, channels: &[usize; 9]) -> Vec<(usize, usize, usize)> {
    let (mut h, mut w) = (height, width);
    TABLE_I
        .iter()
        .zip(channels)
        .map(|(l, &c)| {
            h = (h + 2 * l.padding - l.kernel) / l.stride + 1;
            w = (w + 2 * l.padding - l.kernel) / l.stride + 1;
            (c, h, w)
        })
        .collect()
}

/// Length of the flattened conv6 feature, the LSTM's input.
pub fn feature_len(height: usize, width: usize) -> usize {
    feature_len_with(height, width, &TABLE_I_CHANNELS)
}

pub fn feature_len_with(height: usize, width: usize, channels: &[usize; 9]) -> usize {
    let (c, h, w) = *layer_shapes_with(height, width, channels).last().expect("nine layers");
    c * h * w
}

/// Multiply-adds x 2 of the whole encoder.
pub fn flops(height: usize, width: usize) -> f64 {
    flops_with(height, width, &TABLE_I_CHANNELS)
}

pub fn flops_with(height: usize, width: usize, channels: &[usize; 9]) -> f64 {
    let mut cin = 6;
    let mut total = 0.0;
    for (l, (c, h, w)) in TABLE_I.iter().zip(layer_shapes_with(height, width, channels)) {
        total += 2.0 * (cin * l.kernel * l.kernel) as f64 * (c * h * w) as f64;
        cin = c;
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_field_notes() {
        // DeepVO-pytorch at 608 x 184: conv6 is 1024 x 3 x 10.
        assert_eq!(*layer_shapes(184, 608).last().unwrap(), (1024, 3, 10));
        assert_eq!(feature_len(184, 608), 30720);
        assert!(
            (flops(184, 608) / 1e9 - 13.43).abs() < 0.05,
            "{}",
            flops(184, 608) / 1e9
        );
        assert!(
            (flops(384, 1280) / 1e9 - 58.1).abs() < 0.2,
            "{}",
            flops(384, 1280) / 1e9
        );
    }
}
