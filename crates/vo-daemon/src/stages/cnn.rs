//! CNN: pairs each good frame with the previous good one of its camera and publishes the
//! conv6 feature, computed straight into the loaned sample. The first good frame of a camera
//! yields an empty feature (there is no pair yet). A bad frame is passed on as an error and
//! does not break the pairing: the next good frame pairs with the last good one.
//!
//! When a second frame is already waiting behind the one taken (a backlog), the two pairs are
//! computed at once, one per core, each encoder on one thread (they share the weights), where
//! that is faster on this CPU than one pair at a time on both (timed at start,
//! [`vo_engine::apart`]): a core taken for a while by the LSTM stage then delays one pair, not
//! both. The features are the same bits either way.

use super::{CONNECT_TIMEOUT, pass_on, send_marker};
use crate::contract::{FrameHeader, Kind, Link, Names, Stage};
use crate::link::{Input, Node, Output};
use crate::stage_cli::CnnArgs;
use anyhow::{Result, anyhow, bail};
use std::sync::Mutex;
use std::time::{Duration, Instant};
use vo_engine::PairEncoder;
use vo_engine::Pairing;

struct Cnn {
    /// One encoder per thread; the first also computes a lone pair on all threads.
    encoders: Vec<Mutex<Box<dyn PairEncoder>>>,
    name: &'static str,
    threads: usize,
    shape: [u32; 4],
    out: Output<f32>,
    /// A camera's last frames: its pair before last is still there while the next is
    /// computed beside it.
    pairings: Vec<Pairing>,
    frame_len: usize,
}

/// A received frame sample (its payload is the decoded frame).
type FrameSample = iceoryx2::sample::Sample<iceoryx2::service::ipc::Service, [f32], FrameHeader>;

pub fn run(node: &Node, names: &Names, args: &CnnArgs) -> Result<()> {
    let (mut s, mut input) = Cnn::open(node, names, args)?;
    let mut waiting = None;
    loop {
        let Some(sample) = waiting
            .take()
            .map_or_else(|| input.next(Duration::from_millis(100)), |w| Ok(Some(w)))?
        else {
            continue;
        };
        let mut hdr: FrameHeader = *sample.user_header();
        let cam = s.camera(&hdr)?;
        match hdr.kind() {
            Some(Kind::Data) => waiting = s.data(&mut input, sample, hdr, cam)?,
            Some(Kind::Context) => {
                s.pairings[cam].set_context(sample.payload(), hdr.frame)?;
            }
            Some(k @ (Kind::Error | Kind::End)) => {
                drop(sample);
                hdr.stamp(Stage::Cnn, s.name, 0);
                if pass_on(&s.out, hdr, k)? {
                    return Ok(());
                }
            }
            None => return Err(anyhow!("frame {}: unknown sample kind {}", hdr.frame, hdr.kind)),
        }
    }
}

impl Cnn {
    /// Loads the encoder (forked when two pairs apart are faster) and opens the links.
    fn open(node: &Node, names: &Names, args: &CnnArgs) -> Result<(Cnn, Input<f32>)> {
        let (config, encoder) = vo_engine::load_encoder(&args.model)?;
        let cnn = args.implementation.unwrap_or_default().build(encoder)?;
        let (c, h, w) = cnn.feature_shape();
        tracing::info!(
            "cnn: {} on {}x{} → conv6 {c}x{h}x{w}, {} threads",
            cnn.name(),
            config.width,
            config.height,
            args.threads
        );
        let input = Input::<f32>::open(node, names, Link::Frames)?;
        let out = Output::<f32>::open(node, names, Link::Features, cnn.feature_len())?;
        out.wait_ready(node, CONNECT_TIMEOUT)?;
        let frame_len = cnn.input_len() / 2;
        let mut encoders = vec![cnn];
        while encoders.len() < args.threads.clamp(1, 2) {
            encoders.push(encoders[0].fork());
        }
        let name = encoders[0].name();
        let mut encoders: Vec<_> = encoders.into_iter().map(Mutex::new).collect();
        if encoders.len() > 1 && !vo_engine::apart::choose(&encoders, args.threads)? {
            encoders.truncate(1);
        }
        let s = Cnn {
            name,
            encoders,
            threads: args.threads,
            shape: [c as u32, h as u32, w as u32, 0],
            out,
            pairings: Vec::new(),
            frame_len,
        };
        Ok((s, input))
    }

    /// A good frame: a marker for a camera's first, else its pair's feature — two pairs at
    /// once when the next sample waiting pairs too. Returns the sample taken and not used.
    fn data(
        &mut self,
        input: &mut Input<f32>,
        sample: FrameSample,
        mut hdr: FrameHeader,
        cam: usize,
    ) -> Result<Option<FrameSample>> {
        let t0 = Instant::now();
        if !self.pairings[cam].has_prev() {
            self.pairings[cam].push(sample.payload(), hdr.frame)?;
            hdr.shape = [0; 4];
            hdr.stamp(Stage::Cnn, self.name, t0.elapsed().as_nanos() as u64);
            send_marker(&self.out, hdr)?;
            return Ok(None);
        }
        self.pairings[cam].push(sample.payload(), hdr.frame)?;
        drop(sample);
        let next = if self.encoders.len() > 1 {
            input.next(Duration::ZERO)?
        } else {
            None
        };
        match next {
            Some(n) if self.pairs_with(n.user_header()) => {
                let h2: FrameHeader = *n.user_header();
                let cam2 = self.camera(&h2)?;
                self.pairings[cam2].push(n.payload(), h2.frame)?;
                drop(n);
                self.two([hdr, h2], [cam, cam2], t0)?;
                Ok(None)
            }
            n => {
                self.one(hdr, cam, t0)?;
                Ok(n)
            }
        }
    }

    /// The frame's camera, with a pairing for it.
    fn camera(&mut self, hdr: &FrameHeader) -> Result<usize> {
        let cam = hdr.camera as usize;
        if cam >= crate::contract::MAX_CAMERAS {
            bail!("frame {}: camera index {cam} out of range", hdr.frame);
        }
        if self.pairings.len() <= cam {
            let fl = self.frame_len;
            self.pairings.resize_with(cam + 1, || Pairing::new(fl));
        }
        Ok(cam)
    }

    /// A good frame that makes a pair at once.
    fn pairs_with(&self, hdr: &FrameHeader) -> bool {
        hdr.kind() == Some(Kind::Data) && self.pairings.get(hdr.camera as usize).is_some_and(Pairing::has_prev)
    }

    /// Camera `cam`'s last pair on all threads.
    fn one(&mut self, mut hdr: FrameHeader, cam: usize, t0: Instant) -> Result<()> {
        let mut o = self
            .out
            .publisher
            .loan_slice(self.out_len())
            .map_err(|e| anyhow!("loan on features: {e:?}"))?;
        let mut enc = self.encoders[0].lock().expect("encoder");
        let pair = self.pairings[cam].pair(0).expect("a pair just pushed");
        enc.encode(pair, o.payload_mut(), self.threads)?;
        hdr.shape = self.shape;
        hdr.stamp(Stage::Cnn, self.name, t0.elapsed().as_nanos() as u64);
        *o.user_header_mut() = hdr;
        o.send().map_err(|e| anyhow!("send on features: {e:?}"))?;
        self.out.notify();
        Ok(())
    }

    /// Camera `cam`'s pair before `cam2`'s frame came and `cam2`'s last pair at once, one
    /// encoder and thread each; published in their order.
    fn two(&mut self, mut hdrs: [FrameHeader; 2], [cam, cam2]: [usize; 2], t0: Instant) -> Result<()> {
        let len = self.out_len();
        let loan = || {
            self.out
                .publisher
                .loan_slice(len)
                .map_err(|e| anyhow!("loan on features: {e:?}"))
        };
        let mut outs = [loan()?, loan()?];
        {
            // Samples stay on this thread; their payloads go to the workers.
            let [a, b] = &mut outs;
            let first = self.pairings[cam].pair(usize::from(cam == cam2));
            let pairs = [first, self.pairings[cam2].pair(0)].map(|p| p.expect("pairs just pushed"));
            vo_engine::encode_apart(&self.encoders, &pairs, vec![a.payload_mut(), b.payload_mut()])?;
        }
        let ns = t0.elapsed().as_nanos() as u64;
        for (mut o, hdr) in outs.into_iter().zip(hdrs.iter_mut()) {
            hdr.shape = self.shape;
            hdr.stamp(Stage::Cnn, self.name, ns);
            *o.user_header_mut() = *hdr;
            o.send().map_err(|e| anyhow!("send on features: {e:?}"))?;
        }
        tracing::debug!("cnn: frames {} and {} at once", hdrs[0].frame, hdrs[1].frame);
        self.out.notify();
        Ok(())
    }

    fn out_len(&self) -> usize {
        self.shape[..3].iter().map(|v| *v as usize).product()
    }
}
