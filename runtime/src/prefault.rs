//! Faulting a shared-memory segment in before the loop needs it.
//!
//! A page of a fresh shared-memory segment costs a page fault at its first write (the kernel
//! allocates and zeroes it): for an 8 MB map sample, 2048 faults, which took the first two
//! publications of an integrator 6.7 and 7.4 ms against 0.5–1 ms later. A real-time process
//! takes those faults at start instead, with `madvise(MADV_POPULATE_WRITE)` (Linux 5.14) over
//! the whole mapping that holds a payload: it faults every page in writable without writing
//! anything, so the contents stay as they were.

use std::io;

/// The start and end of the mapping of this process that holds `address`, from
/// `/proc/self/maps`.
fn mapping_containing(address: usize) -> io::Result<(usize, usize)> {
    let maps = std::fs::read_to_string("/proc/self/maps")?;
    maps.lines()
        .filter_map(|line| {
            let range = line.split_whitespace().next()?;
            let (start, end) = range.split_once('-')?;
            Some((
                usize::from_str_radix(start, 16).ok()?,
                usize::from_str_radix(end, 16).ok()?,
            ))
        })
        .find(|&(start, end)| start <= address && address < end)
        .ok_or_else(|| {
            io::Error::new(
                io::ErrorKind::NotFound,
                format!("no mapping holds address {address:#x}"),
            )
        })
}

/// Faults in, writable, every page of the mapping that holds `address` (a payload in a
/// shared-memory segment this process maps read-write), leaving its contents as they are;
/// returns the mapping's length in bytes. An error when the kernel lacks
/// `MADV_POPULATE_WRITE` (before Linux 5.14), when memory runs out, or when the mapping is not
/// writable.
pub fn populate_mapping_of(address: *const u8) -> io::Result<usize> {
    let (start, end) = mapping_containing(address as usize)?;
    let len = end - start;
    // SAFETY: the range is a whole mapping of this process (from its own maps); populating
    // it only faults pages in, as writes to it would, without changing a byte.
    let rc = unsafe { libc::madvise(start as *mut libc::c_void, len, libc::MADV_POPULATE_WRITE) };
    if rc != 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(len)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Resident pages of this process's mapping that holds `address` (its `Rss` in
    /// `/proc/self/smaps`), in kB.
    fn resident_kb(address: usize) -> usize {
        let (start, _) = mapping_containing(address).unwrap();
        let smaps = std::fs::read_to_string("/proc/self/smaps").unwrap();
        let header = format!("{start:x}-");
        let mut lines = smaps.lines().skip_while(|l| !l.starts_with(&header));
        lines.next().expect("the mapping is listed");
        // Every mapping lists its Rss: the first after the header is this one's.
        lines
            .find_map(|l| l.strip_prefix("Rss:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
            .expect("an Rss line")
    }

    /// A shared anonymous mapping of `len` bytes, unmapped on drop.
    struct Shared {
        ptr: *mut u8,
        len: usize,
    }

    impl Shared {
        fn new(len: usize) -> Self {
            // SAFETY: a fresh mapping, no address given.
            let ptr = unsafe {
                libc::mmap(
                    std::ptr::null_mut(),
                    len,
                    libc::PROT_READ | libc::PROT_WRITE,
                    libc::MAP_SHARED | libc::MAP_ANONYMOUS,
                    -1,
                    0,
                )
            };
            assert_ne!(ptr, libc::MAP_FAILED);
            Self {
                ptr: ptr.cast(),
                len,
            }
        }
    }

    impl Drop for Shared {
        fn drop(&mut self) {
            // SAFETY: mapped in `new` with this length.
            unsafe { libc::munmap(self.ptr.cast(), self.len) };
        }
    }

    #[test]
    fn the_whole_mapping_becomes_resident_and_keeps_its_bytes() {
        let len = 64 * 4096;
        let shared = Shared::new(len);
        // SAFETY: within the mapping.
        unsafe {
            shared.ptr.add(5 * 4096 + 7).write(42);
        }
        let before = resident_kb(shared.ptr as usize);
        assert!(before < len / 1024, "{before} kB resident before");
        // Any address inside names the mapping.
        // SAFETY: within the mapping.
        let inside = unsafe { shared.ptr.add(40 * 4096 + 123) };
        let populated = populate_mapping_of(inside).expect("MADV_POPULATE_WRITE (Linux 5.14)");
        assert_eq!(populated, len);
        assert_eq!(resident_kb(shared.ptr as usize), len / 1024);
        // SAFETY: within the mapping.
        let bytes = unsafe { std::slice::from_raw_parts(shared.ptr, len) };
        assert_eq!(bytes[5 * 4096 + 7], 42);
        assert_eq!(bytes.iter().map(|&b| b as usize).sum::<usize>(), 42);
    }

    #[test]
    fn an_address_outside_every_mapping_is_an_error() {
        let e = populate_mapping_of(std::ptr::null()).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::NotFound, "{e}");
    }
}
