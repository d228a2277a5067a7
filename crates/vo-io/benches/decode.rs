//! Frame decoding time, split into the image crate's PNG/JPEG decode and our resample +
//! normalisation: `cargo bench -p vo-io --bench decode -- IMAGE_DIR [WIDTHxHEIGHT] [REPS]`
//! (defaults 608x184, 5). Prints the median ms per frame of each part over the folder.

use std::path::{Path, PathBuf};
use std::time::Instant;
use vo_io::frame::{DecodeLimits, FrameDecoder, FrameSize, Normalization};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    let Some(dir) = args.first().map(PathBuf::from) else {
        eprintln!("usage: decode IMAGE_DIR [WIDTHxHEIGHT] [REPS]");
        return;
    };
    let (w, h) = args
        .get(1)
        .map_or("608x184", |s| s.as_str())
        .split_once('x')
        .expect("WxH");
    let size = FrameSize::any(w.parse().expect("width"), h.parse().expect("height")).expect("size");
    let reps: usize = args.get(2).map_or(5, |s| s.parse().expect("reps"));
    let files = vo_io::dataset::list_images(&dir).expect("image folder");
    let bytes: Vec<(PathBuf, Vec<u8>)> = files
        .iter()
        .map(|p| (p.clone(), std::fs::read(p).expect("read")))
        .collect();
    let mut dec = FrameDecoder::new(size, Normalization::new([0.45; 3], [0.25; 3]).unwrap());
    let limits = DecodeLimits::default();
    let mut out = vec![0.0f32; size.frame_len()];
    let per_frame = |f: &mut dyn FnMut(&Path, &[u8])| {
        let v: Vec<f64> = (0..reps)
            .map(|_| {
                let t = Instant::now();
                bytes.iter().for_each(|(p, b)| f(p, b));
                t.elapsed().as_secs_f64() * 1e3 / bytes.len() as f64
            })
            .collect();
        median(v)
    };
    let image = per_frame(&mut |p, b| drop(limits.decode(p, b).expect("decode")));
    let whole = per_frame(&mut |p, b| {
        dec.decode_bytes(p, b, &mut out).expect("decode");
    });
    println!("{}", vo_testkit::cpu_model());
    println!(
        "{} files -> {size}: whole {whole:.2} ms per frame = image crate {image:.2} + resample and normalise {:.2}",
        bytes.len(),
        whole - image
    );
}
