//! Frames as the network sees them: decode (PNG/JPEG, 8/16-bit, grey or colour), resize with
//! a bilinear (triangle) filter to the model's W x H, normalise `x = (p/255 - mean_c) / std_c`
//! and write CHW f32 into a slice the caller owns (later: a shared-memory sample).

mod complete;
mod decode;
mod horizontal;
mod resize;
mod size;

pub use complete::ends_complete;
pub use decode::{DecodeLimits, DecodedFrame, FrameDecoder, stack_pair};
pub use resize::AxisWeights;
pub use size::{FrameSize, Normalization};
