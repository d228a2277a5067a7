//! The restart policy: what a stage's death leads to.

use super::{StageDied, Supervisor};
use anyhow::{Result, bail};
use std::time::{Duration, Instant};

/// More stage crashes than this within [`RESTART_WINDOW`] and the daemon gives up.
const MAX_RESTARTS: usize = 20;
const RESTART_WINDOW: Duration = Duration::from_secs(600);

impl Supervisor<'_> {
    /// A stage died: fall back from a swap that failed to start, or restart after a crash.
    /// A stage that never started on the implementation the daemon began with is fatal.
    pub(super) fn after_death(&mut self, died: StageDied) -> Result<()> {
        if !died.ready {
            if self.fail_swap(died.stage, &died.to_string()) {
                return Ok(());
            }
            bail!("stage {} failed to start: {}", died.stage, died.what);
        }
        let now = Instant::now();
        self.restarts.retain(|t| now.duration_since(*t) < RESTART_WINDOW);
        if self.restarts.len() >= MAX_RESTARTS {
            bail!("{died}; {MAX_RESTARTS} restarts within {RESTART_WINDOW:?}: giving up");
        }
        self.restarts.push(now);
        self.metrics.restart();
        tracing::warn!(
            "{died}; restarting the stages ({}/{MAX_RESTARTS}) and replaying the frames in flight",
            self.restarts.len()
        );
        Ok(())
    }
}
