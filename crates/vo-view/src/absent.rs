//! The view in a build without rerun: the same API, and nothing can open one.

use crate::{At, FramePolicy, ViewError, ViewTarget};
use std::convert::Infallible;
use std::path::Path;
use vo_io::Se3;

pub struct Viewer {
    never: Infallible,
}

impl Viewer {
    pub fn open(_: &ViewTarget, _: &'static str, _: Option<FramePolicy>) -> Result<Self, ViewError> {
        Err(ViewError::NotBuilt)
    }

    pub fn target(&self) -> &ViewTarget {
        match self.never {}
    }

    pub fn pose(&self, _: &str, _: At, _: &Se3) -> Result<(), ViewError> {
        match self.never {}
    }

    pub fn frame(&self, _: &str, _: At, _: &Path) {
        match self.never {}
    }

    pub fn timing(&self, _: &str, _: At, _: &str, _: f64) -> Result<(), ViewError> {
        match self.never {}
    }

    pub fn reference(&self, _: &str, _: &[Se3]) -> Result<(), ViewError> {
        match self.never {}
    }

    pub fn finish(self) -> Result<u64, ViewError> {
        match self.never {}
    }
}
