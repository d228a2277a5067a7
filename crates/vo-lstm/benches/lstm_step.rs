//! LSTM step time, every weight format next to onnxruntime's LSTM on the same weights, same
//! run: `cargo bench -p vo-lstm --bench lstm_step -- [SIZES] [THREADS]`, e.g.
//! `-- 608x184,1280x384 1,2` (the defaults). Hidden 1000, two layers, conv6 features of the
//! paper's CNN at each frame size. Prints ms per step and the weight bytes read per second, for
//! one frame at a time, batches of 4 (the LSTM stage's queued frames) and of 16 (`vo-infer`'s
//! chunks); onnxruntime gets the same frames as one sequence. Each ratio to onnxruntime.

use std::path::Path;
use std::process::Command;
use std::time::Instant;
use vo_io::model::{ModelConfig, ModelDir, Preset};
use vo_io::rng::SplitMix64;
use vo_io::tensors::{StoreAs, TensorMap};
use vo_lstm::{PoseLstm, PoseRegressor, f16};

const HIDDEN: usize = 1000;
const REPS: usize = 10;

/// conv6's output (1024 channels, height and width each divided by 64, rounded up).
fn feature_len(w: usize, h: usize) -> usize {
    1024 * h.div_ceil(64) * w.div_ceil(64)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Median ms per step over batches of `k` frames, and GB/s of weights read (`inputs`, the
/// layers' input matrices, once per batch; the recurrent ones once per step).
fn time(m: &dyn PoseRegressor, inputs: usize, k: usize, threads: usize) -> (f64, f64) {
    let x: Vec<f32> = (0..k * m.input_len()).map(|i| (i as f32 * 0.01).sin()).collect();
    let mut st = m.zero_state();
    m.seq(&x, k, &mut st, threads).unwrap();
    let ms = median(
        (0..REPS)
            .map(|_| {
                let t0 = Instant::now();
                m.seq(&x, k, &mut st, threads).unwrap();
                t0.elapsed().as_secs_f64() * 1e3 / k as f64
            })
            .collect(),
    );
    let bytes = inputs + k * (m.weight_bytes() - inputs);
    (ms, bytes as f64 / (ms * k as f64) / 1e6)
}

/// onnxruntime's ms per step over `k` frames in one call, if the oracle Python is there.
fn ort(py: &Path, dir: &Path, threads: usize, k: usize) -> Option<f64> {
    let script = vo_testkit::root().join("tools/crosscheck/deepvo_onnx.py");
    let o = Command::new(py)
        .arg(script)
        .args(["lstm-bench".as_ref(), dir.as_os_str()])
        .args([threads.to_string(), k.to_string(), REPS.to_string()])
        .output()
        .ok()?;
    let text = String::from_utf8_lossy(&o.stdout);
    let line = text.lines().find(|l| l.starts_with("ort lstm"))?;
    line.split_whitespace()
        .skip_while(|w| *w != "median")
        .nth(1)?
        .parse()
        .ok()
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    let sizes = args.first().map_or("608x184,1280x384", |s| s.as_str()).to_owned();
    let threads: Vec<usize> = args
        .get(1)
        .map_or("1,2", |s| s.as_str())
        .split(',')
        .map(|t| t.parse().expect("threads"))
        .collect();
    println!("{}", vo_testkit::cpu_model());
    let py = vo_testkit::python_with("lstm bench: onnxruntime", "onnx, onnxruntime, safetensors");
    println!("| size | impl | threads | batch | ms/step | GB/s | ort ms/step | ours/ort |");
    println!("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |");
    for size in sizes.split(',') {
        let (w, h) = size.split_once('x').expect("WxH");
        let (w, h): (usize, usize) = (w.parse().unwrap(), h.parse().unwrap());
        let input = feature_len(w, h);
        let mut t = TensorMap::new("random");
        PoseLstm::init_tensors(&mut t, input, HIDDEN, 2, &mut SplitMix64::new(1));
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("lstm-bench-{size}"));
        // Written and read back, so the weights sit where a loaded model's do (huge pages).
        ModelDir::write(&dir, &ModelConfig::new(Preset::Paper, h, w, HIDDEN), &t, StoreAs::F32).unwrap();
        drop(t);
        let mut t = vo_io::tensors::read_safetensors(&dir.join("model.safetensors")).unwrap();
        let f32m = PoseLstm::from_tensors(&mut t, input, HIDDEN, 2).unwrap();
        drop(t);
        let f16m = f32m.to_weights::<f16>().unwrap();
        let impls: [&dyn PoseRegressor; 2] = [&f32m, &f16m];
        for &th in &threads {
            for k in [1, 4, 16] {
                let peer = py.as_deref().and_then(|p| ort(p, &dir, th, k));
                for m in impls {
                    // Per layer 4H x (input + H) weights: W_ih of both layers is input + H of the
                    // input + 3H columns.
                    let inputs = m.weight_bytes() * (input + HIDDEN) / (input + 3 * HIDDEN);
                    let (ms, gbs) = time(m, inputs, k, th);
                    let (o, r) = peer.map_or(("-".into(), "-".into()), |o| {
                        (format!("{o:.2}"), format!("{:.2}", ms / o))
                    });
                    println!(
                        "| {size} | {} | {th} | {k} | {ms:.2} | {gbs:.1} | {o} | {r} |",
                        m.format()
                    );
                }
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
