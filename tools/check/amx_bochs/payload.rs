// Bare-metal payload (run.sh): vo-cnn's own tile unit (kernels/x86_64/amx/mod.rs) against
// its own tile model (kernels/generic/tmul.rs), the crate's files included (gen/, made by
// run.sh). `std` paths the files use are core's here; the heap only feeds `unusable`'s String,
// which is never called (there is no OS to ask for the tile state: boot.S set XCR0).
#![no_std]
#![allow(dead_code, unused_imports, clippy::all)]
extern crate alloc;

mod std {
    pub use core::{arch, cell, marker};
    pub mod sync {
        pub use crate::shim::OnceLock;
    }
}

mod shim {
    pub struct OnceLock<T>(core::cell::UnsafeCell<Option<T>>);
    unsafe impl<T> Sync for OnceLock<T> {}
    impl<T> OnceLock<T> {
        pub const fn new() -> Self { Self(core::cell::UnsafeCell::new(None)) }
        pub fn get_or_init(&self, f: impl FnOnce() -> T) -> &T {
            unsafe { (*self.0.get()).get_or_insert_with(f) }
        }
    }
}

struct Bump;
static mut HEAP: [u8; 1 << 16] = [0; 1 << 16];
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
        /// vo-cnn's `widen`.
        pub fn widen(h: u16) -> f32 {
            f32::from_bits((h as u32) << 16)
        }
        pub mod tiled {
            include!("gen/bf16_tiled_unit.rs");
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
use kernels::bf16::tiled::{Accumulators, T, TileRef, TileUnit};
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
        if n == 0 { break; }
    }
    out(core::str::from_utf8(&b[i..]).unwrap());
}

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 { self.0 ^= self.0 << 13; self.0 ^= self.0 >> 7; self.0 ^= self.0 << 17; self.0 }
    /// A normal bf16 pair, each over 2^-8 .. 2^8 of either sign.
    fn pair(&mut self) -> u32 {
        let mut h = || { let r = self.next(); (((r >> 20) & 1) << 15 | (119 + r % 16) << 7 | (r >> 8) & 0x7f) as u32 };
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
        let ok = got.iter().flatten().zip(want.iter().flatten()).filter(|(g, w)| g.to_bits() == w.to_bits()).count() as u64;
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
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    out("panic\n");
    loop {}
}
