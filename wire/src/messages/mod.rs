//! Every message that crosses a process boundary.
//!
//! All messages are `#[repr(C)]` with explicit padding fields, fixed capacity, and plain-number
//! fields only, so that the all-zero bit pattern is a valid value ([`ZeroValid`]) and a sample
//! can be written in place in shared memory without ever building the value on the stack.

mod counters;
mod depth_frame;
mod episode;
mod grasp_plan;
mod header;
mod map_snapshot;
mod robot;
mod view_plan;

#[cfg(test)]
mod layout_tests;

pub use counters::*;
pub use depth_frame::*;
pub use episode::*;
pub use grasp_plan::*;
pub use header::*;
pub use map_snapshot::*;
pub use robot::*;
pub use view_plan::*;

/// Marks a type whose all-zero bit pattern is a valid value.
///
/// # Safety
/// Implement only for `#[repr(C)]` types made of integers, floats and arrays or structs of
/// them (no references, no `bool`, no enums with invalid zero discriminants).
pub unsafe trait ZeroValid: Sized {}

/// Copies a UTF-8 string into a fixed byte buffer, truncating at a character boundary; returns
/// the number of bytes written.
pub fn write_fixed_str(dst: &mut [u8], s: &str) -> usize {
    let mut n = s.len().min(dst.len());
    while !s.is_char_boundary(n) {
        n -= 1;
    }
    dst[..n].copy_from_slice(&s.as_bytes()[..n]);
    dst[n..].fill(0);
    n
}

/// Reads a string written by [`write_fixed_str`] (up to the first zero byte).
pub fn read_fixed_str(src: &[u8]) -> String {
    let end = src.iter().position(|&b| b == 0).unwrap_or(src.len());
    String::from_utf8_lossy(&src[..end]).into_owned()
}
