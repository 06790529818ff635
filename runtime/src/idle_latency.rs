//! A limit on how deeply the CPUs may sleep while a run lasts: a request to the kernel's PM QoS
//! through `/dev/cpu_dma_latency`.
//!
//! A core that idles in a deep C-state takes tens to hundreds of microseconds to wake, and on
//! many CPUs comes back with its private caches flushed, so a stage woken by its map starts its
//! work slower than one that finds its core warm. Real-time Linux setups therefore hold this
//! request at 0 (no state whose exit takes longer than 0 µs, i.e. polling or plain halt) for as
//! long as the real-time work runs, as `cyclictest` does. The request is the kernel's while the
//! file stays open and is dropped when it is closed, so it ends with the process whatever way
//! the process ends.
//!
//! The kernel takes the smallest of every open request; reading the device gives that value
//! (2 000 000 000 µs when nobody asks).

use std::fs::{File, OpenOptions};
use std::io::{Read, Write};
use std::path::Path;

/// The PM QoS device of the CPUs' wake-up latency.
pub const DEVICE: &str = "/dev/cpu_dma_latency";

/// An open request: the CPUs are kept out of idle states whose exit takes longer than
/// [`IdleLatencyRequest::limit_us`] until it is dropped.
#[derive(Debug)]
pub struct IdleLatencyRequest {
    _file: File,
    limit_us: i32,
}

impl IdleLatencyRequest {
    /// Asks for at most `limit_us` µs of wake-up latency (0: no deep idle state) through
    /// [`DEVICE`]; an error (naming the device) when it cannot be opened for writing, which
    /// needs root or write permission on it, or when the kernel refuses the value.
    pub fn hold(limit_us: i32) -> Result<Self, String> {
        Self::hold_at(Path::new(DEVICE), limit_us)
    }

    /// [`IdleLatencyRequest::hold`] through the device at `path`.
    pub fn hold_at(path: &Path, limit_us: i32) -> Result<Self, String> {
        if limit_us < 0 {
            return Err(format!(
                "a wake-up latency of {limit_us} µs cannot be asked for"
            ));
        }
        let mut file = OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(|e| format!("opening {} for writing: {e}", path.display()))?;
        // The device takes the value as 4 bytes in the machine's order (or as hex text).
        file.write_all(&limit_us.to_ne_bytes())
            .map_err(|e| format!("writing {limit_us} to {}: {e}", path.display()))?;
        Ok(Self {
            _file: file,
            limit_us,
        })
    }

    /// The latency asked for, µs.
    pub fn limit_us(&self) -> i32 {
        self.limit_us
    }
}

/// The wake-up latency the kernel keeps now, µs: the smallest open request.
pub fn current_us() -> Result<i32, String> {
    current_at(Path::new(DEVICE))
}

/// [`current_us`] of the device at `path`.
pub fn current_at(path: &Path) -> Result<i32, String> {
    let mut bytes = [0u8; 4];
    File::open(path)
        .and_then(|mut f| f.read_exact(&mut bytes))
        .map_err(|e| format!("reading {}: {e}", path.display()))?;
    Ok(i32::from_ne_bytes(bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_held_request_is_the_kernels_until_it_is_dropped() {
        let path = Path::new(DEVICE);
        match IdleLatencyRequest::hold(0) {
            Ok(request) => {
                assert_eq!(request.limit_us(), 0);
                assert_eq!(current_us(), Ok(0), "the kernel keeps the smallest request");
                drop(request);
                // Other processes may hold requests of their own, but not below 0; with ours
                // gone the value is theirs, which this test cannot know, so it checks only
                // that the device still answers.
                assert!(current_us().is_ok());
            }
            Err(e) => {
                // Without the device (a container) or the permission to write it (not root),
                // the error says which device and why, and asks for nothing.
                assert!(e.contains(DEVICE), "{e}");
                let exists = path.exists();
                let writable = OpenOptions::new().write(true).open(path).is_ok();
                assert!(!exists || !writable, "refused a writable device: {e}");
                eprintln!("not held here: {e}");
            }
        }
    }

    #[test]
    fn a_negative_latency_is_refused_before_the_device_is_opened() {
        let missing = Path::new("/nonexistent/cpu_dma_latency");
        let e = IdleLatencyRequest::hold_at(missing, -1).expect_err("negative");
        assert!(e.contains("-1 µs"), "{e}");
        let e = IdleLatencyRequest::hold_at(missing, 0).expect_err("no device");
        assert!(e.contains("/nonexistent/cpu_dma_latency"), "{e}");
    }

    #[test]
    fn the_request_is_written_as_four_bytes_in_the_machines_order() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("device");
        std::fs::write(&path, [0xffu8; 4]).expect("file");
        let request = IdleLatencyRequest::hold_at(&path, 75).expect("a plain file takes it");
        assert_eq!(current_at(&path), Ok(75));
        drop(request);
    }
}
