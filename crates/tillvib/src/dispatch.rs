//! Which SIMD instruction set the hot loops run on, chosen once per process, and the
//! one way into the code compiled for it.
//!
//! A computation that should run on the widest instruction set is a [`Kernel`]: a
//! value whose [`Kernel::run`] is generic over the lane type [`crate::lanes::Real`]
//! and marked `inline(always)`. [`run`] hands it to the entry point of a level: on
//! baseline x86-64 (SSE2) the plain arrays `Pack<4>`, with AVX2 the register type
//! `F64x4` inside a function compiled with `target_feature(enable = "avx2,fma")`, with
//! AVX-512 `F64x8` inside one compiled for AVX-512 F/DQ/VL. The engine's lane groups
//! (`engine::simulation`) and the profile's interpolation filter (`profile::synth`)
//! both go through it, capped the same way ([`Isa::current`]). Every path performs the
//! same IEEE operations per lane (no fused multiply-add), so the numbers are
//! bit-identical whichever path computes them.
//!
//! The widest set the CPU has is used; the environment variable `TILLVIB_SIMD`
//! (`baseline`, `avx2` or `avx512`) caps it, for comparisons and benchmarks.
//!
//! # Safety argument
//!
//! Executing an AVX2 or AVX-512 instruction on a CPU without it is undefined
//! behaviour, so code compiled for those sets may run only after the CPU was checked.
//! That check is made a type:
//!
//! - [`Avx2Token`] and [`Avx512Token`] are zero-sized proofs that this CPU has the
//!   features. Their field is private to this module and the only constructors,
//!   [`Avx2Token::detect`] and [`Avx512Token::detect`], return one only after
//!   `is_x86_feature_detected!` found every feature the kernels are compiled with.
//!   A CPU's features do not change while the process runs, so a token, once made,
//!   stays true.
//! - The register lane types `F64x4` and `F64x8` are private to `lanes::x86`: no code
//!   outside that file can name them. That file uses them as a lane type only in
//!   `lanes::x86::with_avx2` and `with_avx512`, which take a token by value and enter
//!   the `target_feature` function that runs the kernel (its tests take a token
//!   first too). So a value of `F64x4` exists only in a process that holds an
//!   [`Avx2Token`], and one of `F64x8` only in one that holds an [`Avx512Token`]: the
//!   `unsafe` intrinsic calls in their methods and the call of the `target_feature`
//!   entry point rest on that, a fact checked by the compiler's privacy rules and by
//!   the detection, not on a convention of the callers.
//! - [`Kernel::run`] is generic over any lane type: a kernel never names the register
//!   types, and its output type does not depend on the lane type, so no lane value is
//!   handed out of the entry point.

use std::sync::OnceLock;

use crate::lanes::{Pack, Real};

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

/// Every level, narrowest first.
pub const LEVELS: [Isa; 3] = [Isa::Baseline, Isa::Avx2, Isa::Avx512];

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

    /// The level called `name` (surrounding blanks ignored), if any.
    pub fn from_name(name: &str) -> Option<Isa> {
        LEVELS.into_iter().find(|i| i.name() == name.trim())
    }

    /// The widest level this CPU supports.
    pub fn supported() -> Isa {
        Simd::detect().isa()
    }

    /// The level used: the supported one, capped by `TILLVIB_SIMD` if set to a known
    /// name (an unknown value is ignored). Read once per process.
    pub fn current() -> Isa {
        Simd::current().isa()
    }
}

/// Proof that this CPU has AVX2 and FMA (see the module's safety argument).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Avx2Token(());

/// Proof that this CPU has AVX-512 F/DQ/VL, AVX2 and FMA (see the module's safety
/// argument).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Avx512Token(());

impl Avx2Token {
    /// A token if this CPU has AVX2 and FMA.
    pub fn detect() -> Option<Avx2Token> {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx2") && has!("fma") {
                return Some(Avx2Token(()));
            }
        }
        None
    }
}

impl Avx512Token {
    /// A token if this CPU has AVX-512 F/DQ/VL, AVX2 and FMA.
    pub fn detect() -> Option<Avx512Token> {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx512f") && has!("avx512dq") && has!("avx512vl") && has!("avx2") && has!("fma") {
                return Some(Avx512Token(()));
            }
        }
        None
    }

    /// AVX-512 as detected includes AVX2 and FMA.
    pub fn avx2(self) -> Avx2Token {
        Avx2Token(())
    }
}

/// A level together with the proof that the CPU has it: what [`run`] dispatches on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Simd {
    /// The build's own target.
    Baseline,
    /// AVX2 and FMA.
    Avx2(Avx2Token),
    /// AVX-512 F/DQ/VL.
    Avx512(Avx512Token),
}

impl Simd {
    /// The widest level this CPU has.
    pub fn detect() -> Simd {
        if let Some(t) = Avx512Token::detect() {
            return Simd::Avx512(t);
        }
        if let Some(t) = Avx2Token::detect() {
            return Simd::Avx2(t);
        }
        Simd::Baseline
    }

    /// The level used by the engine and the profile synthesis: [`Simd::detect`]
    /// capped by `TILLVIB_SIMD`, read once per process.
    pub fn current() -> Simd {
        static CURRENT: OnceLock<Simd> = OnceLock::new();
        *CURRENT.get_or_init(|| {
            let cap = std::env::var("TILLVIB_SIMD").ok().and_then(|v| Isa::from_name(&v));
            Simd::detect().at_most(cap.unwrap_or(Isa::Avx512))
        })
    }

    /// This level, or `isa` if that is narrower (a level the CPU lacks is never
    /// reached: the narrower one needs no new proof).
    pub fn at_most(self, isa: Isa) -> Simd {
        match (self, isa) {
            (_, Isa::Baseline) | (Simd::Baseline, _) => Simd::Baseline,
            (Simd::Avx512(t), Isa::Avx2) => Simd::Avx2(t.avx2()),
            (s, _) => s,
        }
    }

    /// The level's name.
    pub fn isa(self) -> Isa {
        match self {
            Simd::Baseline => Isa::Baseline,
            Simd::Avx2(_) => Isa::Avx2,
            Simd::Avx512(_) => Isa::Avx512,
        }
    }
}

/// A computation compiled once per instruction-set level, generic over the lane type
/// of that level.
///
/// Implementations mark [`Kernel::run`] `#[inline(always)]` (and everything it calls
/// in its loops), so that it is compiled inside each level's entry point with that
/// level's instruction set.
pub trait Kernel {
    /// What the computation returns; the same for every lane type.
    type Output;
    /// The computation on lanes of type `T` (`T::WIDTH` runs side by side).
    fn run<T: Real>(self) -> Self::Output;
}

/// Runs `kernel` on level `simd`: with `Pack<4>` on the baseline, with the register
/// lane types inside functions compiled for AVX2 or AVX-512.
pub fn run<K: Kernel>(simd: Simd, kernel: K) -> K::Output {
    match simd {
        #[cfg(target_arch = "x86_64")]
        Simd::Avx512(token) => crate::lanes::with_avx512(token, kernel),
        #[cfg(target_arch = "x86_64")]
        Simd::Avx2(token) => crate::lanes::with_avx2(token, kernel),
        _ => kernel.run::<Pack<4>>(),
    }
}

/// Runs `kernel` on level `isa` where this CPU has it, else on the widest it has
/// below (not capped by `TILLVIB_SIMD`: for comparisons of the levels).
pub fn run_on<K: Kernel>(isa: Isa, kernel: K) -> K::Output {
    run(Simd::detect().at_most(isa), kernel)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_current_level_is_supported() {
        assert!(Isa::current() <= Isa::supported());
        assert!(Isa::Avx512.lanes() <= crate::lanes::MAX_LANES);
        assert_eq!(Isa::Baseline.name(), "baseline");
        for isa in LEVELS {
            assert_eq!(Isa::from_name(&format!(" {} ", isa.name())), Some(isa));
        }
        assert_eq!(Isa::from_name("sse9"), None);
    }

    #[test]
    fn a_cap_never_widens_the_level() {
        let best = Simd::detect();
        for isa in LEVELS {
            let got = best.at_most(isa).isa();
            assert_eq!(got, isa.min(best.isa()), "{isa:?}");
        }
    }

    /// The lane width a kernel sees on each level.
    struct Width;
    impl Kernel for Width {
        type Output = usize;
        #[inline(always)]
        fn run<T: Real>(self) -> usize {
            T::WIDTH
        }
    }

    #[test]
    fn the_baseline_runs_four_lanes() {
        assert_eq!(run(Simd::Baseline, Width), 4);
    }

    #[test]
    #[cfg_attr(not(tillvib_cpu_has_avx2), ignore = "this CPU has no AVX2")]
    fn avx2_runs_four_lanes_in_a_register() {
        let token = Avx2Token::detect().expect("the build script found AVX2 and FMA on this CPU");
        assert_eq!(run(Simd::Avx2(token), Width), 4);
        assert_eq!(run_on(Isa::Avx2, Width), 4);
    }

    #[test]
    #[cfg_attr(not(tillvib_cpu_has_avx512), ignore = "this CPU has no AVX-512")]
    fn avx512_runs_eight_lanes_in_a_register() {
        let token = Avx512Token::detect().expect("the build script found AVX-512 on this CPU");
        assert_eq!(run(Simd::Avx512(token), Width), 8);
        assert_eq!(run_on(Isa::Avx512, Width), 8);
        assert_eq!(Simd::Avx512(token).at_most(Isa::Avx2), Simd::Avx2(token.avx2()));
    }
}
