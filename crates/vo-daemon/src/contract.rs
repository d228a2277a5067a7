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

/// Longest file name carried in a header: Linux's NAME_MAX (255 bytes) and a NUL.
pub const NAME_LEN: usize = 256;
/// Most cameras one daemon serves (a camera index past it is a corrupt header).
pub const MAX_CAMERAS: usize = 256;
/// Longest error text carried in a header (bytes, UTF-8, NUL padded; longer texts are cut).
pub const TEXT_LEN: usize = 256;
/// Bytes of each stage's implementation name in [`FrameHeader::producers`].
pub const PRODUCER_LEN: usize = 32;
/// Contract version; a stage built against another cannot open the services (the header's
/// type name carries it).
pub const VERSION: u32 = 5;
/// Samples a subscriber may queue before its publisher blocks. Two keep every stage fed (the
/// CNN's second waiting frame, the LSTM's batch build up as they arrive) while few frames of a
/// flooding camera queue ahead of a live one (4 gave a live camera 3x its latency alone
/// beside a 1000-file backlog, 2 gives 2.2-2.4x; `--bench cameras`).
pub const LINK_BUFFER: usize = 2;
/// Most frames the LSTM stage computes in one batch (see [`FrameHeader::backlog`]).
pub const MAX_BATCH: usize = 4;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum Kind {
    Data = 0,
    Error = 1,
    End = 2,
    /// On resume: the last frame posed before the restart, sent again only so that the CNN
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

/// Why a file gave no frame ([`FrameHeader::error_kind`] of a [`Kind::Error`] sample).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum ErrorKind {
    /// It could not be read or decoded (corrupt, truncated, empty, not an image, too large).
    Unreadable = 1,
    /// It became complete after a later-named file was taken.
    OutOfOrder = 2,
    /// Not a frame at all: a link out of the folder, a name that is not UTF-8, a directory or
    /// FIFO named like an image.
    Skipped = 3,
    /// It was removed before it could be read.
    Vanished = 4,
}

impl ErrorKind {
    pub const ALL: [ErrorKind; 4] = [
        ErrorKind::Unreadable,
        ErrorKind::OutOfOrder,
        ErrorKind::Skipped,
        ErrorKind::Vanished,
    ];

    pub fn from_u32(v: u32) -> Option<Self> {
        Self::ALL.into_iter().find(|k| *k as u32 == v)
    }

    /// The name in event records and metrics labels.
    pub fn name(self) -> &'static str {
        match self {
            ErrorKind::Unreadable => "unreadable",
            ErrorKind::OutOfOrder => "out_of_order",
            ErrorKind::Skipped => "skipped",
            ErrorKind::Vanished => "vanished",
        }
    }
}

/// The three stages, in stream order; also the index of each in [`FrameHeader::stage_ns`] and
/// [`FrameHeader::producers`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Stage {
    Decode = 0,
    Cnn = 1,
    Lstm = 2,
}

impl Stage {
    pub const ALL: [Stage; 3] = [Stage::Decode, Stage::Cnn, Stage::Lstm];

    pub fn name(self) -> &'static str {
        match self {
            Stage::Decode => "decode",
            Stage::Cnn => "cnn",
            Stage::Lstm => "lstm",
        }
    }

    pub fn index(self) -> usize {
        self as usize
    }
}

impl std::fmt::Display for Stage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Stage {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Stage::ALL
            .into_iter()
            .find(|st| st.name() == s)
            .ok_or_else(|| format!("unknown stage {s:?} (decode, cnn or lstm)"))
    }
}

/// The user header of every sample on every link.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("DeepVoFrameHeaderV5")]
pub struct FrameHeader {
    /// Identifies the daemon run; frames of another run are refused.
    pub sequence: u64,
    /// Index of the frame in its camera's capture order (0, 1, ...), counting bad files too.
    pub frame: u64,
    /// Capture time (ns since the Unix epoch): the file's modification time.
    pub capture_ns: u64,
    /// When decode saw the complete file (ns since the Unix epoch).
    pub arrival_ns: u64,
    /// Tensor shape of the payload (unused dimensions 0), e.g. `[3, H, W, 0]`; on `features`
    /// conv6's `[C, H/64, W/64, 0]` as the loaded encoder computes it.
    pub shape: [u32; 4],
    /// [`Kind`] as u32.
    pub kind: u32,
    /// Contract [`VERSION`].
    pub version: u32,
    /// Which camera of the daemon the frame is from (0 with one camera).
    pub camera: u32,
    /// Complete files that were waiting behind this one when decode took it. While it is
    /// above 0 more frames are on their way, so the LSTM stage may wait for them and compute
    /// up to `--max-batch` ([`MAX_BATCH`]) together (one pass over its weights); at 0 it
    /// answers at once.
    pub backlog: u32,
    /// Frames the LSTM stage computed together with this one (1: alone).
    pub batch: u32,
    /// [`ErrorKind`] as u32 for [`Kind::Error`] (0 otherwise).
    pub error_kind: u32,
    /// Time each stage spent on this frame (ns), indexed by [`Stage::index`].
    pub stage_ns: [u64; 4],
    /// Each stage's implementation name, indexed by [`Stage::index`] (each stage writes its
    /// own; the event log records all three per frame).
    pub producers: [[u8; PRODUCER_LEN]; 3],
    /// Source file name.
    pub name: [u8; NAME_LEN],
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
            camera: 0,
            backlog: 0,
            batch: 0,
            error_kind: 0,
            stage_ns: [0; 4],
            producers: [[0; PRODUCER_LEN]; 3],
            name: [0; NAME_LEN],
            error: [0; TEXT_LEN],
        }
    }
}

/// Writes `s` into a fixed buffer, cut at a char boundary.
pub fn put_text<const N: usize>(dst: &mut [u8; N], s: &str) {
    let mut end = s.len().min(N - 1);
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

    pub fn error_kind(&self) -> Option<ErrorKind> {
        ErrorKind::from_u32(self.error_kind)
    }

    pub fn producer(&self, stage: Stage) -> String {
        get_text(&self.producers[stage.index()])
    }

    /// Records that `stage` ran implementation `name` on this sample, and for how long.
    pub fn stamp(&mut self, stage: Stage, name: &str, ns: u64) {
        put_text(&mut self.producers[stage.index()], name);
        self.stage_ns[stage.index()] = ns;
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

/// The links between the stages, in stream order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Link {
    /// decode → cnn: one normalised CHW frame.
    Frames,
    /// cnn → lstm: conv6 flattened.
    Features,
    /// lstm → sink: [`PoseMsg`].
    Poses,
}

impl Link {
    pub fn name(self) -> &'static str {
        match self {
            Link::Frames => "frames",
            Link::Features => "features",
            Link::Poses => "poses",
        }
    }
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

    pub fn link(&self, link: Link) -> String {
        format!("{}/{}", self.prefix, link.name())
    }

    pub fn wake(&self, link: Link) -> String {
        format!("{}/{}/wake", self.prefix, link.name())
    }

    pub fn ready(&self, link: Link) -> String {
        format!("{}/{}/ready", self.prefix, link.name())
    }
}

/// Nanoseconds since the Unix epoch.
pub fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_fields_cut_at_a_char_boundary_and_keep_a_nul() {
        let mut b = [0u8; 8];
        put_text(&mut b, "abcdéfgh");
        assert_eq!(get_text(&b), "abcdéf");
        put_text(&mut b, "abcdefé");
        assert_eq!(get_text(&b), "abcdef", "é does not fit whole");
        let long = "x".repeat(255);
        let mut n = [0u8; NAME_LEN];
        put_text(&mut n, &long);
        assert_eq!(get_text(&n), long, "a NAME_MAX file name fits");
    }
}
