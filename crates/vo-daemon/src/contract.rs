//! The service contract of the pipeline, defined once and used by every process.
//!
//! Links (all under a per-daemon prefix `deepvo/<id>/`):
//!
//! | link       | publisher → subscriber | payload                         | header          |
//! |------------|------------------------|---------------------------------|-----------------|
//! | `frames`   | decode → cnn           | `[f32]`, one CHW frame (3·H·W)  | [`FrameHeader`] |
//! | `features` | cnn → lstm             | `[f32]`, conv6 flattened        | [`FrameHeader`] |
//! | `poses`    | lstm → sink (daemon)   | [`PoseMsg`]                     | [`FrameHeader`] |
//!
//! Each link `L` also has an event service `L/wake` (the publisher notifies after every send)
//! and `L/ready` (the subscriber notifies once it is connected to a new publisher; a publisher
//! sends nothing before that, because iceoryx2 0.10 silently drops samples beyond the buffer
//! of a subscriber that has not connected yet). Links are lossless: safe overflow is off and
//! publishers block (`RetryUntilDelivered`) while the consumer is busy, so the camera
//! directory is the only buffer that grows.
//!
//! A stream is a run of samples with `kind` [`Kind::Data`] and [`Kind::Error`] (a file that
//! could not be decoded: empty payload, message in `error`), ended by one [`Kind::End`].
//! On `features`, a `Data` sample with an empty payload marks the first good frame (no pair
//! yet); the LSTM stage answers it with the identity pose.

use iceoryx2::prelude::*;

/// Longest file name / error text carried in a header (bytes, UTF-8, NUL padded).
pub const TEXT_LEN: usize = 240;
/// Contract version; a stage built against another refuses to connect (service type names
/// carry it too).
pub const VERSION: u32 = 2;
/// Samples a subscriber may queue before its publisher blocks.
pub const LINK_BUFFER: usize = 4;
/// Most frames the LSTM stage computes in one batch (see [`FrameHeader::backlog`]).
pub const MAX_BATCH: usize = 4;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum Kind {
    Data = 0,
    Error = 1,
    End = 2,
    /// On resume: the last frame written before the restart, sent again only so that the CNN
    /// can pair the next frame with it; nothing downstream of the CNN sees it.
    Context = 3,
}

impl Kind {
    pub fn from_u32(v: u32) -> Option<Self> {
        match v {
            0 => Some(Kind::Data),
            1 => Some(Kind::Error),
            2 => Some(Kind::End),
            3 => Some(Kind::Context),
            _ => None,
        }
    }
}

/// Index of each stage's processing time in [`FrameHeader::stage_ns`].
pub const STAGE_DECODE: usize = 0;
pub const STAGE_CNN: usize = 1;
pub const STAGE_LSTM: usize = 2;

/// The user header of every sample on every link.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("DeepVoFrameHeaderV2")]
pub struct FrameHeader {
    /// Identifies the daemon run (stream); frames of another run are refused.
    pub sequence: u64,
    /// Index of the frame in capture order (0, 1, ...), counting bad files too.
    pub frame: u64,
    /// Capture time (ns since the Unix epoch): the file's modification time.
    pub capture_ns: u64,
    /// When decode saw the complete file (ns since the Unix epoch).
    pub arrival_ns: u64,
    /// Tensor shape of the payload (unused dimensions 0), e.g. `[3, H, W, 0]`.
    pub shape: [u32; 4],
    /// [`Kind`] as u32.
    pub kind: u32,
    /// Contract [`VERSION`].
    pub version: u32,
    /// Complete files that were waiting behind this one when decode took it. While it is
    /// above 0 more frames are on their way, so the LSTM stage may wait for them and compute
    /// up to `--max-batch` ([`MAX_BATCH`]) together (one pass over its weights); at 0 it
    /// answers at once.
    pub backlog: u32,
    /// Frames the LSTM stage computed together with this one (1: alone).
    pub batch: u32,
    /// Time each stage spent on this frame (ns), indexed by `STAGE_*`.
    pub stage_ns: [u64; 4],
    /// Name of the implementation that produced this sample and its version.
    pub producer: [u8; 32],
    /// Source file name.
    pub name: [u8; TEXT_LEN],
    /// Error text for [`Kind::Error`].
    pub error: [u8; TEXT_LEN],
}

impl Default for FrameHeader {
    fn default() -> Self {
        Self {
            sequence: 0,
            frame: 0,
            capture_ns: 0,
            arrival_ns: 0,
            shape: [0; 4],
            kind: Kind::Data as u32,
            version: VERSION,
            backlog: 0,
            batch: 0,
            stage_ns: [0; 4],
            producer: [0; 32],
            name: [0; TEXT_LEN],
            error: [0; TEXT_LEN],
        }
    }
}

/// Writes `s` into a fixed buffer, cut at a char boundary.
pub fn put_text<const N: usize>(dst: &mut [u8; N], s: &str) {
    let mut end = s.len().min(N);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    dst.fill(0);
    dst[..end].copy_from_slice(&s.as_bytes()[..end]);
}

pub fn get_text(src: &[u8]) -> String {
    let end = src.iter().position(|b| *b == 0).unwrap_or(src.len());
    String::from_utf8_lossy(&src[..end]).into_owned()
}

impl FrameHeader {
    pub fn kind(&self) -> Option<Kind> {
        Kind::from_u32(self.kind)
    }

    pub fn name(&self) -> String {
        get_text(&self.name)
    }

    pub fn error(&self) -> String {
        get_text(&self.error)
    }

    pub fn producer(&self) -> String {
        get_text(&self.producer)
    }
}

/// What the LSTM stage publishes per frame: the network output and the absolute pose
/// (KITTI 3 x 4 row-major, f64 so that the sink writes exactly what `vo-infer` writes).
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("DeepVoPoseMsgV1")]
pub struct PoseMsg {
    /// `[rx, ry, rz, tx, ty, tz]`; zeros for the first frame.
    pub relative: [f32; 6],
    pub absolute: [f64; 12],
}

/// Service names of one daemon.
#[derive(Clone, Debug)]
pub struct Names {
    pub prefix: String,
}

impl Names {
    pub fn new(id: &str) -> Self {
        Self {
            prefix: format!("deepvo/{id}"),
        }
    }

    pub fn link(&self, link: &str) -> String {
        format!("{}/{link}", self.prefix)
    }

    pub fn wake(&self, link: &str) -> String {
        format!("{}/{link}/wake", self.prefix)
    }

    pub fn ready(&self, link: &str) -> String {
        format!("{}/{link}/ready", self.prefix)
    }
}

pub const FRAMES: &str = "frames";
pub const FEATURES: &str = "features";
pub const POSES: &str = "poses";

/// Nanoseconds since the Unix epoch.
pub fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}
