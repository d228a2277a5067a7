// Bare-metal payload (run.sh): vo-cnn's own tile unit (kernels/x86_64/amx/mod.rs) against
// its own tile model (kernels/generic/tmul.rs), then the whole tiled GEMM (kernels/bf16/tiled)
// on each, the crate's files included (gen/, made by run.sh). `std` paths the files use are
// core's and alloc's here, `thread_local!` a plain static (one CPU, no threads); the heap is a
// bump allocator. `unusable` is never called: there is no OS to ask for the tile state (boot.S
// set XCR0).
#![no_std]
#![allow(dead_code, unused_imports, clippy::all)]
extern crate alloc;

/// One thread: a `thread_local!` static is a plain one.
macro_rules! thread_local {
    ($(#[$m:meta])* static $name:ident: $t:ty = const { $init:expr };) => {
        static $name: crate::shim::Local<$t> = crate::shim::Local($init);
    };
}

mod std {
    pub use core::{arch, cell, marker, ops};
    pub mod sync {
        pub use crate::shim::OnceLock;
    }
}

mod shim {
    pub struct OnceLock<T>(core::cell::UnsafeCell<Option<T>>);
    unsafe impl<T> Sync for OnceLock<T> {}
    pub struct Local<T>(pub T);
    unsafe impl<T> Sync for Local<T> {}
    impl<V> Local<core::cell::RefCell<V>> {
        pub fn with_borrow_mut<R>(&self, f: impl FnOnce(&mut V) -> R) -> R {
            f(&mut self.0.borrow_mut())
        }
    }
    impl<T> OnceLock<T> {
        pub const fn new() -> Self {
            Self(core::cell::UnsafeCell::new(None))
        }
        pub fn get_or_init(&self, f: impl FnOnce() -> T) -> &T {
            unsafe { (*self.0.get()).get_or_insert_with(f) }
        }
    }
}

struct Bump;
static mut HEAP: [u8; 1 << 23] = [0; 1 << 23];
static mut TOP: usize = 0;
unsafe impl core::alloc::GlobalAlloc for Bump {
    unsafe fn alloc(&self, l: core::alloc::Layout) -> *mut u8 {
        unsafe {
            let at = (TOP + l.align() - 1) & !(l.align() - 1);
            TOP = at + l.size();
            (&raw mut HEAP as *mut u8).add(at)
        }
    }
    unsafe fn dealloc(&self, _: *mut u8, _: core::alloc::Layout) {}
}
#[global_allocator]
static A: Bump = Bump;

pub mod kernels {
    pub mod bf16 {
        mod operands {
            use alloc::vec::Vec;
            include!("gen/bf16_operands.rs");
        }
        pub use operands::{PackedA16, PairsB, round, widen};
        pub mod tiled {
            use crate::std;
            use alloc::vec::Vec;
            mod unit {
                include!("gen/bf16_tiled_unit.rs");
            }
            include!("gen/bf16_tiled_mod.rs");
        }
    }
    pub mod generic {
        pub mod tmul {
            include!("gen/generic_tmul.rs");
        }
    }
    pub mod amx {
        use crate::std;
        use alloc::format;
        use alloc::string::String;
        include!("gen/x86_64_amx_mod.rs");
    }
}

use kernels::amx::Tiles;
use kernels::bf16::tiled::{Accumulators, T, TileRef, TileUnit, gemm};
use kernels::bf16::{PackedA16, PairsB};
use kernels::generic::tmul::TileModel;

fn out(s: &str) {
    for b in s.bytes() {
        unsafe { core::arch::asm!("out dx, al", in("dx") 0xe9u16, in("al") b) };
    }
}
fn num(mut n: u64) {
    let mut b = [0u8; 20];
    let mut i = b.len();
    loop {
        i -= 1;
        b[i] = b'0' + (n % 10) as u8;
        n /= 10;
        if n == 0 {
            break;
        }
    }
    out(core::str::from_utf8(&b[i..]).unwrap());
}

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    /// A normal bf16 pair, each over 2^-8 .. 2^8 of either sign.
    fn pair(&mut self) -> u32 {
        let mut h = || {
            let r = self.next();
            (((r >> 20) & 1) << 15 | (119 + r % 16) << 7 | (r >> 8) & 0x7f) as u32
        };
        h() | h() << 16
    }
}

static mut ABUF: [[u32; T * 40]; 2] = [[0; T * 40]; 2];
static mut BBUF: [[u32; T * T]; 2] = [[0; T * T]; 2];
static mut GOT: Accumulators = [[0.0; T * T]; 4];
static mut WANT: Accumulators = [[0.0; T * T]; 4];

#[unsafe(no_mangle)]
pub extern "C" fn main() {
    let mut rng = Rng(88172645463325252);
    let (abuf, bbuf) = unsafe { (&mut *&raw mut ABUF, &mut *&raw mut BBUF) };
    let (got, want) = unsafe { (&mut *&raw mut GOT, &mut *&raw mut WANT) };
    let (mut same, mut all, mut bad) = (0u64, 0u64, 0u64);
    for trial in 0..40usize {
        let sa = 16 + (trial % 5) * 6;
        // SAFETY: the boot code enabled the tiles in XCR0 (no OS to ask).
        let mut unit = unsafe { Tiles::new() };
        let mut model = TileModel::new();
        unit.zero();
        model.zero();
        for _ in 0..1 + trial % 3 {
            for v in abuf.iter_mut().flatten().chain(bbuf.iter_mut().flatten()) {
                *v = rng.pair();
            }
            let a = [TileRef::new(&abuf[0][3..], sa), TileRef::new(&abuf[1], T)];
            let b = [TileRef::new(&bbuf[0], T), TileRef::new(&bbuf[1], T)];
            unit.step(a, b);
            model.step(a, b);
        }
        unit.store(got);
        model.store(want);
        drop(unit);
        let ok = got
            .iter()
            .flatten()
            .zip(want.iter().flatten())
            .filter(|(g, w)| g.to_bits() == w.to_bits())
            .count() as u64;
        same += ok;
        all += (4 * T * T) as u64;
        bad += u64::from(ok != (4 * T * T) as u64);
    }
    out("vo-cnn Tiles (AMX) vs TileModel: ");
    num(same);
    out(" of ");
    num(all);
    out(" outputs bit-equal; trials with a difference: ");
    num(bad);
    out("\n");
    let (same, all) = whole_gemms(&mut rng);
    out("vo-cnn tiled GEMM on Tiles (AMX) vs on TileModel: ");
    num(same);
    out(" of ");
    num(all);
    out(" outputs bit-equal; trials with a difference: ");
    num(u64::from(same != all));
    out("\n");
}

/// The tiled GEMM on both units over shapes across its edges (conv1's 147 pairs, tails
/// everywhere, whole blocks, A read in place at 256 pairs a row), some rows and all.
fn whole_gemms(rng: &mut Rng) -> (u64, u64) {
    use alloc::vec::Vec;
    let (mut same, mut all) = (0u64, 0u64);
    for (m, k, n, lo) in [
        (64, 294, 64, 0),
        (45, 77, 50, 7),
        (32, 64, 32, 0),
        (128, 512, 40, 33),
        (1, 1, 1, 0),
    ] {
        let mut value = || ((rng.next() >> 40) as f32 / (1u64 << 24) as f32) * 4.0 - 2.0;
        let a: Vec<f32> = (0..m * k).map(|_| value()).collect();
        let pa = PackedA16::new(&a, m, k);
        let kp = k.div_ceil(2);
        let pairs: Vec<u32> = (0..kp * n).map(|_| rng.pair()).collect();
        let rows: Vec<usize> = (0..kp).map(|p| p * n).collect();
        let b = PairsB::new(&pairs, &rows, 0, n);
        let (mut got, mut want) = (alloc::vec![f32::NAN; (m - lo) * n], alloc::vec![0.0f32; (m - lo) * n]);
        // SAFETY: the boot code enabled the tiles in XCR0.
        gemm(&mut unsafe { Tiles::new() }, &pa, lo..m, b, &mut got);
        gemm(&mut TileModel::new(), &pa, lo..m, b, &mut want);
        same += got
            .iter()
            .zip(&want)
            .filter(|(g, w)| g.to_bits() == w.to_bits())
            .count() as u64;
        all += ((m - lo) * n) as u64;
    }
    (same, all)
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    out("panic");
    if let Some(at) = info.location() {
        out(" at ");
        out(at.file());
        out(":");
        num(at.line() as u64);
    }
    out("\n");
    loop {}
}

/// The prebuilt `alloc` names the unwinder's personality; nothing unwinds here (panic=abort).
#[unsafe(no_mangle)]
pub extern "C" fn rust_eh_personality() {}
