//! Where a stream continues, from what the last run left: the trajectory (what users keep) and
//! the journal beside it. Resume never duplicates or skips a pose whatever else is missing or
//! damaged; a state it cannot use is a clear error, or, where the trajectory can still go on
//! without a gap, a degraded start said in the log:
//!
//! | found | done |
//! | --- | --- |
//! | a torn last line (kill -9 mid-write) | cut, then as below |
//! | one pose fewer than the journal records (kill -9 between a frame's journal entry and its row) | the row appended from the journal |
//! | one pose more than the journal records (a state written before rows were journaled) | that pose dropped and redone |
//! | poses but no journal, or fewer/more poses than it records | refused: the trajectory was changed outside the daemon |
//! | events past the last journaled frame (kill -9 between a frame's event and its journal entry) | cut: that frame is redone, its event written once |
//! | the event log deleted (rotated) | nothing: resume does not read it |
//! | the copy of the last posed frame missing or unreadable | the next frame starts a new pair (zero motion for it) |
//! | the LSTM state of the last posed frame missing or damaged | a zero state at the last written pose |

use crate::camera::Camera;
use crate::durable::{JournalEntry, LstmSnapshot, ResumePoint, StreamIdentity};
use anyhow::{Context, Result, bail};
use std::path::Path;
use vo_io::Se3;
use vo_io::model::ModelConfig;
use vo_io::poses::PoseFormat;

/// A prepared start: the point the stages continue from and the counts so far.
#[derive(Clone, Debug, Default)]
pub struct Resumed {
    pub point: ResumePoint,
    pub poses: u64,
    pub errors: u64,
    pub context: Option<u64>,
}

/// Cuts a file after its last newline: a kill -9 during a write leaves at most a torn line.
fn repair_torn(path: &Path) -> Result<()> {
    let Ok(bytes) = std::fs::read(path) else { return Ok(()) };
    let keep = bytes.iter().rposition(|b| *b == b'\n').map_or(0, |i| i + 1);
    if keep < bytes.len() {
        tracing::warn!(
            "{}: removing a torn last line ({} bytes)",
            path.display(),
            bytes.len() - keep
        );
        truncate(path, keep as u64)?;
    }
    Ok(())
}

fn truncate(path: &Path, len: u64) -> Result<()> {
    let f = std::fs::OpenOptions::new()
        .write(true)
        .open(path)
        .with_context(|| format!("cannot repair {}", path.display()))?;
    f.set_len(len)?;
    f.sync_all()?;
    Ok(())
}

/// Pose rows of a trajectory: where each starts and ends in the file, and its text.
fn rows(path: &Path) -> Result<Vec<(usize, usize, String)>> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
    };
    let mut end = 0;
    let mut out = Vec::new();
    for line in text.split_inclusive('\n') {
        let start = end;
        end += line.len();
        let l = line.trim();
        if !l.is_empty() && !l.starts_with('#') {
            out.push((start, end, l.to_owned()));
        }
    }
    Ok(out)
}

fn journal(path: &Path) -> Result<Vec<JournalEntry>> {
    repair_torn(path)?;
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
    };
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l).with_context(|| {
                format!(
                    "{}:{}: damaged journal line; the stream cannot be continued exactly (move the trajectory and its .state folder away to start a new one)",
                    path.display(),
                    i + 1
                )
            })
        })
        .collect()
}

/// The pose of a trajectory row.
/// A written row as a camera-axes pose.
fn parse_row(cam: &Camera, row: &str) -> Result<Se3> {
    let p = match cam.format {
        PoseFormat::Kitti => vo_io::poses::parse_kitti(&cam.out, row)?.poses[0],
        PoseFormat::Tum => vo_io::poses::parse_tum(&cam.out, row)?[0].to_se3(),
    };
    Ok(cam.axes.to_camera(&p))
}

/// Checks (or records) that the output belongs to this stream.
pub fn check_identity(cam: &Camera, now: &StreamIdentity) -> Result<()> {
    let p = cam.state.identity();
    match std::fs::read(&p) {
        Ok(b) => {
            let was: StreamIdentity =
                serde_json::from_slice(&b).with_context(|| format!("{} is damaged", p.display()))?;
            if let Some(what) = was.mismatch(now) {
                bail!(
                    "{} belongs to another stream ({what}): use another --out, or move it and {} away to start a new one",
                    cam.out.display(),
                    cam.state.path.display()
                );
            }
            Ok(())
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            // A stream with poses but no identity (deleted?) could be continued by another
            // camera or model: its poses would mix two streams.
            if crate::durable::last_entry(&cam.state.journal()).is_some_and(|l| l.poses > 0) {
                bail!(
                    "{} has poses but its stream identity {} is missing: it cannot be checked that this is the same camera and model; move {} and {} away to start a new trajectory",
                    cam.out.display(),
                    p.display(),
                    cam.out.display(),
                    cam.state.path.display()
                );
            }
            crate::runtime::write_atomic(&p, &serde_json::to_vec_pretty(now)?)?;
            Ok(())
        }
        Err(e) => Err(e).with_context(|| format!("cannot read {}", p.display())),
    }
}

/// Where `cam`'s stream continues (see the module doc); writes it to `resume.json`.
pub fn prepare(cam: &Camera, config: &ModelConfig) -> Result<Resumed> {
    repair_torn(&cam.out)?;
    let rows = rows(&cam.out)?;
    let entries = journal(&cam.state.journal())?;
    let Some(last) = entries.last().cloned() else {
        if !rows.is_empty() {
            bail!(
                "{} has {} poses but no stream state ({}): it cannot be continued without repeating or skipping poses; move it away to start a new trajectory",
                cam.out.display(),
                rows.len(),
                cam.state.journal().display()
            );
        }
        let r = Resumed::default();
        write_point(cam, &r.point)?;
        return Ok(r);
    };
    let recorded = last.poses as usize;
    let mut rows = rows;
    if let Some(row) = last.row.as_ref().filter(|_| rows.len() + 1 == recorded) {
        tracing::warn!(
            "{}: appending the journaled pose of frame {} its row lacked",
            cam.out.display(),
            last.frame
        );
        let mut f = crate::runtime::open_append(&cam.out)?;
        use std::io::Write;
        writeln!(f, "{row}")
            .and_then(|_| f.sync_data())
            .with_context(|| format!("cannot write {}", cam.out.display()))?;
        let start = rows.last().map_or(0, |r| r.1);
        rows.push((start, start + row.len() + 1, row.clone()));
    }
    if rows.len() == recorded + 1 {
        tracing::warn!("{}: dropping 1 pose without a journal record", cam.out.display());
        truncate(&cam.out, rows[recorded].0 as u64)?;
    } else if rows.len() != recorded {
        bail!(
            "{} has {} poses but its journal records {recorded}: it was changed outside vo-daemon; move it and {} away to start a new trajectory",
            cam.out.display(),
            rows.len(),
            cam.state.path.display()
        );
    }
    cut_events(cam, &last)?;
    let mut point = ResumePoint {
        next_frame: last.frame + 1,
        after: Some(last.done_through().to_owned()),
        context: last.context,
        fresh_lstm_at: None,
        done_at_ns: last.at_ns,
    };
    if let Some(f) = last.context {
        check_context(
            cam,
            config,
            f,
            &mut point,
            recorded.checked_sub(1).map(|i| rows[i].2.as_str()),
        )?;
    }
    prune(cam, point.context);
    // The journal needs only its last entry from here on.
    compact(&cam.state.journal(), &last)?;
    write_point(cam, &point)?;
    tracing::info!(
        "{}: resuming after frame {} ({}), {} poses written",
        cam.name,
        last.frame,
        last.file,
        last.poses
    );
    Ok(Resumed {
        point,
        poses: last.poses,
        errors: last.errors,
        context: last.context,
    })
}

/// Cuts the event log back to the last journaled frame's event: a kill -9 between a frame's
/// event and its journal entry leaves an event for a frame that is redone.
fn cut_events(cam: &Camera, last: &JournalEntry) -> Result<()> {
    let Some(end) = last.events_end else {
        return Ok(());
    };
    let len = match std::fs::metadata(&cam.events) {
        Ok(m) => m.len(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", cam.events.display())),
    };
    if len > end {
        tracing::warn!(
            "{}: removing {} bytes of events after frame {} (its successor is redone)",
            cam.events.display(),
            len - end,
            last.frame
        );
        truncate(&cam.events, end)?;
    }
    Ok(())
}

/// Degrades the resume point where the saved context or LSTM state cannot be used.
fn check_context(
    cam: &Camera,
    config: &ModelConfig,
    f: u64,
    point: &mut ResumePoint,
    last_row: Option<&str>,
) -> Result<()> {
    let copy = cam.state.frame_copy(f);
    let mut frame = vec![0.0f32; config.frame_size()?.frame_len()];
    let decoded = std::fs::read(&copy)
        .map_err(anyhow::Error::from)
        .and_then(|b| Ok(vo_engine::model::decoder(config)?.decode_bytes(&copy, &b, &mut frame)?));
    if let Err(e) = decoded {
        tracing::warn!(
            "{}: the last posed frame's copy {} cannot be used ({e:#}): the next frame starts a new pair (zero motion for it)",
            cam.name,
            copy.display()
        );
        point.context = None;
    }
    let snap = cam.state.lstm_snapshot(f);
    let usable = std::fs::read(&snap)
        .map_err(anyhow::Error::from)
        .and_then(|b| Ok(serde_json::from_slice::<LstmSnapshot>(&b)?))
        .and_then(|s| {
            let ok = s.frame == f
                && s.state.h.len() == config.layers
                && s.state
                    .h
                    .iter()
                    .chain(&s.state.c)
                    .all(|v| v.len() == config.hidden && v.iter().all(|x| x.is_finite()));
            if ok { Ok(s) } else { bail!("it does not fit the model") }
        });
    if let Err(e) = usable {
        let row = last_row.context("a posed frame without a pose row")?;
        let pose = parse_row(cam, row)?;
        tracing::warn!(
            "{}: the LSTM state after frame {f} ({}) cannot be used ({e:#}): continuing from a zero state at the last written pose; poses after it differ from an uninterrupted run",
            cam.name,
            snap.display()
        );
        point.fresh_lstm_at = Some(pose.to_kitti_row().map(f64::to_bits));
    }
    Ok(())
}

/// Removes frame copies and LSTM snapshots other than the context's (frames that were in
/// flight are decoded and computed again).
fn prune(cam: &Camera, keep: Option<u64>) {
    for f in crate::durable::StateDir::numbered(&cam.state.frames()) {
        if Some(f) != keep {
            let _ = std::fs::remove_file(cam.state.frame_copy(f));
        }
    }
    for f in crate::durable::StateDir::numbered(&cam.state.lstm()) {
        if Some(f) != keep {
            let _ = std::fs::remove_file(cam.state.lstm_snapshot(f));
        }
    }
}

fn compact(path: &Path, last: &JournalEntry) -> Result<()> {
    let line = serde_json::to_string(last)? + "\n";
    crate::runtime::write_atomic(path, line.as_bytes())?;
    Ok(())
}

fn write_point(cam: &Camera, point: &ResumePoint) -> Result<()> {
    std::fs::create_dir_all(&cam.state.path).with_context(|| format!("cannot create {}", cam.state.path.display()))?;
    crate::runtime::write_atomic(&cam.state.resume(), &serde_json::to_vec(point)?)?;
    Ok(())
}
