//! Checks on the real data in `../shared/data` (KITTI ground truth, a KITTI 06 clip).
//! Without the folder (a user's clone has none) each test says it skipped; under CI it fails.

use std::path::PathBuf;
use vo_io::frame::{FrameDecoder, FrameSize, Normalization, stack_pair};
use vo_io::geometry::{PoseVector, integrate, relative_poses};
use vo_io::poses::read_kitti;

fn shared_data() -> Option<PathBuf> {
    vo_testkit::shared_data("vo-io shared_data")
}

#[test]
fn relative_then_integrate_reproduces_every_kitti_sequence() {
    let Some(data) = shared_data() else { return };
    let mut checked = 0;
    for seq in 0..=10 {
        let path = data.join(format!("kitti-poses/poses/{seq:02}.txt"));
        let gt = read_kitti(&path).unwrap().poses;
        let rel = relative_poses(&gt);
        let back = integrate(gt[0], &rel);
        let worst = gt.iter().zip(&back).map(|(a, b)| a.max_abs_diff(b)).fold(0.0, f64::max);
        println!("{seq:02}: {} poses, max |Δ| = {worst:.3e}", gt.len());
        assert!(worst < 1e-9, "sequence {seq:02}: {worst}");
        // Through the 6-vector the network learns: rotations are re-orthonormalised by the
        // Euler round trip, so the file's 1e-7 print precision bounds the drift per step.
        let vecs: Vec<PoseVector> = rel.iter().map(PoseVector::from_se3).collect();
        let re = vecs
            .iter()
            .zip(&rel)
            .map(|(v, r)| v.to_se3().max_abs_diff(r))
            .fold(0.0, f64::max);
        assert!(re < 1e-6, "sequence {seq:02}: 6-vector round trip {re}");
        checked += 1;
    }
    assert_eq!(checked, 11);
}

#[test]
fn decodes_the_kitti06_clip_into_a_stacked_pair() {
    let Some(data) = shared_data() else { return };
    let clip = data.join("kitti06-clip");
    let seq = vo_io::dataset::SequenceDir::open(&clip, None).unwrap();
    assert_eq!(seq.len(), 51);
    assert_eq!(seq.poses.as_ref().unwrap().len(), 51);
    assert_eq!(seq.calib.as_ref().unwrap().intrinsics().unwrap().0, 707.0912);

    let size = FrameSize::new(640, 192).unwrap();
    let norm = Normalization::new([0.5, 0.45, 0.4], [0.25, 0.5, 1.0]).unwrap();
    let mut dec = FrameDecoder::new(size, norm);
    let (mut a, mut b) = (vec![0.0; size.frame_len()], vec![0.0; size.frame_len()]);
    let info = dec.decode_file(&seq.images[0], &mut a).unwrap();
    assert_eq!(
        (info.width, info.height, info.channels, info.bit_depth),
        (1226, 370, 1, 8)
    );
    dec.decode_file(&seq.images[1], &mut b).unwrap();
    let mut pair = vec![0.0; size.pair_len()];
    stack_pair(&a, &b, &mut pair).unwrap();

    // Independent reference: raw grey bytes and a direct 2-D triangle filter in f64.
    let raw = image::open(&seq.images[0]).unwrap().to_luma8();
    let (sw, sh) = (raw.width() as usize, raw.height() as usize);
    for &(pixel, known) in KNOWN_RAW {
        assert_eq!(
            raw.get_pixel(pixel.0, pixel.1).0[0],
            known,
            "raw pixel {pixel:?} differs from Pillow's"
        );
    }
    let reference = |ox: usize, oy: usize| -> f64 {
        let (rx, ry) = (sw as f64 / 640.0, sh as f64 / 192.0);
        let (cx, cy) = ((ox as f64 + 0.5) * rx, (oy as f64 + 0.5) * ry);
        let (mut acc, mut wsum) = (0.0, 0.0);
        for y in 0..sh {
            let wy = (1.0 - ((y as f64 + 0.5 - cy) / ry).abs()).max(0.0);
            if wy == 0.0 {
                continue;
            }
            for x in 0..sw {
                let wx = (1.0 - ((x as f64 + 0.5 - cx) / rx).abs()).max(0.0);
                acc += wx * wy * raw.get_pixel(x as u32, y as u32).0[0] as f64;
                wsum += wx * wy;
            }
        }
        acc / wsum / 255.0
    };
    let plane = size.pixels();
    for &(ox, oy) in &[(0, 0), (320, 96), (639, 191), (17, 150), (500, 3)] {
        let p = reference(ox, oy);
        for c in 0..3 {
            let expect = (p - norm.mean[c] as f64) / norm.std[c] as f64;
            let got = pair[c * plane + oy * 640 + ox] as f64;
            assert!(
                (got - expect).abs() < 2e-5,
                "pixel ({ox},{oy}) channel {c}: {got} vs {expect}"
            );
        }
        // Second frame in channels 3..6.
        assert_eq!(pair[3 * plane + oy * 640 + ox], b[oy * 640 + ox]);
    }
}

/// Raw grey values of 000000.png as Pillow reads them (an independent PNG decoder).
const KNOWN_RAW: &[((u32, u32), u8)] = &[
    ((0, 0), 128),
    ((613, 185), 86),
    ((1225, 369), 122),
    ((100, 200), 27),
    ((1000, 50), 255),
];
