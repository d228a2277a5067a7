//! The packed GEMM against faer on the shapes of the encoder's layers (one thread): GFLOP/s of
//! each, per ISA. `cargo bench -p vo-cnn --bench gemm`.

use std::time::Instant;
use vo_cnn::kernels::gemm::{COut, b_len};
use vo_cnn::kernels::{Epilogue, Isa, PackedA, gemm, pack_b_rows};

/// GEMMs `ts` of a Winograd block: the `m x n` matrices of `c` in turn are their outputs.
fn gemms(isa: Isa, us: &[PackedA], vs: &[Vec<f32>], (m, n): (usize, usize), c: &mut [f32], ts: std::ops::Range<usize>) {
    for (t, out) in ts.zip(c.chunks_exact_mut(m * n)) {
        gemm(
            isa,
            &us[t],
            &vs[t],
            COut { data: out, n, ldc: n },
            0..us[t].panels(),
            Epilogue::None,
        );
    }
}

/// The best of `reps` timings of `f`, in seconds.
fn best(reps: usize, mut f: impl FnMut()) -> f64 {
    (0..reps)
        .map(|_| {
            let t0 = Instant::now();
            f();
            t0.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

/// 36 GEMMs with 36 different A (as a Winograd block does): the weights come from memory.
fn cold(m: usize, k: usize, n: usize) {
    let isa = Isa::selected();
    let a: Vec<f32> = (0..m * k).map(|i| (i % 7) as f32 * 0.1).collect();
    let us: Vec<PackedA> = (0..36).map(|_| PackedA::new(&a, m, k)).collect();
    let b: Vec<f32> = (0..k * n).map(|i| (i % 5) as f32 * 0.1).collect();
    let mut pb = vec![0.0; b_len(k, n)];
    pack_b_rows(&b, k, n, n, &mut pb);
    let vs: Vec<Vec<f32>> = (0..36).map(|_| pb.clone()).collect();
    let mut c = vec![0.0f32; 36 * m * n];
    let flops = 36.0 * 2.0 * (m * k * n) as f64;
    let reps = 15;
    let dt = best(reps, || gemms(isa, &us, &vs, (m, n), &mut c, 0..36));
    // The same, the 36 split between two threads.
    let dt2 = best(reps, || {
        let (lo, hi) = c.split_at_mut(18 * m * n);
        let (us, vs) = (&us, &vs);
        std::thread::scope(|s| {
            s.spawn(move || gemms(isa, us, vs, (m, n), lo, 0..18));
            s.spawn(move || gemms(isa, us, vs, (m, n), hi, 18..36));
        })
    });
    // Two threads, each with its own copy of the operands (nothing shared between cores).
    let copies: Vec<(Vec<PackedA>, Vec<Vec<f32>>)> = (0..2).map(|_| (us.clone(), vs.clone())).collect();
    let dt3 = best(reps, || {
        std::thread::scope(|s| {
            for (half, (us, vs)) in copies.iter().enumerate() {
                s.spawn(move || {
                    let mut c = vec![0.0f32; 18 * m * n];
                    gemms(isa, us, vs, (m, n), &mut c, half * 18..half * 18 + 18);
                });
            }
        })
    });
    println!(
        "  36 cold GEMMs {m}x{k}x{n}, 2 threads with private copies: {:.2} ms ({:.0} GFLOP/s)",
        dt3 * 1e3,
        flops / dt3 / 1e9
    );
    println!(
        "  36 cold GEMMs {m}x{k}x{n} (best of {reps}): {:.2} ms ({:.0} GFLOP/s), on 2 threads {:.2} ms ({:.0} GFLOP/s); weights {:.1} MB",
        dt * 1e3,
        flops / dt / 1e9,
        dt2 * 1e3,
        flops / dt2 / 1e9,
        36.0 * (m * k * 4) as f64 / 1e6,
    );
}

fn main() {
    cold(256, 512, 114);
    cold(512, 512, 30);
    cold(128, 256, 128);
    let shapes = [
        ("im2col conv2 tile", 128, 1600, 192),
        ("im2col conv4_1", 512, 4608, 192),
        ("winograd conv2 (per t)", 128, 256, 464),
        ("winograd conv3 (per t)", 256, 512, 128),
        ("winograd conv4_1 (per t)", 512, 512, 32),
        ("small, in L2", 128, 256, 128),
        ("tall k, in L2 per block", 128, 1600, 48),
    ];
    println!(
        "{}",
        std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|c| c.lines().find(|l| l.starts_with("model name")).map(str::to_owned))
            .unwrap_or_default()
    );
    for (name, m, k, n) in shapes {
        shape(name, m, k, n);
    }
}

/// One shape: GFLOP/s of the packed GEMM per ISA, of faer, and of two threads at once.
fn shape(name: &str, m: usize, k: usize, n: usize) {
    let a: Vec<f32> = (0..m * k).map(|i| (i % 7) as f32 * 0.1).collect();
    let b: Vec<f32> = (0..k * n).map(|i| (i % 5) as f32 * 0.1).collect();
    let pa = PackedA::new(&a, m, k);
    let mut pb = vec![0.0; b_len(k, n)];
    pack_b_rows(&b, k, n, n, &mut pb);
    let mut c = vec![0.0f32; m * n];
    let flops = 2.0 * (m * k * n) as f64;
    let mut line = format!("{name:>26} {m}x{k}x{n}:");
    for isa in [Isa::Generic, Isa::Avx2, Isa::Avx512]
        .into_iter()
        .filter(|i| i.available())
    {
        let reps = ((2e9 / flops) as usize).max(3);
        let t0 = Instant::now();
        for _ in 0..reps {
            gemm(
                isa,
                &pa,
                &pb,
                COut {
                    data: &mut c,
                    n,
                    ldc: n,
                },
                0..pa.panels(),
                Epilogue::None,
            );
        }
        line += &format!(
            "  {} {:.0}",
            isa.name(),
            flops * reps as f64 / t0.elapsed().as_secs_f64() / 1e9
        );
    }
    let (fa, fb) = (
        faer::MatRef::from_row_major_slice(&a, m, k),
        faer::MatRef::from_row_major_slice(&b, k, n),
    );
    let reps = ((2e9 / flops) as usize).max(3);
    let t0 = Instant::now();
    for _ in 0..reps {
        let fc = faer::MatMut::from_row_major_slice_mut(&mut c, m, n);
        faer::linalg::matmul::matmul(fc, faer::Accum::Replace, fa, fb, 1.0f32, faer::Par::Seq);
    }
    let faer_rate = flops * reps as f64 / t0.elapsed().as_secs_f64() / 1e9;
    use vo_cnn::kernels::bf16::Bf16Kernel;
    for bf in [Bf16Kernel::Avx512Bf16, Bf16Kernel::Amx]
        .into_iter()
        .filter(|k| k.available())
    {
        let (qa, qb) = (
            vo_cnn::kernels::bf16::PackedA16::new(&a, m, k),
            vo_cnn::kernels::bf16::PackedB16::new(&b, k, n),
        );
        let reps = ((2e9 / flops) as usize).max(3);
        let t0 = Instant::now();
        for _ in 0..reps {
            bf.gemm(&qa, &qb, &mut c);
        }
        line += &format!(
            "  bf16 {bf:?} {:.0}",
            flops * reps as f64 / t0.elapsed().as_secs_f64() / 1e9
        );
    }
    line += &format!("  faer {faer_rate:.0} GFLOP/s");
    // Two threads, each its own C (and the same A, B): does the machine scale?
    let isa = Isa::selected();
    let reps = ((2e9 / flops) as usize).max(3);
    let t0 = Instant::now();
    std::thread::scope(|s| {
        for _ in 0..2 {
            let (pa, pb) = (&pa, &pb);
            s.spawn(move || {
                let mut c = vec![0.0f32; m * n];
                for _ in 0..reps {
                    gemm(
                        isa,
                        pa,
                        pb,
                        COut {
                            data: &mut c,
                            n,
                            ldc: n,
                        },
                        0..pa.panels(),
                        Epilogue::None,
                    );
                }
            });
        }
    });
    line += &format!(
        "  2 threads {:.0} GFLOP/s in all",
        2.0 * flops * reps as f64 / t0.elapsed().as_secs_f64() / 1e9
    );
    println!("{line}");
}
