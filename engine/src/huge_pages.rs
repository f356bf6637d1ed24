//! A global allocator that backs large arrays with transparent huge pages (2 MiB).
//!
//! The pair and bond loops read and write their partner grains' arrays (position, velocity,
//! spin, radius, force, torque) at scattered indices while the bond streams pass through the
//! caches: with 4 KiB pages a 50 000-grain pack's grain arrays span ≈ 1 800 pages and the
//! translation misses stall the partners' loads (measured once on the bonded bench: +8% at 1
//! thread, +15% at 2 with this allocator; the uncemented bench unchanged; `docs/bond-cost-log.md`).
//! Linux gives huge pages to a mapping only where it asks for them (`madvise(MADV_HUGEPAGE)`,
//! the kernel's default `transparent_hugepage = madvise` mode) and only over whole, aligned
//! 2 MiB ranges, which `malloc` does not provide; this allocator does.
//!
//! Allocations of at least [`THRESHOLD`] bytes are mapped directly (`mmap`), 2 MiB aligned,
//! their length rounded up to a multiple of 2 MiB, and advised as huge; smaller ones go to the
//! system allocator. Where the kernel offers no huge pages the advice is refused and the
//! memory is ordinary: nothing depends on it but speed. Other systems than Linux use the
//! system allocator throughout.
//!
//! The engine does not install it (a library does not choose its users' allocator); the
//! `cemdem` binary does: `#[global_allocator] static A: engine::huge_pages::HugePages = HugePages;`.

use std::alloc::{GlobalAlloc, Layout, System};

/// Huge page size, bytes.
pub const HUGE_PAGE: usize = 2 << 20;
/// Allocations from this size on get huge pages, bytes (half a huge page: once touched, a huge
/// page is backed whole, so the rounding at most doubles the memory of the smallest such
/// array — 1 MiB in one 2 MiB page — and adds less than 2 MiB to any larger one).
pub const THRESHOLD: usize = 1 << 20;

/// The allocator (see the module documentation).
pub struct HugePages;

/// The mapped length of a large allocation, or `None` for one the system allocator serves.
#[inline]
fn huge_length(layout: Layout) -> Option<usize> {
    if cfg!(target_os = "linux") && layout.size() >= THRESHOLD && layout.align() <= HUGE_PAGE {
        layout.size().checked_add(HUGE_PAGE - 1).map(|n| n & !(HUGE_PAGE - 1))
    } else {
        None
    }
}

#[cfg(target_os = "linux")]
mod map {
    use super::HUGE_PAGE;

    /// A fresh zeroed mapping of `len` bytes (a multiple of [`HUGE_PAGE`]), aligned to
    /// [`HUGE_PAGE`] and advised as huge; null if the system has no memory.
    pub unsafe fn map(len: usize) -> *mut u8 {
        let Some(span) = len.checked_add(HUGE_PAGE) else { return std::ptr::null_mut() };
        // SAFETY: an anonymous private mapping at an address the kernel chooses
        let raw = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                span,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_PRIVATE | libc::MAP_ANONYMOUS,
                -1,
                0,
            )
        };
        if raw == libc::MAP_FAILED {
            return std::ptr::null_mut();
        }
        let start = raw as usize;
        let aligned = (start + HUGE_PAGE - 1) & !(HUGE_PAGE - 1);
        // SAFETY: both trimmed pieces lie inside the mapping just made and are unused
        unsafe {
            if aligned > start {
                libc::munmap(raw, aligned - start);
            }
            let tail = start + span - (aligned + len);
            if tail > 0 {
                libc::munmap((aligned + len) as *mut libc::c_void, tail);
            }
            // advice only: refused where the kernel has no transparent huge pages
            libc::madvise(aligned as *mut libc::c_void, len, libc::MADV_HUGEPAGE);
        }
        aligned as *mut u8
    }

    /// Unmap what [`map`] returned.
    pub unsafe fn unmap(p: *mut u8, len: usize) {
        // SAFETY: the caller's mapping of `len` bytes
        unsafe { libc::munmap(p as *mut libc::c_void, len) };
    }
}

#[cfg(not(target_os = "linux"))]
mod map {
    pub unsafe fn map(_len: usize) -> *mut u8 {
        unreachable!("huge_length is None off Linux")
    }
    pub unsafe fn unmap(_p: *mut u8, _len: usize) {
        unreachable!("huge_length is None off Linux")
    }
}

// SAFETY: every block is served by exactly one of the system allocator and `map`, decided by
// its layout alone (`huge_length`), so `dealloc` and `realloc` return it to the one that made
// it; mapped blocks are at least `layout.size()` long and `HUGE_PAGE` ≥ `layout.align()` aligned.
unsafe impl GlobalAlloc for HugePages {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        match huge_length(layout) {
            // SAFETY: forwarded contract
            None => unsafe { System.alloc(layout) },
            // SAFETY: a fresh mapping
            Some(len) => unsafe { map::map(len) },
        }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        match huge_length(layout) {
            // SAFETY: forwarded contract
            None => unsafe { System.alloc_zeroed(layout) },
            // SAFETY: a fresh anonymous mapping is zeroed
            Some(len) => unsafe { map::map(len) },
        }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        match huge_length(layout) {
            // SAFETY: forwarded contract
            None => unsafe { System.dealloc(ptr, layout) },
            // SAFETY: `ptr` is the mapping `alloc` made for this layout
            Some(len) => unsafe { map::unmap(ptr, len) },
        }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: the caller guarantees `new_size`, rounded to the alignment, fits an isize
        let new_layout = unsafe { Layout::from_size_align_unchecked(new_size, layout.align()) };
        match (huge_length(layout), huge_length(new_layout)) {
            // SAFETY: forwarded contract
            (None, None) => unsafe { System.realloc(ptr, layout, new_size) },
            // the same mapping holds the new size
            (Some(old), Some(new)) if old == new => ptr,
            _ => {
                // SAFETY: a new block of the new layout, the common prefix copied, the old
                // block returned to whichever allocator made it
                unsafe {
                    let fresh = self.alloc(new_layout);
                    if !fresh.is_null() {
                        std::ptr::copy_nonoverlapping(ptr, fresh, layout.size().min(new_size));
                        self.dealloc(ptr, layout);
                    }
                    fresh
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Blocks on both sides of the threshold are aligned, writable over their whole size,
    /// zeroed when asked, and keep their contents through growth and shrinking across it.
    #[test]
    fn blocks_across_the_threshold_keep_their_contents_through_reallocation() {
        let a = HugePages;
        for size in [64, THRESHOLD - 8, THRESHOLD, 3 * HUGE_PAGE + 5] {
            let layout = Layout::from_size_align(size, 8).unwrap();
            unsafe {
                let p = a.alloc_zeroed(layout);
                assert!(!p.is_null());
                assert_eq!(p as usize % 8, 0);
                if size >= THRESHOLD {
                    assert_eq!(p as usize % HUGE_PAGE, 0, "a large block is huge-page aligned");
                }
                assert!(std::slice::from_raw_parts(p, size).iter().all(|&b| b == 0), "zeroed, size {size}");
                for k in 0..size {
                    *p.add(k) = (k % 251) as u8;
                }
                let mut p = p;
                let mut kept = size;
                for new_size in [size * 2 + 1, THRESHOLD + 1, THRESHOLD / 2, size] {
                    p = a.realloc(p, Layout::from_size_align(kept, 8).unwrap(), new_size);
                    assert!(!p.is_null());
                    let common = kept.min(new_size);
                    assert!(
                        (0..common).all(|k| *p.add(k) == (k % 251) as u8),
                        "contents kept from {kept} to {new_size} bytes"
                    );
                    for k in common..new_size {
                        *p.add(k) = (k % 251) as u8;
                    }
                    kept = new_size;
                }
                a.dealloc(p, Layout::from_size_align(kept, 8).unwrap());
            }
        }
    }
}
