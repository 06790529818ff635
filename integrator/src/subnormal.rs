//! Subnormal floats flushed to zero while integrating.
//!
//! The vectorised small-vector maths of the pixel preparation leaves unused SIMD lanes with
//! arbitrary bit patterns; when those are subnormal, x86 takes a microcode assist of ~100 cycles
//! per instruction (measured: preparing a 640×480 frame took 26 ms instead of 2). Setting the
//! MXCSR flush-to-zero and denormals-are-zero bits for the duration of a frame removes that;
//! no value the integrator computes is anywhere near the subnormal range (< 1.2e-38). Other
//! targets (aarch64) do not take such assists, and the guard does nothing there.

/// Sets FTZ/DAZ on creation and restores the previous mode on drop.
pub(crate) struct FlushSubnormals {
    #[cfg(target_arch = "x86_64")]
    saved: u32,
}

impl FlushSubnormals {
    /// Flushes subnormals on this thread until the guard is dropped.
    pub(crate) fn new() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            let mut saved: u32 = 0;
            // SAFETY: stmxcsr/ldmxcsr read and write this thread's SSE control register only.
            unsafe {
                core::arch::asm!("stmxcsr [{}]", in(reg) &mut saved, options(nostack));
                let flushed = saved | (1 << 15) | (1 << 6);
                core::arch::asm!("ldmxcsr [{}]", in(reg) &flushed, options(nostack));
            }
            Self { saved }
        }
        #[cfg(not(target_arch = "x86_64"))]
        Self {}
    }
}

impl Drop for FlushSubnormals {
    fn drop(&mut self) {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: restores the value saved from this thread's register.
        unsafe {
            core::arch::asm!("ldmxcsr [{}]", in(reg) &self.saved, options(nostack));
        }
    }
}
