//! Runs advanced side by side in SIMD lanes.
//!
//! [`Real`] is the small set of real-number operations the implement's equations, the
//! integrators and the statistics need. It is implemented by `f64` (one run, with the
//! standard library's `sin`/`cos`), by [`Pack<N>`] (N runs, one per lane: a plain array
//! with element-wise loops, for the baseline instruction set) and, on x86-64, by the
//! register types `F64x4` (AVX) and `F64x8` (AVX-512), private to `lanes/x86.rs`, that
//! the dispatched kernels get as their lane type ([`crate::dispatch`], which also
//! states why they are safe to use; see `lanes/x86.rs` for why plain arrays are not
//! enough there).
//!
//! Every operation is lane-wise and uses only IEEE-exact `+ − × ÷`, comparisons and
//! bit operations (no fused multiply-add, which Rust never forms on its own), so a
//! lane's result depends only on its own inputs and is bit-identical for any width and
//! any instruction set. The lane types' sine and cosine are [`sin_cos`] below, a
//! branch-free kernel, which differs from the standard library's by at most an ulp or
//! two.
//!
//! In code generic over `Real` that runs inside the dispatched kernels, build small
//! arrays with [`each`] (or spell them out), not `std::array::from_fn`: a closure LLVM
//! leaves out of line is compiled without the kernel's instruction set.

use std::fmt::Debug;

#[cfg(target_arch = "x86_64")]
mod x86;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};
#[cfg(target_arch = "x86_64")]
pub(crate) use x86::{with_avx2, with_avx512};

/// Most lanes of any packing the engine uses.
pub const MAX_LANES: usize = 8;

/// A real scalar that packs `WIDTH` runs.
pub trait Real:
    Copy
    + Debug
    + PartialEq
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
{
    /// Number of runs advanced together.
    const WIDTH: usize;
    /// Every lane `v`.
    fn splat(v: f64) -> Self;
    /// Every lane 0.
    #[inline(always)]
    fn zero() -> Self {
        Self::splat(0.0)
    }
    /// Every lane 1.
    #[inline(always)]
    fn one() -> Self {
        Self::splat(1.0)
    }
    /// (sin, cos) lane-wise.
    fn sin_cos(self) -> (Self, Self);
    /// |x| lane-wise.
    fn abs(self) -> Self;
    /// The larger of the two per lane (`other` where either is NaN).
    fn max(self, other: Self) -> Self;
    /// The smaller of the two per lane (`other` where either is NaN).
    fn min(self, other: Self) -> Self;
    /// x^p lane-wise, for x ≥ 0.
    fn powf(self, p: f64) -> Self;
    /// |x| with the sign of `sign`, lane-wise.
    fn copysign(self, sign: Self) -> Self;
    /// `yes` in the lanes where `self > threshold`, else `no` (`no` for NaN).
    fn select_gt(self, threshold: Self, yes: Self, no: Self) -> Self;
    /// Whether every lane is at most `limit` (false where a lane is NaN).
    fn all_at_most(self, limit: f64) -> bool;
    /// Whether every lane is finite.
    fn all_finite(self) -> bool;
    /// Lane `i` takes `a[i]` (entries from `WIDTH` on are ignored).
    fn pack(a: [f64; MAX_LANES]) -> Self;
    /// Lane `i` takes `s[i]` (0 where `s` is too short).
    fn load(s: &[f64]) -> Self;
    /// The lanes (entries from `WIDTH` on repeat lane 0).
    fn unpack(self) -> [f64; MAX_LANES];
    /// Each lane truncated toward zero, for lanes holding values in [0, 2³¹) (others
    /// give an unspecified index); entries from `WIDTH` on repeat lane 0.
    fn indices(self) -> [usize; MAX_LANES];
}

impl Real for f64 {
    const WIDTH: usize = 1;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        f64::sin_cos(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        if self > other { self } else { other }
    }
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        if self < other { self } else { other }
    }
    #[inline(always)]
    fn powf(self, p: f64) -> Self {
        f64::powf(self, p)
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        f64::copysign(self, sign)
    }
    #[inline(always)]
    fn select_gt(self, threshold: Self, yes: Self, no: Self) -> Self {
        if self > threshold { yes } else { no }
    }
    #[inline(always)]
    fn all_at_most(self, limit: f64) -> bool {
        self <= limit
    }
    #[inline(always)]
    fn all_finite(self) -> bool {
        self.is_finite()
    }
    #[inline(always)]
    fn pack(a: [f64; MAX_LANES]) -> Self {
        a[0]
    }
    #[inline(always)]
    fn load(s: &[f64]) -> Self {
        s.first().copied().unwrap_or(0.0)
    }
    #[inline(always)]
    fn unpack(self) -> [f64; MAX_LANES] {
        [self; MAX_LANES]
    }
    #[inline(always)]
    fn indices(self) -> [usize; MAX_LANES] {
        [self as usize; MAX_LANES]
    }
}

/// `[f(0), …, f(N − 1)]` by a plain loop, always inlined. Hot code builds its small
/// arrays of lanes with this rather than `std::array::from_fn`, whose machinery LLVM
/// may leave out of line together with the closure — and a closure compiled out of
/// line loses the caller's instruction set (every register operation in it becomes a
/// call).
#[inline(always)]
pub fn each<T: Real, const N: usize>(mut f: impl FnMut(usize) -> T) -> [T; N] {
    let mut a = [T::zero(); N];
    for (i, v) in a.iter_mut().enumerate() {
        *v = f(i);
    }
    a
}

/// `N` runs, one per lane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pack<const N: usize>(pub [f64; N]);

macro_rules! lane_op {
    ($trait:ident, $method:ident, $assign:ident, $assign_method:ident, $op:tt) => {
        impl<const N: usize> $trait for Pack<N> {
            type Output = Self;
            #[inline(always)]
            fn $method(mut self, o: Self) -> Self {
                self.$assign_method(o);
                self
            }
        }
        impl<const N: usize> $assign for Pack<N> {
            #[inline(always)]
            fn $assign_method(&mut self, o: Self) {
                for i in 0..N {
                    self.0[i] = self.0[i] $op o.0[i];
                }
            }
        }
    };
}

lane_op!(Add, add, AddAssign, add_assign, +);
lane_op!(Sub, sub, SubAssign, sub_assign, -);
lane_op!(Mul, mul, MulAssign, mul_assign, *);

impl<const N: usize> Div for Pack<N> {
    type Output = Self;
    #[inline(always)]
    fn div(mut self, o: Self) -> Self {
        for i in 0..N {
            self.0[i] /= o.0[i];
        }
        self
    }
}

impl<const N: usize> Neg for Pack<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(mut self) -> Self {
        for v in &mut self.0 {
            *v = -*v;
        }
        self
    }
}

impl<const N: usize> Pack<N> {
    #[inline(always)]
    fn map(mut self, f: impl Fn(f64) -> f64) -> Self {
        for v in &mut self.0 {
            *v = f(*v);
        }
        self
    }
}

impl<const N: usize> Real for Pack<N> {
    const WIDTH: usize = N;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        Pack([v; N])
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let mut s = [0.0; N];
        let mut c = [0.0; N];
        for i in 0..N {
            (s[i], c[i]) = sin_cos(self.0[i]);
        }
        (Pack(s), Pack(c))
    }
    #[inline(always)]
    fn abs(self) -> Self {
        self.map(|v| f64::from_bits(v.to_bits() & !SIGN))
    }
    #[inline(always)]
    fn max(mut self, o: Self) -> Self {
        for i in 0..N {
            self.0[i] = if self.0[i] > o.0[i] { self.0[i] } else { o.0[i] };
        }
        self
    }
    #[inline(always)]
    fn min(mut self, o: Self) -> Self {
        for i in 0..N {
            self.0[i] = if self.0[i] < o.0[i] { self.0[i] } else { o.0[i] };
        }
        self
    }
    #[inline(always)]
    fn powf(self, p: f64) -> Self {
        self.map(|v| v.powf(p))
    }
    #[inline(always)]
    fn copysign(mut self, sign: Self) -> Self {
        for i in 0..N {
            self.0[i] = f64::from_bits((self.0[i].to_bits() & !SIGN) | (sign.0[i].to_bits() & SIGN));
        }
        self
    }
    #[inline(always)]
    fn select_gt(self, t: Self, yes: Self, mut no: Self) -> Self {
        for i in 0..N {
            no.0[i] = if self.0[i] > t.0[i] { yes.0[i] } else { no.0[i] };
        }
        no
    }
    #[inline(always)]
    fn all_at_most(self, limit: f64) -> bool {
        let mut all = true;
        for v in self.0 {
            all &= v <= limit;
        }
        all
    }
    #[inline(always)]
    fn all_finite(self) -> bool {
        // 0·x is ±0 for a finite x and NaN for ±∞ and NaN; lane-wise compares, no
        // chain of dependent additions
        let mut all = true;
        for v in self.0 {
            all &= 0.0 * v == 0.0;
        }
        all
    }
    #[inline(always)]
    fn pack(a: [f64; MAX_LANES]) -> Self {
        let mut p = [0.0; N];
        p.copy_from_slice(&a[..N]);
        Pack(p)
    }
    #[inline(always)]
    fn load(s: &[f64]) -> Self {
        match s.get(..N) {
            Some(s) => {
                let mut p = [0.0; N];
                p.copy_from_slice(s);
                Pack(p)
            }
            None => {
                let mut p = [0.0; N];
                p[..s.len()].copy_from_slice(s);
                Pack(p)
            }
        }
    }
    #[inline(always)]
    fn unpack(self) -> [f64; MAX_LANES] {
        let mut a = [self.0[0]; MAX_LANES];
        a[..N].copy_from_slice(&self.0);
        a
    }
    #[inline(always)]
    fn indices(self) -> [usize; MAX_LANES] {
        let mut a = [self.0[0] as usize; MAX_LANES];
        for (i, v) in a.iter_mut().zip(self.0) {
            *i = v as usize;
        }
        a
    }
}

const SIGN: u64 = 1 << 63;

/// sin x and cos x without branches or table look-ups, so that a loop over lanes
/// vectorises: x = k·π/2 + r with k the nearest integer to 2x/π (found by adding and
/// subtracting 1.5·2⁵², exact for |2x/π| < 2⁵¹), r by a three-part Cody–Waite
/// reduction, then fdlibm's minimax kernels for sin and cos on |r| ≤ π/4 and the
/// quadrant k mod 4 (the low bits of the shifted sum) to pick and sign them.
///
/// Accurate to about an ulp for |x| up to 2²⁰·π/2 (the first part of π/2 has 33
/// significant bits, so k·(π/2)₁ is exact there); beyond, the error grows with |x|
/// (angles of an implement are a fraction of a radian). NaN and ±∞ give NaN.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    sin_cos_kernel(x)
}

/// The bit operations the [`sin_cos`] kernel and the sign handling of the register
/// lane types need, per lane type (on a lane's bit pattern).
pub(crate) trait Bits: Real {
    /// Bitwise x XOR m.
    fn flip(self, m: Self) -> Self;
    /// Bitwise x AND m.
    fn mask(self, m: Self) -> Self;
    /// Bitwise x OR m.
    fn join(self, m: Self) -> Self;
    /// The two low bits of each lane's bit pattern, as the integers 0..=3 in the low bits.
    fn low2(self) -> Self;
    /// Per lane: `b` where the integer in the low bits of `q` (from [`Bits::low2`]) is
    /// odd, else `a`.
    fn pick_odd(q: Self, a: Self, b: Self) -> Self;
    /// Per lane: (q & 2) << 62 and ((q + 1) & 2) << 62 for the integer q of [`Bits::low2`].
    fn quadrant_signs(q: Self) -> (Self, Self);
}

impl Bits for f64 {
    #[inline(always)]
    fn flip(self, m: Self) -> Self {
        f64::from_bits(self.to_bits() ^ m.to_bits())
    }
    #[inline(always)]
    fn mask(self, m: Self) -> Self {
        f64::from_bits(self.to_bits() & m.to_bits())
    }
    #[inline(always)]
    fn join(self, m: Self) -> Self {
        f64::from_bits(self.to_bits() | m.to_bits())
    }
    #[inline(always)]
    fn low2(self) -> Self {
        f64::from_bits(self.to_bits() & 3)
    }
    #[inline(always)]
    fn pick_odd(q: Self, a: Self, b: Self) -> Self {
        if q.to_bits() & 1 == 1 { b } else { a }
    }
    #[inline(always)]
    fn quadrant_signs(q: Self) -> (Self, Self) {
        let q = q.to_bits();
        (f64::from_bits((q & 2) << 62), f64::from_bits(((q + 1) & 2) << 62))
    }
}

/// The kernel of [`sin_cos`] on every lane of `T`: the scalar function and the register
/// lane types run this one body, so they perform the same operations in the same order.
#[inline(always)]
pub(crate) fn sin_cos_kernel<T: Bits>(x: T) -> (T, T) {
    let k = &SIN_COS;
    let c = T::splat;
    let shifted = x * c(k.frac_2_pi) + c(k.shift);
    let quadrant = shifted.low2();
    let n = shifted - c(k.shift);
    let r = ((x - n * c(k.pio2[0])) - n * c(k.pio2[1])) - n * c(k.pio2[2]);
    let r = r - n * c(k.pio2[3]);
    let z = r * r;
    // each constant splat by hand: `array::map` is a function LLVM may leave out of
    // line, compiled without the caller's instruction set (each splat then a call)
    let [s1, s2, s3, s4, s5, s6] =
        [c(k.sin[0]), c(k.sin[1]), c(k.sin[2]), c(k.sin[3]), c(k.sin[4]), c(k.sin[5])];
    let sin_poly = s2 + z * (s3 + z * (s4 + z * (s5 + z * s6)));
    let s = r + r * z * (s1 + z * sin_poly);
    let [c1, c2, c3, c4, c5, c6] =
        [c(k.cos[0]), c(k.cos[1]), c(k.cos[2]), c(k.cos[3]), c(k.cos[4]), c(k.cos[5])];
    let cos_poly = z * (c1 + z * (c2 + z * (c3 + z * (c4 + z * (c5 + z * c6)))));
    let hz = c(0.5) * z;
    let w = c(1.0) - hz;
    let cs = w + (((c(1.0) - w) - hz) + z * cos_poly);
    // quadrant q: sin x = (s, c, −s, −c)[q], cos x = (c, −s, −c, s)[q]
    let (sx, cx) = (T::pick_odd(quadrant, s, cs), T::pick_odd(quadrant, cs, s));
    let (sin_sign, cos_sign) = T::quadrant_signs(quadrant);
    (sx.flip(sin_sign), cx.flip(cos_sign))
}

/// The constants of [`sin_cos`].
pub(crate) struct SinCosConstants {
    /// 1.5·2⁵²: adding it rounds to an integer held in the low mantissa bits.
    pub shift: f64,
    /// 2/π.
    pub frac_2_pi: f64,
    /// fdlibm's π/2 = PIO2_1 + PIO2_2 + PIO2_3 + PIO2_3T, each part with trailing zeros.
    pub pio2: [f64; 4],
    /// fdlibm's __kernel_sin S1..S6 (no tail term).
    pub sin: [f64; 6],
    /// fdlibm's __kernel_cos C1..C6 (no tail term).
    pub cos: [f64; 6],
}

#[allow(clippy::excessive_precision)] // fdlibm's constants, digit for digit
pub(crate) const SIN_COS: SinCosConstants = SinCosConstants {
    shift: 6_755_399_441_055_744.0,
    frac_2_pi: std::f64::consts::FRAC_2_PI,
    pio2: [
        1.570_796_326_734_125_614_17,
        6.077_100_506_303_965_976_6e-11,
        2.022_266_248_711_166_455_8e-21,
        8.478_427_660_368_899_569_97e-32,
    ],
    sin: [
        -1.666_666_666_666_663_243_48e-01,
        8.333_333_333_322_489_461_24e-03,
        -1.984_126_982_985_794_931_34e-04,
        2.755_731_370_707_006_767_89e-06,
        -2.505_076_025_340_686_341_95e-08,
        1.589_690_995_211_550_102_21e-10,
    ],
    cos: [
        4.166_666_666_666_660_190_37e-02,
        -1.388_888_888_887_410_957_49e-03,
        2.480_158_728_947_672_941_78e-05,
        -2.755_731_435_139_066_330_35e-07,
        2.087_572_321_298_174_827_90e-09,
        -1.135_964_755_778_819_482_65e-11,
    ],
};

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in units in the last place between `a` and the correctly rounded
    /// reference `b` (computed in f64 by the standard library, itself within an ulp).
    fn ulps(a: f64, b: f64) -> f64 {
        let ulp = f64::EPSILON * b.abs().max(f64::MIN_POSITIVE);
        (a - b).abs() / ulp
    }

    #[test]
    fn sin_cos_matches_the_standard_library() {
        // a deterministic spread over the implement's range and far beyond: absolute
        // error within a few 1e-16 everywhere, including near the zeros where a
        // relative (ulp) measure is meaningless
        let mut abs_worst: f64 = 0.0;
        let mut x = -50.0;
        while x < 50.0 {
            let (s, c) = sin_cos(x);
            let (rs, rc) = x.sin_cos();
            abs_worst = abs_worst.max((s - rs).abs()).max((c - rc).abs());
            x += 0.000_731;
        }
        assert!(abs_worst <= 4.0 * f64::EPSILON, "absolute error {abs_worst:e}");
        // and within 2 ulps on the angles an implement takes
        let mut x = -1.6;
        while x < 1.6 {
            let (s, c) = sin_cos(x);
            let (rs, rc) = x.sin_cos();
            if rs != 0.0 {
                assert!(ulps(s, rs) <= 2.0, "sin {x}: {s} vs {rs}");
            }
            assert!(ulps(c, rc) <= 2.0, "cos {x}: {c} vs {rc}");
            x += 0.000_091_7;
        }
    }

    #[test]
    fn sin_cos_quadrants_and_specials() {
        let q = std::f64::consts::FRAC_PI_2;
        for (k, (s, c)) in [(0.0, 1.0), (1.0, 0.0), (0.0, -1.0), (-1.0, 0.0)].into_iter().enumerate() {
            for sign in [1.0, -1.0] {
                let x = sign * k as f64 * q;
                let (gs, gc) = sin_cos(x);
                assert!((gs - sign * s).abs() < 1e-15 && (gc - c).abs() < 1e-15, "{x}: {gs} {gc}");
            }
        }
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let (s, c) = sin_cos(bad);
            assert!(s.is_nan() && c.is_nan(), "{bad}");
        }
        // tiny angles: sin x = x exactly
        assert_eq!(sin_cos(1e-200).0, 1e-200);
    }

    #[test]
    fn packs_are_lane_wise() {
        let a = Pack([1.0, -2.0, 3.5, f64::MIN_POSITIVE]);
        let b = Pack([0.5, 4.0, -1.0, 2.0]);
        assert_eq!((a + b).0, [1.5, 2.0, 2.5, 2.0]);
        assert_eq!((a * b).0, [0.5, -8.0, -3.5, 2.0 * f64::MIN_POSITIVE]);
        assert_eq!(a.max(b).0, [1.0, 4.0, 3.5, 2.0]);
        assert_eq!(a.min(b).0, [0.5, -2.0, -1.0, f64::MIN_POSITIVE]);
        assert_eq!(a.abs().0, [1.0, 2.0, 3.5, f64::MIN_POSITIVE]);
        assert_eq!(b.copysign(a).0, [0.5, -4.0, 1.0, 2.0]);
        assert_eq!(a.select_gt(b, Pack::splat(1.0), Pack::splat(0.0)).0, [1.0, 0.0, 1.0, 0.0]);
        assert!(a.all_at_most(3.5) && !a.all_at_most(3.4));
        assert!(!Pack([f64::NAN, -1.0, -2.0, -3.0]).all_at_most(0.0) && !f64::NAN.all_at_most(1.0));
        assert!(a.all_finite() && !Pack([1.0, f64::INFINITY, 0.0, 0.0]).all_finite());
        assert!(!Pack([0.0, 0.0, f64::NAN, 0.0]).all_finite() && !f64::NEG_INFINITY.all_finite());
        let nan = Pack([f64::NAN; 4]);
        assert_eq!(nan.select_gt(b, Pack::splat(1.0), Pack::splat(0.0)).0, [0.0; 4]);
        assert_eq!(Pack::<4>::pack(a.unpack()), a);
        assert_eq!(Pack::<4>::pack([1.0; MAX_LANES]).unpack(), [1.0; MAX_LANES]);
        assert_eq!(f64::pack(a.unpack()).unpack(), [1.0; MAX_LANES]);
        // a lane's result does not depend on the width
        let (s4, _) = Pack([0.3, 0.1, -0.2, 1.0]).sin_cos();
        let (s8, _) = Pack([0.3, 0.1, -0.2, 1.0, 5.0, 6.0, 7.0, 8.0]).sin_cos();
        assert_eq!(s4.0, [s8.0[0], s8.0[1], s8.0[2], s8.0[3]]);
    }
}
