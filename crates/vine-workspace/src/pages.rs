//! Mapping fresh memory in ahead of use.
//!
//! Large zeroed allocations come from the operating system as pages that
//! are mapped on first touch. An update that reads before it writes (the
//! propagation map's atomic maximum is a load, then a compare-and-swap)
//! first maps the shared zero page and then takes a second, copy-on-write
//! fault, and every such fault interrupts the process's other threads to
//! flush their TLBs. Mapping the pages in one call before the workers start
//! avoids both. (The pose bitsets are left to fault in as touched: mapping
//! them ahead was measured slower, since a one-lock set leaves a fifth of
//! its pages untouched.)

/// Have Linux map every whole page of `data` writable now, in one call,
/// instead of one or two faults per 4 KiB page as threads first touch them.
/// Advice only: where the kernel does not support it (before Linux 5.14, or
/// not Linux) the pages fault in as before and nothing changes but the
/// speed. Contents are left as they are.
pub(crate) fn populate<T>(data: &[T]) {
    #[cfg(target_os = "linux")]
    advise(data, 4096, libc::MADV_POPULATE_WRITE);
    #[cfg(not(target_os = "linux"))]
    let _ = data;
}

/// Ask Linux to back the whole 2 MiB stretches of `data` with huge pages
/// (transparent huge pages in `madvise` mode, the usual default), so that
/// random access over a set of several MiB misses the TLB far less. Advice
/// only, as [`populate`].
pub(crate) fn huge<T>(data: &[T]) {
    #[cfg(target_os = "linux")]
    advise(data, 2 << 20, libc::MADV_HUGEPAGE);
    #[cfg(not(target_os = "linux"))]
    let _ = data;
}

/// `madvise(advice)` over the whole `align`-aligned stretches of `data`
/// (`align` a multiple of the page size); nothing when there are none.
#[cfg(target_os = "linux")]
fn advise<T>(data: &[T], align: usize, advice: libc::c_int) {
    debug_assert!(align.is_multiple_of(4096), "advice is given on whole pages");
    let (start, len) = (data.as_ptr() as usize, std::mem::size_of_val(data));
    let from = start.next_multiple_of(align);
    let to = (start + len) / align * align;
    if to > from {
        // SAFETY: [from, to) lies inside the allocation of `data` (from is
        // rounded up and to down within it, and `to > from` is checked just
        // above) and is aligned to `align`, a multiple of the page size. The
        // two advices used (MADV_POPULATE_WRITE, MADV_HUGEPAGE) change how
        // and when pages are mapped, never their contents. The result is
        // only advice, so it is not read.
        unsafe { libc::madvise(from as *mut libc::c_void, to - from, advice) };
    }
}
