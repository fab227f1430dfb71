//! [`Real`] on x86-64 vector registers: [`F64x4`] (one AVX `__m256d`) and [`F64x8`]
//! (one AVX-512 `__m512d`).
//!
//! Why not only [`Pack`](super::Pack): a plain array's element-wise loops are split into
//! scalars and regrouped by LLVM's SLP vectoriser, which in the engine's larger kernels
//! sometimes groups across matrix entries instead of across lanes and shuffles every
//! operand (perf showed `vpermt2pd`/`vinsertf32x4` chains and stack traffic around the
//! linear model's 4 × 4 step). A register type leaves it no choice: each operation is
//! one instruction on all lanes.
//!
//! Each operation does per lane exactly what `Pack` and `f64` do — the same IEEE
//! `+ − × ÷` (never fused), comparisons with the same NaN rules, the same bit
//! operations, and the one sine/cosine kernel body (`super::sin_cos_kernel`, which is
//! also [`super::sin_cos`]) — so results are
//! bit-identical (tested below and through the engine's instruction-set tests).
//!
//! # Safety
//!
//! The intrinsics need AVX2 (F64x4) or AVX-512 F/DQ (F64x8) at run time. The two types
//! are private to this file, which uses them as a lane type only in [`with_avx2`] and
//! [`with_avx512`]: each takes a token of [`crate::dispatch`] that only the CPU
//! detection can make, and enters a `target_feature` function that runs the kernel on
//! the type. So a value of either type exists only in a process whose CPU has its
//! features (the tests below take a token first as well), and every `unsafe` block in
//! this file relies on that (the full argument is in [`crate::dispatch`]). The methods
//! are `inline(always)` so that they are compiled inside those `target_feature`
//! functions.
#![allow(unsafe_code)]

use std::arch::x86_64::*;
use std::fmt;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

use super::{Bits, MAX_LANES, Real, sin_cos_kernel};
use crate::dispatch::{Avx2Token, Avx512Token, Kernel};

const _: () = assert!(MAX_LANES >= 8, "the register types unpack into MAX_LANES");

/// Four runs in one AVX register (used with AVX2 and FMA enabled; no FMA is formed).
#[derive(Clone, Copy)]
struct F64x4(__m256d);

/// Eight runs in one AVX-512 register.
#[derive(Clone, Copy)]
struct F64x8(__m512d);

/// Runs `kernel` on [`F64x4`] lanes, compiled for AVX2 and FMA.
pub(crate) fn with_avx2<K: Kernel>(token: Avx2Token, kernel: K) -> K::Output {
    let _ = token;
    // SAFETY: the token proves that this CPU has AVX2 and FMA.
    unsafe { avx2_entry(kernel) }
}

/// Runs `kernel` on [`F64x8`] lanes, compiled for AVX-512 F/DQ/VL, AVX2 and FMA.
pub(crate) fn with_avx512<K: Kernel>(token: Avx512Token, kernel: K) -> K::Output {
    let _ = token;
    // SAFETY: the token proves that this CPU has AVX-512 F/DQ/VL, AVX2 and FMA.
    unsafe { avx512_entry(kernel) }
}

#[target_feature(enable = "avx2,fma")]
fn avx2_entry<K: Kernel>(kernel: K) -> K::Output {
    kernel.run::<F64x4>()
}

#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
fn avx512_entry<K: Kernel>(kernel: K) -> K::Output {
    kernel.run::<F64x8>()
}

macro_rules! arith {
    ($t:ident, $add:ident, $sub:ident, $mul:ident, $div:ident) => {
        impl Add for $t {
            type Output = Self;
            #[inline(always)]
            fn add(self, o: Self) -> Self {
                // SAFETY: an F64x4 or F64x8 exists only on a CPU with its features (module docs).
                $t(unsafe { $add(self.0, o.0) })
            }
        }
        impl Sub for $t {
            type Output = Self;
            #[inline(always)]
            fn sub(self, o: Self) -> Self {
                // SAFETY: an F64x4 or F64x8 exists only on a CPU with its features (module docs).
                $t(unsafe { $sub(self.0, o.0) })
            }
        }
        impl Mul for $t {
            type Output = Self;
            #[inline(always)]
            fn mul(self, o: Self) -> Self {
                // SAFETY: an F64x4 or F64x8 exists only on a CPU with its features (module docs).
                $t(unsafe { $mul(self.0, o.0) })
            }
        }
        impl Div for $t {
            type Output = Self;
            #[inline(always)]
            fn div(self, o: Self) -> Self {
                // SAFETY: an F64x4 or F64x8 exists only on a CPU with its features (module docs).
                $t(unsafe { $div(self.0, o.0) })
            }
        }
        impl AddAssign for $t {
            #[inline(always)]
            fn add_assign(&mut self, o: Self) {
                *self = *self + o;
            }
        }
        impl SubAssign for $t {
            #[inline(always)]
            fn sub_assign(&mut self, o: Self) {
                *self = *self - o;
            }
        }
        impl MulAssign for $t {
            #[inline(always)]
            fn mul_assign(&mut self, o: Self) {
                *self = *self * o;
            }
        }
        impl Neg for $t {
            type Output = Self;
            #[inline(always)]
            fn neg(self) -> Self {
                self.flip(Self::splat(-0.0))
            }
        }
        impl PartialEq for $t {
            fn eq(&self, o: &Self) -> bool {
                self.unpack() == o.unpack()
            }
        }
        impl fmt::Debug for $t {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.debug_tuple(stringify!($t)).field(&&self.unpack()[..Self::WIDTH]).finish()
            }
        }
    };
}

arith!(F64x4, _mm256_add_pd, _mm256_sub_pd, _mm256_mul_pd, _mm256_div_pd);
arith!(F64x8, _mm512_add_pd, _mm512_sub_pd, _mm512_mul_pd, _mm512_div_pd);

impl Bits for F64x4 {
    #[inline(always)]
    fn flip(self, m: Self) -> Self {
        // SAFETY: an F64x4 or F64x8 exists only on a CPU with its features (module docs).
        F64x4(unsafe { _mm256_xor_pd(self.0, m.0) })
    }
    #[inline(always)]
    fn mask(self, m: Self) -> Self {
        // SAFETY: an F64x4 or F64x8 exists only on a CPU with its features (module docs).
        F64x4(unsafe { _mm256_and_pd(self.0, m.0) })
    }
    #[inline(always)]
    fn join(self, m: Self) -> Self {
        // SAFETY: an F64x4 or F64x8 exists only on a CPU with its features (module docs).
        F64x4(unsafe { _mm256_or_pd(self.0, m.0) })
    }
    #[inline(always)]
    fn low2(self) -> Self {
        self.mask(F64x4::splat(f64::from_bits(3)))
    }
    #[inline(always)]
    fn pick_odd(q: Self, a: Self, b: Self) -> Self {
        // SAFETY: see the module documentation (AVX2 for the integer shift).
        F64x4(unsafe {
            let odd = _mm256_castsi256_pd(_mm256_slli_epi64::<63>(_mm256_castpd_si256(q.0)));
            _mm256_blendv_pd(a.0, b.0, odd)
        })
    }
    #[inline(always)]
    fn quadrant_signs(q: Self) -> (Self, Self) {
        // SAFETY: see the module documentation (AVX2 for the integer operations).
        unsafe {
            let q = _mm256_castpd_si256(q.0);
            let two = _mm256_set1_epi64x(2);
            let s = _mm256_slli_epi64::<62>(_mm256_and_si256(q, two));
            let c =
                _mm256_slli_epi64::<62>(_mm256_and_si256(_mm256_add_epi64(q, _mm256_set1_epi64x(1)), two));
            (F64x4(_mm256_castsi256_pd(s)), F64x4(_mm256_castsi256_pd(c)))
        }
    }
}

impl Bits for F64x8 {
    #[inline(always)]
    fn flip(self, m: Self) -> Self {
        // SAFETY: an F64x4 or F64x8 exists only on a CPU with its features (module docs).
        F64x8(unsafe {
            _mm512_castsi512_pd(_mm512_xor_si512(_mm512_castpd_si512(self.0), _mm512_castpd_si512(m.0)))
        })
    }
    #[inline(always)]
    fn mask(self, m: Self) -> Self {
        // SAFETY: an F64x4 or F64x8 exists only on a CPU with its features (module docs).
        F64x8(unsafe {
            _mm512_castsi512_pd(_mm512_and_si512(_mm512_castpd_si512(self.0), _mm512_castpd_si512(m.0)))
        })
    }
    #[inline(always)]
    fn join(self, m: Self) -> Self {
        // SAFETY: an F64x4 or F64x8 exists only on a CPU with its features (module docs).
        F64x8(unsafe {
            _mm512_castsi512_pd(_mm512_or_si512(_mm512_castpd_si512(self.0), _mm512_castpd_si512(m.0)))
        })
    }
    #[inline(always)]
    fn low2(self) -> Self {
        self.mask(F64x8::splat(f64::from_bits(3)))
    }
    #[inline(always)]
    fn pick_odd(q: Self, a: Self, b: Self) -> Self {
        // SAFETY: an F64x4 or F64x8 exists only on a CPU with its features (module docs).
        F64x8(unsafe {
            let odd = _mm512_test_epi64_mask(_mm512_castpd_si512(q.0), _mm512_set1_epi64(1));
            _mm512_mask_blend_pd(odd, a.0, b.0)
        })
    }
    #[inline(always)]
    fn quadrant_signs(q: Self) -> (Self, Self) {
        // SAFETY: an F64x4 or F64x8 exists only on a CPU with its features (module docs).
        unsafe {
            let q = _mm512_castpd_si512(q.0);
            let two = _mm512_set1_epi64(2);
            let s = _mm512_slli_epi64::<62>(_mm512_and_si512(q, two));
            let c = _mm512_slli_epi64::<62>(_mm512_and_si512(_mm512_add_epi64(q, _mm512_set1_epi64(1)), two));
            (F64x8(_mm512_castsi512_pd(s)), F64x8(_mm512_castsi512_pd(c)))
        }
    }
}

/// |x| for the register types: the sign bit cleared.
#[inline(always)]
fn abs_bits<T: Bits>(x: T) -> T {
    x.mask(T::splat(f64::from_bits(!SIGN)))
}

/// |x| with the sign bit of `sign`, for the register types.
#[inline(always)]
fn copysign_bits<T: Bits>(x: T, sign: T) -> T {
    abs_bits(x).join(sign.mask(T::splat(-0.0)))
}

/// x^p lane by lane with the standard library's `powf`.
#[inline(always)]
fn powf_lanes<T: Real>(x: T, p: f64) -> T {
    let mut a = x.unpack();
    for v in &mut a {
        *v = v.powf(p);
    }
    T::pack(a)
}

/// The values of a slice shorter than the lanes, padded with zeros.
#[inline(always)]
fn load_padded<T: Real>(s: &[f64]) -> T {
    let mut a = [0.0; MAX_LANES];
    let n = s.len().min(MAX_LANES);
    a[..n].copy_from_slice(&s[..n]);
    T::pack(a)
}

impl Real for F64x4 {
    const WIDTH: usize = 4;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        // SAFETY: an F64x4 or F64x8 exists only on a CPU with its features (module docs).
        F64x4(unsafe { _mm256_set1_pd(v) })
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        sin_cos_kernel(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        abs_bits(self)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        // SAFETY: an F64x4 or F64x8 exists only on a CPU with its features (module docs). MAXPD returns its second operand unless
        // the first is greater: `o` where either is NaN, as `f64`'s and `Pack`'s.
        F64x4(unsafe { _mm256_max_pd(self.0, o.0) })
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        // SAFETY: as `max`.
        F64x4(unsafe { _mm256_min_pd(self.0, o.0) })
    }
    #[inline(always)]
    fn powf(self, p: f64) -> Self {
        powf_lanes(self, p)
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        copysign_bits(self, sign)
    }
    #[inline(always)]
    fn select_gt(self, t: Self, yes: Self, no: Self) -> Self {
        // SAFETY: an F64x4 or F64x8 exists only on a CPU with its features (module docs). GT_OQ is false where either is NaN.
        F64x4(unsafe { _mm256_blendv_pd(no.0, yes.0, _mm256_cmp_pd::<_CMP_GT_OQ>(self.0, t.0)) })
    }
    #[inline(always)]
    fn all_at_most(self, limit: f64) -> bool {
        // SAFETY: an F64x4 or F64x8 exists only on a CPU with its features (module docs).
        unsafe { _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LE_OQ>(self.0, _mm256_set1_pd(limit))) == 0xF }
    }
    #[inline(always)]
    fn all_finite(self) -> bool {
        // 0·x is ±0 for a finite x and NaN for ±∞ and NaN, as `Pack`'s
        // SAFETY: an F64x4 or F64x8 exists only on a CPU with its features (module docs).
        unsafe {
            let z = _mm256_setzero_pd();
            _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_EQ_OQ>(_mm256_mul_pd(z, self.0), z)) == 0xF
        }
    }
    #[inline(always)]
    fn pack(a: [f64; MAX_LANES]) -> Self {
        // SAFETY: see the module documentation; `a` holds 8 ≥ 4 values.
        F64x4(unsafe { _mm256_loadu_pd(a.as_ptr()) })
    }
    #[inline(always)]
    fn load(s: &[f64]) -> Self {
        match s.get(..4) {
            // SAFETY: see the module documentation; the slice holds 4 values.
            Some(s) => F64x4(unsafe { _mm256_loadu_pd(s.as_ptr()) }),
            None => load_padded(s),
        }
    }
    #[inline(always)]
    fn unpack(self) -> [f64; MAX_LANES] {
        let mut a = [0.0; MAX_LANES];
        // SAFETY: see the module documentation; `a` has room for 8 ≥ 4 values.
        unsafe { _mm256_storeu_pd(a.as_mut_ptr(), self.0) };
        let first = a[0];
        a[4..].fill(first);
        a
    }
    #[inline(always)]
    fn indices(self) -> [usize; MAX_LANES] {
        let mut i = [0i32; 4];
        // SAFETY: see the module documentation; `i` has room for 4 values.
        unsafe { _mm_storeu_si128(i.as_mut_ptr().cast(), _mm256_cvttpd_epi32(self.0)) };
        let mut a = [i[0] as usize; MAX_LANES];
        for (a, v) in a.iter_mut().zip(i) {
            *a = v as usize;
        }
        a
    }
}

impl Real for F64x8 {
    const WIDTH: usize = 8;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        // SAFETY: an F64x4 or F64x8 exists only on a CPU with its features (module docs).
        F64x8(unsafe { _mm512_set1_pd(v) })
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        sin_cos_kernel(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        abs_bits(self)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        // SAFETY: as F64x4's (VMAXPD has the same operand rule).
        F64x8(unsafe { _mm512_max_pd(self.0, o.0) })
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        // SAFETY: as F64x4's.
        F64x8(unsafe { _mm512_min_pd(self.0, o.0) })
    }
    #[inline(always)]
    fn powf(self, p: f64) -> Self {
        powf_lanes(self, p)
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        copysign_bits(self, sign)
    }
    #[inline(always)]
    fn select_gt(self, t: Self, yes: Self, no: Self) -> Self {
        // SAFETY: an F64x4 or F64x8 exists only on a CPU with its features (module docs). GT_OQ is false where either is NaN.
        F64x8(unsafe { _mm512_mask_blend_pd(_mm512_cmp_pd_mask::<_CMP_GT_OQ>(self.0, t.0), no.0, yes.0) })
    }
    #[inline(always)]
    fn all_at_most(self, limit: f64) -> bool {
        // SAFETY: an F64x4 or F64x8 exists only on a CPU with its features (module docs).
        unsafe { _mm512_cmp_pd_mask::<_CMP_LE_OQ>(self.0, _mm512_set1_pd(limit)) == 0xFF }
    }
    #[inline(always)]
    fn all_finite(self) -> bool {
        // SAFETY: an F64x4 or F64x8 exists only on a CPU with its features (module docs).
        unsafe {
            let z = _mm512_setzero_pd();
            _mm512_cmp_pd_mask::<_CMP_EQ_OQ>(_mm512_mul_pd(z, self.0), z) == 0xFF
        }
    }
    #[inline(always)]
    fn pack(a: [f64; MAX_LANES]) -> Self {
        // SAFETY: see the module documentation; `a` holds 8 values.
        F64x8(unsafe { _mm512_loadu_pd(a.as_ptr()) })
    }
    #[inline(always)]
    fn load(s: &[f64]) -> Self {
        match s.get(..8) {
            // SAFETY: see the module documentation; the slice holds 8 values.
            Some(s) => F64x8(unsafe { _mm512_loadu_pd(s.as_ptr()) }),
            None => load_padded(s),
        }
    }
    #[inline(always)]
    fn unpack(self) -> [f64; MAX_LANES] {
        let mut a = [0.0; MAX_LANES];
        // SAFETY: see the module documentation; `a` has room for 8 values.
        unsafe { _mm512_storeu_pd(a.as_mut_ptr(), self.0) };
        let first = a[0];
        a[8..].fill(first);
        a
    }
    #[inline(always)]
    fn indices(self) -> [usize; MAX_LANES] {
        let mut a = [0u64; MAX_LANES];
        // SAFETY: see the module documentation (AVX-512 DQ for the conversion); `a` has
        // room for 8 values.
        unsafe { _mm512_storeu_si512(a.as_mut_ptr().cast(), _mm512_cvttpd_epu64(self.0)) };
        let first = a[0];
        a[8..].fill(first);
        let mut out = [0usize; MAX_LANES];
        for (o, &v) in out.iter_mut().zip(&a) {
            // a loop, not an array map, whose closure may be left out of line
            *o = v as usize;
        }
        out
    }
}

const SIGN: u64 = 1 << 63;

#[cfg(test)]
mod tests {
    use super::super::{Pack, sin_cos};
    use super::*;

    /// Values that exercise every rule: signs, zeros of both signs, NaN, ±∞, tiny and
    /// huge magnitudes, every quadrant of the sine kernel.
    fn awkward() -> Vec<f64> {
        let mut v = vec![0.0, -0.0, 1.0, -1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e-310, -3e300];
        v.extend((0..200).map(|i| -25.0 + 0.2513 * i as f64));
        v.extend((0..50).map(|i| (i as f64 * 0.37).sin() * 1e-3));
        v
    }

    fn bits<const N: usize>(a: [f64; MAX_LANES]) -> [u64; N] {
        std::array::from_fn(|i| a[i].to_bits())
    }

    /// Every operation of `T` against `Pack<N>`, bit for bit, on shifted windows of
    /// awkward values.
    fn agrees_with_pack<T: Real, const N: usize>() {
        let v = awkward();
        let at = |s: usize| -> [f64; MAX_LANES] { std::array::from_fn(|i| v[(s + 3 * i) % v.len()]) };
        for s in 0..v.len() {
            let (a, b, c) = (at(s), at(s + 1), at(s + 7));
            let (x, y, z) = (T::pack(a), T::pack(b), T::pack(c));
            let (p, q, r) = (Pack::<N>::pack(a), Pack::<N>::pack(b), Pack::<N>::pack(c));
            let same = |t: T, u: Pack<N>, what: &str| {
                assert_eq!(bits::<N>(t.unpack()), bits::<N>(u.unpack()), "{what} at {s}: {t:?} vs {u:?}");
            };
            same(x + y, p + q, "+");
            same(x - y, p - q, "-");
            same(x * y, p * q, "*");
            same(x / y, p / q, "/");
            same(-x, -p, "neg");
            same(x.abs(), p.abs(), "abs");
            same(x.max(y), p.max(q), "max");
            same(x.min(y), p.min(q), "min");
            same(x.abs().powf(1.5), p.abs().powf(1.5), "powf");
            same(x.copysign(y), p.copysign(q), "copysign");
            same(x.select_gt(y, z, x), p.select_gt(q, r, p), "select_gt");
            let (sx, cx) = x.sin_cos();
            let (sp, cp) = p.sin_cos();
            same(sx, sp, "sin");
            same(cx, cp, "cos");
            for (l, &al) in a.iter().enumerate().take(N) {
                let (s1, c1) = sin_cos(al);
                assert_eq!(
                    (sx.unpack()[l].to_bits(), cx.unpack()[l].to_bits()),
                    (s1.to_bits(), c1.to_bits())
                );
            }
            assert_eq!(x.all_finite(), p.all_finite(), "all_finite at {s}");
            let index =
                |v: [f64; MAX_LANES]| v.map(|x| if x.is_finite() { (x.abs() * 1e3) % 2e9 } else { 7.0 });
            let (ix, ip) = (T::pack(index(a)).indices(), Pack::<N>::pack(index(a)).indices());
            assert_eq!(ix[..N], ip[..N], "indices at {s}");
            assert_eq!(x.all_at_most(0.5), p.all_at_most(0.5), "all_at_most at {s}");
            let mut acc = x;
            acc += y;
            acc -= z;
            acc *= y;
            let mut pacc = p;
            pacc += q;
            pacc -= r;
            pacc *= q;
            same(acc, pacc, "assign ops");
            same(T::load(&a[..N]), Pack::<N>::load(&a[..N]), "load");
            same(T::load(&a[..N - 1]), Pack::<N>::load(&a[..N - 1]), "short load");
            assert_eq!(bits::<N>(T::splat(a[0]).unpack()), [a[0].to_bits(); N], "splat at {s}");
        }
    }

    #[test]
    #[cfg_attr(not(tillvib_cpu_has_avx2), ignore = "this CPU has no AVX2")]
    fn avx_lanes_do_what_the_plain_lanes_do() {
        let _token: Avx2Token = Avx2Token::detect().expect("the build script found AVX2 and FMA on this CPU");
        agrees_with_pack::<F64x4, 4>();
    }

    #[test]
    #[cfg_attr(not(tillvib_cpu_has_avx512), ignore = "this CPU has no AVX-512")]
    fn avx512_lanes_do_what_the_plain_lanes_do() {
        let _token: Avx512Token = Avx512Token::detect().expect("the build script found AVX-512 on this CPU");
        agrees_with_pack::<F64x8, 8>();
    }

    #[test]
    #[cfg_attr(not(tillvib_cpu_has_avx2), ignore = "this CPU has no AVX2")]
    fn unpack_repeats_lane_zero_beyond_the_width() {
        let _token: Avx2Token = Avx2Token::detect().expect("the build script found AVX2 and FMA on this CPU");
        let a = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0];
        assert_eq!(F64x4::pack(a).unpack(), [1.0, 2.0, 3.0, 4.0, 1.0, 1.0, 1.0, 1.0]);
    }
}
