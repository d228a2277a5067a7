//! AMX: the tile unit for `kernels/bf16/tiled`, `TDPBF16PS` on eight 16 x 64-byte tiles
//! (C in tmm0-3, A in tmm4-5, B in tmm6-7). Stable Rust has no AMX intrinsics, so the tile
//! instructions are `asm!`, here only.
//!
//! SAFETY story: a [`Tiles`] exists only where [`unusable`] returned `None` (the CPU has
//! AMX-TILE and AMX-BF16, and Linux granted this process the tile state); it configures the
//! tiles when made and releases them when dropped, on one thread (it is not `Send`), so the tile
//! registers are its own while it lives: nothing else in this program touches them (the
//! compiler never allocates them). Every tile load and store stays inside the slices a
//! [`TileRef`] or an [`Accumulators`] checked.
//!
//! Written on CPUs without AMX: the blocking above it is tested on every CPU with the unit's
//! twin in plain Rust, and this file against that twin in an emulator
//! (`tools/check/amx_bochs`: Bochs's Sapphire Rapids, bit for bit); on silicon only where the
//! tests find AMX.

use crate::kernels::bf16::tiled::{Accumulators, T, TileRef, TileUnit};
use std::arch::asm;
use std::marker::PhantomData;
use std::sync::OnceLock;

/// What the tiles lack here (a feature's name), or `None` where they can be used (asked
/// once per process).
pub(crate) fn unusable() -> Option<&'static str> {
    static WHY: OnceLock<Option<String>> = OnceLock::new();
    WHY.get_or_init(|| {
        // SAFETY: CPUID leaf 7 exists on every x86_64 CPU this code targets. (Safe to call
        // from Rust 1.94 on; the workspace's MSRV needs the block.)
        #[allow(unused_unsafe)]
        let edx = unsafe { std::arch::x86_64::__cpuid_count(7, 0) }.edx;
        if edx & (1 << 24) == 0 || edx & (1 << 22) == 0 {
            return Some("AMX-TILE and AMX-BF16".into());
        }
        // arch_prctl(ARCH_REQ_XCOMP_PERM, XFEATURE_XTILEDATA): Linux hands the tile state
        // only to a process that asks for it (for all its threads). It refuses with ENOSPC
        // while a thread's signal stack is too small for it (std sizes its own from
        // AT_MINSIGSTKSZ, which counts the tiles), EINVAL where the kernel has no AMX.
        let ret: isize;
        // SAFETY: a plain system call; `syscall` clobbers rcx and r11.
        unsafe {
            asm!("syscall", inlateout("rax") 158isize => ret, in("rdi") 0x1023usize, in("rsi") 18usize,
                 lateout("rcx") _, lateout("r11") _, options(nostack));
        }
        (ret != 0).then(|| format!("the AMX tile state (Linux refused it: arch_prctl returned {ret})"))
    })
    .as_deref()
}

/// The configured tiles of one thread.
pub(crate) struct Tiles {
    _one_thread: PhantomData<*const ()>,
}

impl Tiles {
    /// Every tile 16 rows of 64 bytes (palette 1).
    ///
    /// # Safety
    /// [`unusable`] returned `None`.
    pub(crate) unsafe fn new() -> Self {
        let mut cfg = [0u8; 64];
        cfg[0] = 1;
        for t in 0..8 {
            cfg[16 + 2 * t..18 + 2 * t].copy_from_slice(&(4 * T as u16).to_le_bytes());
            cfg[48 + t] = T as u8;
        }
        // SAFETY: the CPU has the tiles and the process may use them (the caller's
        // promise); LDTILECFG reads the 64 bytes of `cfg`.
        unsafe { asm!("ldtilecfg [{cfg}]", cfg = in(reg) cfg.as_ptr(), options(nostack, readonly)) };
        Self {
            _one_thread: PhantomData,
        }
    }
}

impl Drop for Tiles {
    fn drop(&mut self) {
        // SAFETY: the tiles were configured by `new`; releasing them ends their use here.
        unsafe { asm!("tilerelease", options(nostack, nomem)) };
    }
}

impl TileUnit for Tiles {
    fn zero(&mut self) {
        // SAFETY: the tiles are configured (see the module doc).
        unsafe {
            asm!(
                "tilezero tmm0",
                "tilezero tmm1",
                "tilezero tmm2",
                "tilezero tmm3",
                options(nostack, nomem)
            );
        }
    }

    fn step(&mut self, a: [TileRef<'_>; 2], b: [TileRef<'_>; 2]) {
        let [(a0, sa0), (a1, sa1)] = a.map(|t| t.parts());
        let [(b0, sb0), (b1, sb1)] = b.map(|t| t.parts());
        // SAFETY: each load reads 16 rows of 64 bytes at its tile's stride, inside the slice
        // its TileRef checked; the tiles are configured.
        unsafe {
            asm!(
                "tileloadd tmm4, [{a0} + {sa0}*1]",
                "tileloadd tmm5, [{a1} + {sa1}*1]",
                "tileloadd tmm6, [{b0} + {sb0}*1]",
                "tileloadd tmm7, [{b1} + {sb1}*1]",
                "tdpbf16ps tmm0, tmm4, tmm6",
                "tdpbf16ps tmm1, tmm4, tmm7",
                "tdpbf16ps tmm2, tmm5, tmm6",
                "tdpbf16ps tmm3, tmm5, tmm7",
                a0 = in(reg) a0, sa0 = in(reg) 4 * sa0,
                a1 = in(reg) a1, sa1 = in(reg) 4 * sa1,
                b0 = in(reg) b0, sb0 = in(reg) 4 * sb0,
                b1 = in(reg) b1, sb1 = in(reg) 4 * sb1,
                options(nostack, readonly),
            );
        }
    }

    fn store(&mut self, c: &mut Accumulators) {
        let [c0, c1, c2, c3] = c.each_mut().map(|t| t.as_mut_ptr());
        // SAFETY: each store writes 16 rows of 64 bytes, one whole [f32; 256]; the tiles
        // are configured.
        unsafe {
            asm!(
                "tilestored [{c0} + {s}*1], tmm0",
                "tilestored [{c1} + {s}*1], tmm1",
                "tilestored [{c2} + {s}*1], tmm2",
                "tilestored [{c3} + {s}*1], tmm3",
                c0 = in(reg) c0, c1 = in(reg) c1, c2 = in(reg) c2, c3 = in(reg) c3,
                s = in(reg) 4 * T,
                options(nostack),
            );
        }
    }
}
