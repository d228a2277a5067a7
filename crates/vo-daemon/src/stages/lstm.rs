//! LSTM: the stateful pose regressor, one state per camera. Publishes the 6-vector and the
//! absolute pose (f64, chained exactly as `vo-infer` chains it), after saving the state of
//! that frame (`lstm/<frame>.json` in the camera's state folder), so a restart continues from
//! the last frame the sink wrote.
//!
//! While decode reports files waiting behind a frame ([`FrameHeader::backlog`]), up to
//! `--max-batch` features are collected and computed together: the first layer's weights,
//! nearly all of the model, are then read once per batch instead of once per frame, which
//! leaves more of the cores to the CNN when the pipeline runs behind the camera. A batch may
//! hold frames of several cameras (decode takes them round robin), each continuing its own
//! camera's state. The numbers are the same bit for bit
//! ([`vo_lstm::PoseRegressor::interleaved_each`]); a frame with nothing behind it is answered
//! at once.

use super::decode::read_resume;
use super::{CONNECT_TIMEOUT, pass_on};
use crate::contract::{FrameHeader, Kind, Link, Names, PoseMsg, Stage};
use crate::durable::{LstmSnapshot, StateDir};
use crate::link::{Input, Node, Output};
use crate::stage_cli::LstmArgs;
use anyhow::{Context, Result, anyhow, bail};
use std::time::{Duration, Instant};
use vo_io::Se3;
use vo_lstm::{LstmState, PoseRegressor};

/// Longest wait for the rest of an announced batch before answering the frames held.
const BATCH_WAIT: Duration = Duration::from_secs(2);

/// One camera's stream: its state and pose, and where they are saved.
struct Track {
    dir: StateDir,
    state: LstmState,
    pose: Se3,
}

impl Track {
    /// Continues where `resume.json` says: the state saved after the context frame, or a zero
    /// state at the pose the daemon recovered when that state was damaged.
    fn open(lstm: &dyn PoseRegressor, dir: StateDir) -> Result<Self> {
        let r = read_resume(&dir)?;
        std::fs::create_dir_all(dir.lstm()).with_context(|| format!("cannot create {}", dir.lstm().display()))?;
        let mut t = Track {
            state: lstm.zero_state(),
            pose: Se3::IDENTITY,
            dir,
        };
        if let Some(bits) = r.fresh_lstm_at {
            t.pose = Se3::from_kitti_row(&bits.map(f64::from_bits));
        } else if let Some(f) = r.context {
            let p = t.dir.lstm_snapshot(f);
            let snap: LstmSnapshot = serde_json::from_slice(
                &std::fs::read(&p).with_context(|| format!("cannot resume: no LSTM state {}", p.display()))?,
            )
            .with_context(|| format!("{} is not an LSTM state", p.display()))?;
            lstm.check_state(&snap.state)?;
            t.pose = snap.pose();
            t.state = snap.state;
            tracing::info!("lstm: resumed from the state after frame {f}");
        }
        Ok(t)
    }
}

/// Features waiting to be computed together, with their headers (cameras mixed).
#[derive(Default)]
struct Batch {
    headers: Vec<FrameHeader>,
    features: Vec<f32>,
    since: Option<Instant>,
}

struct Lstm<'a> {
    lstm: &'a dyn PoseRegressor,
    name: &'static str,
    threads: usize,
    out: Output<PoseMsg>,
    tracks: Vec<Track>,
}

pub fn run(node: &Node, names: &Names, args: &LstmArgs) -> Result<()> {
    let imp = args.implementation.unwrap_or_default();
    let (_, lstm) = vo_engine::load_lstm(&args.model)?;
    let lstm = imp.build(lstm)?;
    let tracks = args
        .state_dirs
        .iter()
        .map(|d| Track::open(lstm.as_ref(), StateDir { path: d.clone() }))
        .collect::<Result<Vec<_>>>()?;
    let mut input = Input::<f32>::open(node, names, Link::Features)?;
    let out = Output::<PoseMsg>::open(node, names, Link::Poses, 1)?;
    out.wait_ready(node, CONNECT_TIMEOUT)?;
    let mut s = Lstm {
        lstm: lstm.as_ref(),
        name: imp.name(),
        threads: args.threads,
        out,
        tracks,
    };
    let max_batch = args.max_batch as usize;
    let mut batch = Batch::default();
    loop {
        let Some(sample) = input.next(Duration::from_millis(100))? else {
            // Upstream went quiet with frames announced: answer what we have.
            if batch.since.is_some_and(|t| t.elapsed() > BATCH_WAIT) {
                s.flush(&mut batch)?;
            }
            continue;
        };
        let mut hdr = *sample.user_header();
        if hdr.camera as usize >= s.tracks.len() {
            bail!(
                "frame {}: camera {} but {} state folders",
                hdr.frame,
                hdr.camera,
                s.tracks.len()
            );
        }
        match hdr.kind() {
            Some(Kind::Data) if !sample.payload().is_empty() => {
                if batch.headers.is_empty() {
                    batch.since = Some(Instant::now());
                }
                batch.features.extend_from_slice(sample.payload());
                batch.headers.push(hdr);
                drop(sample);
                if hdr.backlog == 0 || batch.headers.len() >= max_batch {
                    s.flush(&mut batch)?;
                }
            }
            Some(Kind::Data) => {
                // The first good frame of a stream: no pair yet, the pose stays.
                drop(sample);
                s.flush(&mut batch)?;
                hdr.batch = 1;
                let t = &s.tracks[hdr.camera as usize];
                let (pose, state) = (t.pose, t.state.clone());
                s.publish(hdr, [0.0; 6], &pose, &state)?;
            }
            Some(k @ (Kind::Error | Kind::End)) => {
                drop(sample);
                s.flush(&mut batch)?;
                hdr.stamp(Stage::Lstm, s.name, 0);
                if pass_on(&s.out, hdr, k)? {
                    return Ok(());
                }
            }
            Some(Kind::Context) | None => {
                return Err(anyhow!("frame {}: unexpected sample kind {}", hdr.frame, hdr.kind));
            }
        }
    }
}

impl Lstm<'_> {
    /// Computes the held frames together and publishes each.
    fn flush(&mut self, batch: &mut Batch) -> Result<()> {
        let k = batch.headers.len();
        if k == 0 {
            return Ok(());
        }
        let t0 = Instant::now();
        // The batch's cameras; their states move out for the call and back after it.
        let mut cams: Vec<usize> = batch.headers.iter().map(|h| h.camera as usize).collect();
        cams.sort_unstable();
        cams.dedup();
        let tracks: Vec<usize> = batch
            .headers
            .iter()
            .map(|h| cams.binary_search(&(h.camera as usize)).expect("listed"))
            .collect();
        let mut states: Vec<LstmState> = cams
            .iter()
            .map(|c| std::mem::take(&mut self.tracks[*c].state))
            .collect();
        let mut steps = Vec::with_capacity(k);
        let res = self
            .lstm
            .interleaved_each(&batch.features, &tracks, &mut states, self.threads, &mut |_, st, v| {
                steps.push((st.clone(), v))
            });
        for (c, st) in cams.iter().zip(states) {
            self.tracks[*c].state = st;
        }
        res?;
        let per_frame = t0.elapsed().as_nanos() as u64 / k as u64;
        for (mut hdr, (st, v)) in batch.headers.drain(..).zip(steps) {
            let t = &mut self.tracks[hdr.camera as usize];
            t.pose = vo_engine::next_pose(&t.pose, &v);
            let pose = t.pose;
            hdr.batch = k as u32;
            hdr.stamp(Stage::Lstm, self.name, per_frame);
            self.publish(hdr, v, &pose, &st)?;
        }
        batch.features.clear();
        batch.since = None;
        if k > 1 {
            tracing::debug!("lstm: {k} frames of {} camera(s) in one batch", cams.len());
        }
        Ok(())
    }

    /// Emits one pose: the state snapshot first (durable), then the sample.
    fn publish(&self, mut hdr: FrameHeader, relative: [f32; 6], pose: &Se3, state: &LstmState) -> Result<()> {
        let dir = &self.tracks[hdr.camera as usize].dir;
        let snap = LstmSnapshot::new(hdr.frame, state, pose);
        crate::runtime::write_atomic(&dir.lstm_snapshot(hdr.frame), &serde_json::to_vec(&snap)?)?;
        let mut o = self
            .out
            .publisher
            .loan_slice(1)
            .map_err(|e| anyhow!("loan on poses: {e:?}"))?;
        o.payload_mut()[0] = PoseMsg {
            relative,
            absolute: pose.to_kitti_row(),
        };
        if hdr.producer(Stage::Lstm).is_empty() {
            hdr.stamp(Stage::Lstm, self.name, 0);
        }
        hdr.shape = [1, 0, 0, 0];
        *o.user_header_mut() = hdr;
        o.send().map_err(|e| anyhow!("send on poses: {e:?}"))?;
        self.out.notify();
        Ok(())
    }
}
