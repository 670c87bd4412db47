//! Subnormal floats flushed to zero while a world steps.
//!
//! A fingertip or cap at rest decays its velocities and solver impulses toward zero, and on
//! x86 every f32 operation on a subnormal operand (below 1.2e-38) takes a microcode assist
//! of about a hundred cycles. With no contact to keep them busy, rapier's joint solve and
//! body integration ran 2.5 and 6 times slower per step than with a held cap (perf, cap env,
//! 1 world, zero actions), and 64 cap envs with random actions on one thread went from
//! 3,600 to 4,500 env steps/s to 8,700 to 11,000 with the flush (same binary otherwise,
//! runs interleaved). Flushing subnormals to zero (the MXCSR FTZ and DAZ bits) changes no
//! physically meaningful number: 1e-38 m/s is zero.
//!
//! The guard sets the bits on the current thread for the duration of one physics step and
//! restores the caller's mode afterwards, so the Python thread and any other code keep IEEE
//! semantics; every world step runs under the same mode on every thread, which keeps
//! results independent of the thread count.

/// Sets FTZ and DAZ on the current thread until dropped (a no-op off x86-64).
pub(crate) struct FlushGuard {
    #[cfg(target_arch = "x86_64")]
    saved: u32,
}

#[cfg(target_arch = "x86_64")]
const FTZ_DAZ: u32 = (1 << 15) | (1 << 6);

impl FlushGuard {
    #[inline]
    pub(crate) fn new() -> FlushGuard {
        #[cfg(target_arch = "x86_64")]
        {
            let saved = read_mxcsr();
            write_mxcsr(saved | FTZ_DAZ);
            FlushGuard { saved }
        }
        #[cfg(not(target_arch = "x86_64"))]
        FlushGuard {}
    }
}

impl Drop for FlushGuard {
    #[inline]
    fn drop(&mut self) {
        #[cfg(target_arch = "x86_64")]
        write_mxcsr(self.saved);
    }
}

#[cfg(target_arch = "x86_64")]
#[inline]
fn read_mxcsr() -> u32 {
    let mut v: u32 = 0;
    // SAFETY: stmxcsr stores the 32-bit control register to the given stack slot.
    unsafe {
        std::arch::asm!("stmxcsr [{}]", in(reg) &mut v as *mut u32, options(nostack, preserves_flags));
    }
    v
}

#[cfg(target_arch = "x86_64")]
#[inline]
fn write_mxcsr(v: u32) {
    // SAFETY: ldmxcsr loads a value read from the same register with only the FTZ/DAZ
    // bits changed, both of which are defined on every x86-64 CPU.
    unsafe {
        std::arch::asm!("ldmxcsr [{}]", in(reg) &v as *const u32, options(nostack, preserves_flags, readonly));
    }
}

#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    use super::*;

    #[test]
    fn flushes_inside_and_restores_after() {
        let tiny = std::hint::black_box(1.0e-30_f32);
        let before = read_mxcsr();
        {
            let _g = FlushGuard::new();
            let sub = std::hint::black_box(tiny) * std::hint::black_box(1.0e-10_f32);
            assert_eq!(sub, 0.0, "a subnormal product is flushed to zero");
        }
        assert_eq!(read_mxcsr(), before);
        let sub = std::hint::black_box(tiny) * std::hint::black_box(1.0e-10_f32);
        assert!(
            sub > 0.0 && sub < f32::MIN_POSITIVE,
            "IEEE subnormals are back"
        );
    }
}
