//! Which SIMD instruction set the hot loops run on, chosen once per process.
//!
//! The engine's run loops are generic over [`crate::lanes::Real`] and marked
//! `inline(always)`, so each entry point (`engine::run`) compiles a whole copy of them
//! for its instruction set: four runs per group on baseline x86-64 (SSE2) and with
//! AVX2, eight with AVX-512. The profile's interpolation filter (`profile::synth`) is
//! compiled the same way. Every path performs the same IEEE operations per lane (no
//! fused multiply-add), so the numbers are bit-identical whichever path computes them.
//!
//! The widest set the CPU has is used; the environment variable `TILLVIB_SIMD`
//! (`baseline`, `avx2` or `avx512`) caps it, for comparisons and benchmarks.

use std::sync::OnceLock;

/// An instruction-set level of the engine's kernels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Isa {
    /// The build's own target (SSE2 on x86-64), four lanes.
    Baseline,
    /// AVX2 and FMA (x86-64-v3), four lanes in one register.
    Avx2,
    /// AVX-512 F/DQ/VL (x86-64-v4), eight lanes in one register.
    Avx512,
}

impl Isa {
    /// Runs advanced together on this level.
    pub fn lanes(self) -> usize {
        match self {
            Isa::Baseline | Isa::Avx2 => 4,
            Isa::Avx512 => 8,
        }
    }

    /// The name `TILLVIB_SIMD` takes.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Baseline => "baseline",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }

    /// The widest level this CPU supports.
    pub fn supported() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx512f") && has!("avx512dq") && has!("avx512vl") && has!("avx2") && has!("fma") {
                return Isa::Avx512;
            }
            if has!("avx2") && has!("fma") {
                return Isa::Avx2;
            }
        }
        Isa::Baseline
    }

    /// The level used: the supported one, capped by `TILLVIB_SIMD` if set to a known
    /// name (an unknown value is ignored).
    pub fn current() -> Isa {
        static CURRENT: OnceLock<Isa> = OnceLock::new();
        *CURRENT.get_or_init(|| {
            let best = Isa::supported();
            let cap = std::env::var("TILLVIB_SIMD").ok().and_then(|v| {
                [Isa::Baseline, Isa::Avx2, Isa::Avx512].into_iter().find(|i| i.name() == v.trim())
            });
            cap.map_or(best, |c| c.min(best))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_current_level_is_supported() {
        assert!(Isa::current() <= Isa::supported());
        assert!(Isa::Avx512.lanes() <= crate::lanes::MAX_LANES);
        assert_eq!(Isa::Baseline.name(), "baseline");
    }
}
