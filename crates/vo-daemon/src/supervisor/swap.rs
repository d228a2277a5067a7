//! Swap requests: taken from the control folder, checked before anything drains, applied to
//! the next generation and confirmed once the new implementation is ready.

use super::Supervisor;
use crate::contract::Stage;
use crate::impls::Impls;
use crate::records::SwapOutcome;

/// A swap asked for and checked, waiting for its stage to start on it.
#[derive(Clone, Debug)]
pub struct PendingSwap {
    /// The request's id (its file name in the control folder).
    pub request: String,
    pub stage: Stage,
    pub implementation: String,
    /// Every stage's implementation once this swap (and those queued before it) is done.
    pub impls: Impls,
}

/// Longest implementation name or error kept in a swap's record (PATH_MAX): a request
/// naming 600 KB must not grow the status file past what its readers take.
const MAX_TEXT: usize = 4096;
/// Swap records kept in the status file (the newest).
const MAX_RECORDS: usize = 64;

fn cut(mut s: String) -> String {
    if s.len() > MAX_TEXT {
        let mut end = MAX_TEXT;
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        s.truncate(end);
        s.push('…');
    }
    s
}

impl PendingSwap {
    fn outcome(&self, error: Option<String>) -> SwapOutcome {
        SwapOutcome {
            request: self.request.clone(),
            stage: Some(self.stage),
            implementation: self.implementation.clone(),
            error,
        }
    }
}

impl Supervisor<'_> {
    /// Valid requests join `swaps`; refused ones are answered at once. True if any joined.
    pub(super) fn take_swaps(&mut self, swaps: &mut Vec<PendingSwap>) -> bool {
        let mut any = false;
        for (request, parsed) in self.dir.take_requests() {
            let base = swaps.last().map_or(&self.impls, |s| &s.impls).clone();
            let asked = parsed.as_ref().ok().map(|r| r.stage);
            let checked = parsed.and_then(|r| base.with(r.stage, &r.implementation).map(|i| (r, i)));
            match checked {
                Ok((r, impls)) if r.implementation.len() <= MAX_TEXT => {
                    tracing::info!("swap {} → {} requested ({request})", r.stage, r.implementation);
                    swaps.push(PendingSwap {
                        request,
                        stage: r.stage,
                        implementation: r.implementation,
                        impls,
                    });
                    any = true;
                }
                Ok(_) => self.refuse(request, asked, format!("an implementation name over {MAX_TEXT} bytes")),
                Err(why) => self.refuse(request, asked, why),
            }
        }
        any
    }

    fn refuse(&mut self, request: String, stage: Option<Stage>, why: String) {
        let why = cut(why);
        tracing::error!("swap request {request} refused: {why}");
        self.metrics.swap(stage, "refused");
        self.record(SwapOutcome {
            request,
            stage,
            implementation: String::new(),
            error: Some(why),
        });
    }

    /// Keeps `o` among the newest [`MAX_RECORDS`] outcomes.
    fn record(&mut self, o: SwapOutcome) {
        self.swaps.push(o);
        if self.swaps.len() > MAX_RECORDS {
            self.swaps.remove(0);
        }
    }

    /// The next generation runs the drained-for swaps; each is confirmed once its stage is ready.
    pub(super) fn apply(&mut self, swaps: Vec<PendingSwap>) {
        for s in swaps {
            tracing::info!("swap: {} → {}", s.stage, s.implementation);
            self.impls = s.impls.clone();
            self.unconfirmed.push(s);
        }
    }

    /// `stage` is connected: its unconfirmed swap is done.
    pub(super) fn confirm(&mut self, stage: Stage) {
        if let Some(pos) = self.unconfirmed.iter().position(|s| s.stage == stage) {
            let s = self.unconfirmed.remove(pos);
            tracing::info!("swap: {} now runs {}", s.stage, s.implementation);
            self.metrics.swap(Some(s.stage), "done");
            self.record(s.outcome(None));
        }
    }

    /// `stage` did not start on its swap: the swap fails, the previous implementation goes on.
    /// False when no swap of `stage` was waiting.
    pub(super) fn fail_swap(&mut self, stage: Stage, what: &str) -> bool {
        let Some(pos) = self.unconfirmed.iter().position(|s| s.stage == stage) else {
            return false;
        };
        let s = self.unconfirmed.remove(pos);
        let back = self.previous_impls(stage);
        let err = cut(format!("{what}; {stage} stays on {}", back.name(stage)));
        tracing::error!("swap to {} failed: {err}", s.implementation);
        self.metrics.swap(Some(stage), "failed");
        self.record(s.outcome(Some(err)));
        self.impls = back;
        true
    }

    /// The implementations before the unconfirmed swap of `stage`.
    fn previous_impls(&self, stage: Stage) -> Impls {
        let confirmed_or_start = self
            .swaps
            .iter()
            .rev()
            .find(|o| o.stage == Some(stage) && o.error.is_none())
            .map(|o| o.implementation.clone())
            .unwrap_or_else(|| self.opt.impls.name(stage));
        self.impls
            .with(stage, &confirmed_or_start)
            .unwrap_or_else(|_| self.impls.clone())
    }
}
