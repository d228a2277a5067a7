use super::*;

#[test]
fn simd_transforms_equal_the_portable_ones_to_rounding() {
    for isa in [Isa::Avx2, Isa::Avx512].into_iter().filter(|i| i.available()) {
        // 16 rows: the lowest tiles apart start at row 8 and reach row 13.
        let wp = 80;
        let plane: Vec<f32> = (0..wp * 16).map(|i| ((i * 37) % 101) as f32 / 50.0 - 1.0).collect();
        let apart: [u32; NR] = std::array::from_fn(|l| ((l % 6) * 4 + (l / 6) * 4 * wp) as u32);
        let side: [u32; NR] = std::array::from_fn(|l| (3 + 4 * l + wp) as u32);
        // The last lane's patch ends a float before the plane does: gathered.
        let mut at_end = apart;
        at_end[NR - 1] = (plane.len() - 5 * wp - 6) as u32;
        for base in [apart, side, at_end] {
            assert!(
                base.iter().all(|&b| b as usize + 5 * wp + 5 < plane.len()),
                "patches inside the plane"
            );
            let (mut a, mut b) = ([[0.0f32; NR]; 36], [[0.0f32; NR]; 36]);
            // SAFETY: every patch lies inside the 16 x 80 plane; a and b hold 36 rows of 16.
            unsafe {
                input16(Isa::Generic, &plane, wp, &base, a.as_mut_ptr().cast(), NR);
                input16(isa, &plane, wp, &base, b.as_mut_ptr().cast(), NR);
            }
            let worst = a
                .iter()
                .flatten()
                .zip(b.iter().flatten())
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f32::max);
            assert!(worst < 1e-5, "{isa:?} input: {worst}");
            let apart: [OutLane; NR] = std::array::from_fn(|l| OutLane {
                off: (l * 16) as u32,
                rows: 4 - (l % 3) as u8,
                cols: 4 - (l % 2) as u8,
            });
            let side_by_side: [OutLane; NR] = std::array::from_fn(|l| OutLane {
                off: (4 * l + 3) as u32,
                rows: 4,
                cols: 4,
            });
            check_output(isa, &a, &apart, 4);
            check_output(isa, &a, &side_by_side, 69);
        }
    }
}

/// `isa`'s output transform agrees with the portable one and writes the same positions: partial tiles apart
/// (scattered), 16 whole tiles side by side (interleaved and stored).
fn check_output(isa: Isa, a: &[[f32; NR]; 36], lanes: &[OutLane; NR], pw: usize) {
    let len = 16 * 16 + 64 + 4 * pw;
    let (mut o1, mut o2) = (vec![7.0f32; len], vec![7.0f32; len]);
    // SAFETY: each lane writes 4 x 4 at its offset with row stride pw, inside len.
    unsafe {
        output16(
            Isa::Generic,
            a.as_ptr().cast(),
            NR,
            (0.5, Activation::LeakyRelu(0.1)),
            pw,
            lanes,
            o1.as_mut_ptr(),
        );
        output16(
            isa,
            a.as_ptr().cast(),
            NR,
            (0.5, Activation::LeakyRelu(0.1)),
            pw,
            lanes,
            o2.as_mut_ptr(),
        );
    }
    let worst = o1.iter().zip(&o2).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max);
    assert!(worst < 1e-4, "{worst}");
    assert_eq!(
        o1.iter().filter(|v| **v == 7.0).count(),
        o2.iter().filter(|v| **v == 7.0).count(),
        "same positions written"
    );
}
