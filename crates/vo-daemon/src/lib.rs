//! The multi-process DeepVO pipeline: decode, CNN and LSTM as separate processes passing
//! tensors over iceoryx2 shared memory, and the daemon that runs them on camera directories.
//!
//! - [`contract`]: the one service contract (names, the `#[repr(C)]` header, payloads, stages).
//! - [`link`]: lossless iceoryx2 channels with the ready handshake, per-user iceoryx2 files.
//! - [`stage_cli`]: the typed command line of each stage; [`stages`]: the stage processes
//!   (decode with its [`stages::watch`]er, cnn, lstm).
//! - [`supervisor`] (`vo-daemon run`): spawn, sink ([`sink`]), restart, swap; [`resume`] and
//!   [`durable`]: what survives a crash; [`lock`]: one daemon per output.
//! - [`runtime`] and [`control`]: the private runtime directory, status files and swap
//!   requests; [`records`]: the event log and status as shared serde types.
//! - [`demo`]: the first-run demo on a synthetic drive.

pub mod camera;
pub mod contract;
pub mod control;
#[cfg(feature = "demo")]
pub mod demo;
pub mod durable;
pub mod http;
pub mod impls;
pub mod link;
pub mod lock;
pub mod metrics;
pub mod process;
pub mod records;
pub mod resume;
pub mod ros2;
pub mod runtime;
pub mod sink;
pub mod stage_cli;
pub mod stages;
pub mod supervisor;
pub mod termination;
pub mod trust;
