//! The path so far as strips of at most [`STRIP`] points: each frame re-logs only the strip
//! it extends (the viewer shows every strip's latest value), so a run of days logs O(1) per
//! frame instead of the whole path.

/// Points per strip; consecutive strips share their end point so the line has no gaps.
pub const STRIP: usize = 256;

#[derive(Default)]
pub struct Trajectory {
    /// Strips before the current one.
    done: usize,
    current: Vec<[f32; 3]>,
}

impl Trajectory {
    /// Adds a position; returns the index of the strip it extends and that strip's points.
    pub fn push(&mut self, p: [f32; 3]) -> (usize, &[[f32; 3]]) {
        if self.current.len() == STRIP {
            let last = *self.current.last().expect("a full strip has points");
            self.current.clear();
            self.current.push(last);
            self.done += 1;
        }
        self.current.push(p);
        (self.done, &self.current)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strips_are_bounded_and_joined() {
        let mut t = Trajectory::default();
        let mut strips: Vec<Vec<[f32; 3]>> = Vec::new();
        for i in 0..(2 * STRIP + 10) {
            let (k, pts) = t.push([i as f32, 0.0, 0.0]);
            assert!(pts.len() <= STRIP);
            if k == strips.len() {
                strips.push(Vec::new());
            }
            strips[k] = pts.to_vec();
        }
        assert_eq!(strips.len(), 3);
        // Joined: each strip starts where the last one ended, and every point is somewhere.
        for w in strips.windows(2) {
            assert_eq!(w[0].last(), w[1].first());
        }
        let mut all: Vec<f32> = strips.iter().flatten().map(|p| p[0]).collect();
        all.dedup();
        assert_eq!(all, (0..(2 * STRIP + 10)).map(|i| i as f32).collect::<Vec<_>>());
    }
}
