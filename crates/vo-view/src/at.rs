/// When something is logged: its frame index, and the capture time where one is known.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct At {
    pub frame: u64,
    pub capture_ns: Option<u64>,
}

impl At {
    pub fn frame(frame: u64) -> Self {
        Self {
            frame,
            capture_ns: None,
        }
    }
}
