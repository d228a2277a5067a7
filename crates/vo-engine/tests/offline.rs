//! The offline path (decoding ahead, the LSTM over chunks of pairs) gives the numbers of the
//! frame-by-frame stream, bit for bit, for every implementation, over more frames than a chunk
//! (with a partial last chunk); a file that cannot be decoded stops it with the file's name.

use vo_engine::offline::{CHUNK, Offline, infer};
use vo_engine::{CnnImpl, DeepVo, LstmImpl, Stream};
use vo_io::model::{ModelConfig, ModelDir, Preset};
use vo_io::tensors::StoreAs;
use vo_synth::{Drive, SynthConfig};

#[test]
fn chunks_equal_the_frame_by_frame_stream() {
    let d = tempfile::tempdir().unwrap();
    let frames = 2 * CHUNK + 5;
    let drive = Drive::generate(SynthConfig {
        width: 192,
        height: 64,
        frames,
        seed: 9,
    })
    .unwrap();
    drive.write_sequence(&d.path().join("seq"), 2, &|| {}).unwrap();
    let cfg = ModelConfig::new(Preset::Paper, 64, 128, 24);
    let mdir = d.path().join("model");
    ModelDir::write(&mdir, &cfg, &DeepVo::init_tensors(&cfg, 3, true), StoreAs::F32).unwrap();
    let images = vo_io::dataset::list_images(&d.path().join("seq/image_2")).unwrap();
    for &cnn in CnnImpl::ALL {
        if let Some(feature) = cnn.missing() {
            vo_testkit::cpu_lacks(&format!("offline::{cnn}"), feature);
            continue;
        }
        for &lstm in LstmImpl::ALL {
            let model = DeepVo::load(&mdir).unwrap();
            let mut dec = model.decoder().unwrap();
            let mut stream = Stream::new(
                cnn.build(model.encoder.clone()).unwrap(),
                lstm.build(model.lstm.clone()).unwrap(),
                1,
            );
            let mut frame = vec![0.0; cfg.frame_size().unwrap().frame_len()];
            let want: Vec<_> = images
                .iter()
                .map(|p| {
                    dec.decode_file(p, &mut frame).unwrap();
                    stream.push(&frame).unwrap()
                })
                .collect();
            let run = Offline {
                images: &images,
                threads: 2,
                cnn,
                lstm,
            };
            let calls = std::sync::atomic::AtomicUsize::new(0);
            let got = infer(model, &run, &|| {
                calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            })
            .unwrap();
            assert_eq!(calls.into_inner(), frames, "progress once per frame");
            assert_eq!(
                got.poses,
                want.iter().map(|s| s.pose).collect::<Vec<_>>(),
                "{cnn} {lstm}"
            );
            assert_eq!(
                got.relative,
                want[1..].iter().map(|s| s.relative).collect::<Vec<_>>(),
                "{cnn} {lstm}"
            );
            assert_eq!(got.profile.pairs, frames - 1);
        }
    }
}

#[test]
fn a_bad_file_names_itself() {
    let d = tempfile::tempdir().unwrap();
    let drive = Drive::generate(SynthConfig {
        width: 192,
        height: 64,
        frames: 6,
        seed: 1,
    })
    .unwrap();
    let seq = d.path().join("seq");
    drive.write_sequence(&seq, 2, &|| {}).unwrap();
    let images = vo_io::dataset::list_images(&seq.join("image_2")).unwrap();
    std::fs::write(&images[3], b"not a png").unwrap();
    let cfg = ModelConfig::new(Preset::Paper, 64, 128, 8);
    let mdir = d.path().join("model");
    ModelDir::write(&mdir, &cfg, &DeepVo::init_tensors(&cfg, 3, true), StoreAs::F32).unwrap();
    let run = Offline {
        images: &images,
        threads: 2,
        cnn: CnnImpl::default(),
        lstm: LstmImpl::default(),
    };
    let e = infer(DeepVo::load(&mdir).unwrap(), &run, &|| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains(&images[3].display().to_string()), "{e}");
}
