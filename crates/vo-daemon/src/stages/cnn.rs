//! CNN: pairs each good frame with the previous good one of its camera and publishes the
//! conv6 feature, computed straight into the loaned sample. The first good frame of a camera
//! yields an empty feature (there is no pair yet). A bad frame is passed on as an error and
//! does not break the pairing: the next good frame pairs with the last good one.

use super::{CONNECT_TIMEOUT, pass_on, send_marker};
use crate::contract::{FrameHeader, Kind, Link, Names, Stage};
use crate::link::{Input, Node, Output};
use crate::stage_cli::CnnArgs;
use anyhow::{Result, anyhow, bail};
use std::time::{Duration, Instant};
use vo_engine::Pairing;

/// More cameras than this in one daemon is a corrupt header, not a rig.
pub const MAX_CAMERAS: usize = 256;

pub fn run(node: &Node, names: &Names, args: &CnnArgs) -> Result<()> {
    let (config, encoder) = vo_engine::load_encoder(&args.model)?;
    let mut cnn = args.implementation.unwrap_or_default().build(encoder);
    let (c, h, w) = cnn.feature_shape();
    tracing::info!(
        "cnn: {} on {}x{} → conv6 {c}x{h}x{w}, {} threads",
        cnn.name(),
        config.width,
        config.height,
        args.threads
    );
    let mut input = Input::<f32>::open(node, names, Link::Frames)?;
    let out = Output::<f32>::open(node, names, Link::Features, cnn.feature_len())?;
    out.wait_ready(node, CONNECT_TIMEOUT)?;
    let frame_len = cnn.input_len() / 2;
    let mut pairings: Vec<Pairing> = Vec::new();
    loop {
        let Some(sample) = input.next(Duration::from_millis(100))? else {
            continue;
        };
        let mut hdr: FrameHeader = *sample.user_header();
        let cam = hdr.camera as usize;
        if cam >= MAX_CAMERAS {
            bail!("frame {}: camera index {cam} out of range", hdr.frame);
        }
        if pairings.len() <= cam {
            pairings.resize_with(cam + 1, || Pairing::new(frame_len));
        }
        match hdr.kind() {
            Some(Kind::Data) => {
                let t0 = Instant::now();
                let pair = pairings[cam].push(sample.payload(), hdr.frame)?;
                drop(sample);
                let Some(pair) = pair else {
                    hdr.shape = [0; 4];
                    hdr.stamp(Stage::Cnn, cnn.name(), t0.elapsed().as_nanos() as u64);
                    send_marker(&out, hdr)?;
                    continue;
                };
                let mut o = out
                    .publisher
                    .loan_slice(cnn.feature_len())
                    .map_err(|e| anyhow!("loan on features: {e:?}"))?;
                cnn.encode(pair, o.payload_mut(), args.threads)?;
                hdr.shape = [c as u32, h as u32, w as u32, 0];
                hdr.stamp(Stage::Cnn, cnn.name(), t0.elapsed().as_nanos() as u64);
                *o.user_header_mut() = hdr;
                o.send().map_err(|e| anyhow!("send on features: {e:?}"))?;
                out.notify();
            }
            Some(Kind::Context) => {
                pairings[cam].set_context(sample.payload(), hdr.frame)?;
            }
            Some(k @ (Kind::Error | Kind::End)) => {
                drop(sample);
                hdr.stamp(Stage::Cnn, cnn.name(), 0);
                if pass_on(&out, hdr, k)? {
                    return Ok(());
                }
            }
            None => return Err(anyhow!("frame {}: unknown sample kind {}", hdr.frame, hdr.kind)),
        }
    }
}
