//! Large arrays on huge pages. The engine reads its per-particle arrays at random
//! places; with 4 KiB pages a system of 10⁶ particles (over 100 MB) misses the TLB on
//! nearly every such read. On Linux the arrays are advised to the kernel as huge-page
//! memory (2 MiB pages, when transparent huge pages are enabled or on `madvise`),
//! before their first touch, so that the pages are huge from the start.

/// The huge page of x86-64 Linux; an array that spans no whole one is left alone.
const HUGE_PAGE: usize = 2 << 20;

/// `n` copies of `value`.
pub fn filled<T: Clone>(n: usize, value: T) -> Vec<T> {
    let mut v = Vec::with_capacity(n);
    advise_huge(&v);
    v.resize(n, value);
    v
}

/// The items of `items`, in order.
pub fn collected<T>(items: impl ExactSizeIterator<Item = T>) -> Vec<T> {
    let mut v = Vec::with_capacity(items.len());
    advise_huge(&v);
    v.extend(items);
    v
}

/// Advises the whole 2 MiB pages inside the capacity of `v` to be huge.
fn advise_huge<T>(v: &Vec<T>) {
    let start = v.as_ptr() as usize;
    let end = start + v.capacity() * std::mem::size_of::<T>();
    let first = start.next_multiple_of(HUGE_PAGE);
    let last = end / HUGE_PAGE * HUGE_PAGE;
    if last <= first {
        return;
    }
    #[cfg(target_os = "linux")]
    // SAFETY: the range lies inside the vector's own allocation; MADV_HUGEPAGE only
    // changes how the kernel backs those pages, never their contents or validity.
    // A refusal (huge pages disabled) leaves ordinary pages, so the result is ignored.
    unsafe {
        libc::madvise(first as *mut libc::c_void, last - first, libc::MADV_HUGEPAGE);
    }
}

/// Asks the cache for the line holding `p` without waiting for it.
#[inline(always)]
pub fn prefetch<T>(p: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch is only a hint; it never faults and reads nothing into the program.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>((p as *const T).cast());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arrays_hold_what_they_were_given() {
        let n = 3 * HUGE_PAGE / 8 + 5;
        let v = filled(n, 7u64);
        assert_eq!(v.len(), n);
        assert!(v.iter().all(|&x| x == 7));
        let w = collected((0..n).map(|i| 3 * i as u64));
        assert_eq!(w.len(), n);
        assert!(w.iter().enumerate().all(|(i, &x)| x == 3 * i as u64));
        assert_eq!(filled(0, 1u8), Vec::<u8>::new());
    }
}
