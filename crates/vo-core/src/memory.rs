//! Where large weight buffers live: on 2 MB pages. Weights are streamed once per frame (the
//! LSTM's 0.5 GB, the CNN's packed panels), and with 4 KB pages a page walk every 4 KB costs
//! as much as the reading (measured on the LSTM step, batch 4, one thread: 16.9 → 11.7 ms).
//! The kernel only honours the advice for memory not touched yet, so it is given where a
//! buffer is allocated: the tensor loader's, the CNN's packed weights, the f16 LSTM's.

// The C library's, declared here so this crate needs no libc binding.
#[cfg(target_os = "linux")]
unsafe extern "C" {
    fn madvise(addr: *mut std::ffi::c_void, len: usize, advice: i32) -> i32;
}
#[cfg(target_os = "linux")]
const MADV_HUGEPAGE: i32 = 14;

/// Asks the kernel for 2 MB pages under `buf`, which must not have been touched yet (a fresh
/// zeroed allocation is not: the allocator maps it lazily).
pub fn advise_huge_pages<T>(buf: &mut [T]) {
    #[cfg(target_os = "linux")]
    {
        const HUGE: usize = 2 << 20;
        let (start, len) = (buf.as_mut_ptr() as usize, std::mem::size_of_val(buf));
        let first = start.div_ceil(HUGE) * HUGE;
        let end = (start + len) / HUGE * HUGE;
        if end > first {
            // SAFETY: advice on pages inside our own allocation; it changes no contents.
            unsafe { madvise(first as *mut std::ffi::c_void, end - first, MADV_HUGEPAGE) };
        }
    }
    let _ = buf;
}

/// An empty `Vec` with room for `n` values, its memory advised onto huge pages.
pub fn huge_vec<T>(n: usize) -> Vec<T> {
    let mut v: Vec<T> = Vec::with_capacity(n);
    let spare = v.spare_capacity_mut();
    // SAFETY: only the address range is used (for the advice); nothing is read.
    advise_huge_pages(unsafe { std::slice::from_raw_parts_mut(spare.as_mut_ptr(), spare.len()) });
    v
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_huge_vec_is_an_ordinary_empty_vec() {
        let mut v = super::huge_vec::<u32>(3_000_000);
        assert!(v.is_empty() && v.capacity() >= 3_000_000);
        v.extend(0..3_000_000);
        assert_eq!(v[2_999_999], 2_999_999);
        assert!(super::huge_vec::<f32>(0).is_empty());
    }
}
