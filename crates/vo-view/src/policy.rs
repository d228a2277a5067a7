/// What a frame does when the thumbnail thread is busy.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FramePolicy {
    /// Skip it (live streams: the pose path never waits).
    DropWhenBusy,
    /// Wait for the thread (offline runs: every frame gets its thumbnail).
    Wait,
}
