//! Two `f64` lanes: the packed arithmetic of the pair and particle kernels.
//!
//! Every operation is the IEEE operation of each lane (correctly rounded add, subtract,
//! multiply, divide and square root; no fused multiply-add), so a kernel written on lanes
//! gives bitwise the numbers of the same kernel written on scalars, two at a time. What it
//! buys is the packed square root and division: on x86-64 one `sqrtpd` or `divpd` costs
//! about what one `sqrtsd` or `divsd` does, and those two dominate the pair kernels.
//!
//! The type wraps an SSE2 register on x86-64 (SSE2 is part of the x86-64 baseline, so no
//! run-time detection is needed); elsewhere it is a plain pair of scalars with the same
//! semantics. Written with explicit intrinsics because the compiler, left to vectorise
//! element-wise loops over small arrays, spills and shuffles far more (measured: about 40%
//! more instructions per pair). Masks are lanes too, all bits set where a comparison holds.

#![allow(unused_unsafe)] // SSE2 intrinsics are safe to call from Rust 1.87 on, unsafe before.

use glam::DVec3;
use std::ops::{Add, BitAnd, BitOr, BitXor, Div, Mul, Neg, Sub};

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

/// Two `f64` lanes (or two lane masks).
#[derive(Clone, Copy, Debug)]
#[cfg(target_arch = "x86_64")]
pub struct F2(__m128d);

/// Two `f64` lanes (or two lane masks).
#[derive(Clone, Copy, Debug)]
#[cfg(not(target_arch = "x86_64"))]
pub struct F2([f64; 2]);

#[cfg(target_arch = "x86_64")]
macro_rules! binary {
    ($trait:ident, $method:ident, $intrinsic:ident, $op:tt) => {
        impl $trait for F2 {
            type Output = F2;
            #[inline(always)]
            fn $method(self, rhs: F2) -> F2 {
                F2(unsafe { $intrinsic(self.0, rhs.0) })
            }
        }
    };
}

#[cfg(not(target_arch = "x86_64"))]
macro_rules! binary {
    ($trait:ident, $method:ident, $intrinsic:ident, $op:tt) => {
        impl $trait for F2 {
            type Output = F2;
            #[inline(always)]
            fn $method(self, rhs: F2) -> F2 {
                F2([self.0[0] $op rhs.0[0], self.0[1] $op rhs.0[1]])
            }
        }
    };
}

binary!(Add, add, _mm_add_pd, +);
binary!(Sub, sub, _mm_sub_pd, -);
binary!(Mul, mul, _mm_mul_pd, *);
binary!(Div, div, _mm_div_pd, /);

#[cfg(not(target_arch = "x86_64"))]
fn bits(f: impl Fn(u64, u64) -> u64, a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [
        f64::from_bits(f(a[0].to_bits(), b[0].to_bits())),
        f64::from_bits(f(a[1].to_bits(), b[1].to_bits())),
    ]
}

impl BitAnd for F2 {
    type Output = F2;
    /// Bitwise and: with a mask, keeps the lanes where it is set and zeroes the others.
    #[inline(always)]
    fn bitand(self, rhs: F2) -> F2 {
        #[cfg(target_arch = "x86_64")]
        return F2(unsafe { _mm_and_pd(self.0, rhs.0) });
        #[cfg(not(target_arch = "x86_64"))]
        return F2(bits(|a, b| a & b, self.0, rhs.0));
    }
}

impl BitOr for F2 {
    type Output = F2;
    /// Bitwise or: the union of two masks.
    #[inline(always)]
    fn bitor(self, rhs: F2) -> F2 {
        #[cfg(target_arch = "x86_64")]
        return F2(unsafe { _mm_or_pd(self.0, rhs.0) });
        #[cfg(not(target_arch = "x86_64"))]
        return F2(bits(|a, b| a | b, self.0, rhs.0));
    }
}

impl Neg for F2 {
    type Output = F2;
    /// Flips the sign bits, as scalar negation does (not `0 - x`, which differs at zero).
    #[inline(always)]
    fn neg(self) -> F2 {
        #[cfg(target_arch = "x86_64")]
        return F2(unsafe { _mm_xor_pd(self.0, _mm_set1_pd(-0.0)) });
        #[cfg(not(target_arch = "x86_64"))]
        return F2([-self.0[0], -self.0[1]]);
    }
}

impl F2 {
    /// Lanes `[a, b]`.
    #[inline(always)]
    pub fn new(a: f64, b: f64) -> F2 {
        #[cfg(target_arch = "x86_64")]
        return F2(unsafe { _mm_set_pd(b, a) });
        #[cfg(not(target_arch = "x86_64"))]
        return F2([a, b]);
    }

    /// Both lanes `v`.
    #[inline(always)]
    pub fn splat(v: f64) -> F2 {
        F2::new(v, v)
    }

    /// Both lanes `+0.0`.
    #[inline(always)]
    pub fn zero() -> F2 {
        F2::splat(0.0)
    }

    /// The lanes as an array.
    #[inline(always)]
    pub fn to_array(self) -> [f64; 2] {
        #[cfg(target_arch = "x86_64")]
        return unsafe {
            [
                _mm_cvtsd_f64(self.0),
                _mm_cvtsd_f64(_mm_unpackhi_pd(self.0, self.0)),
            ]
        };
        #[cfg(not(target_arch = "x86_64"))]
        return self.0;
    }

    /// Lane `l`.
    #[inline(always)]
    pub fn lane(self, l: usize) -> f64 {
        self.to_array()[l]
    }

    /// `[a[0], b[0]]`.
    #[inline(always)]
    pub fn unpack_lo(a: F2, b: F2) -> F2 {
        #[cfg(target_arch = "x86_64")]
        return F2(unsafe { _mm_unpacklo_pd(a.0, b.0) });
        #[cfg(not(target_arch = "x86_64"))]
        return F2([a.0[0], b.0[0]]);
    }

    /// `[a[1], b[1]]`.
    #[inline(always)]
    pub fn unpack_hi(a: F2, b: F2) -> F2 {
        #[cfg(target_arch = "x86_64")]
        return F2(unsafe { _mm_unpackhi_pd(a.0, b.0) });
        #[cfg(not(target_arch = "x86_64"))]
        return F2([a.0[1], b.0[1]]);
    }

    /// Correctly rounded square root of each lane.
    #[inline(always)]
    pub fn sqrt(self) -> F2 {
        #[cfg(target_arch = "x86_64")]
        return F2(unsafe { _mm_sqrt_pd(self.0) });
        #[cfg(not(target_arch = "x86_64"))]
        return F2([self.0[0].sqrt(), self.0[1].sqrt()]);
    }

    /// Mask of `self < rhs` (false where either is NaN).
    #[inline(always)]
    pub fn lt(self, rhs: F2) -> F2 {
        #[cfg(target_arch = "x86_64")]
        return F2(unsafe { _mm_cmplt_pd(self.0, rhs.0) });
        #[cfg(not(target_arch = "x86_64"))]
        return F2::new(mask(self.0[0] < rhs.0[0]), mask(self.0[1] < rhs.0[1]));
    }

    /// Mask of `self > rhs` (false where either is NaN).
    #[inline(always)]
    pub fn gt(self, rhs: F2) -> F2 {
        rhs.lt(self)
    }

    /// Mask of `self >= rhs` (false where either is NaN).
    #[inline(always)]
    pub fn ge(self, rhs: F2) -> F2 {
        #[cfg(target_arch = "x86_64")]
        return F2(unsafe { _mm_cmpge_pd(self.0, rhs.0) });
        #[cfg(not(target_arch = "x86_64"))]
        return F2::new(mask(self.0[0] >= rhs.0[0]), mask(self.0[1] >= rhs.0[1]));
    }

    /// `if self < rhs { self } else { rhs }` in each lane (`minpd`: `rhs` where either is
    /// NaN or both are zero, whatever their signs).
    #[inline(always)]
    pub fn min(self, rhs: F2) -> F2 {
        #[cfg(target_arch = "x86_64")]
        return F2(unsafe { _mm_min_pd(self.0, rhs.0) });
        #[cfg(not(target_arch = "x86_64"))]
        return F2::select(self.lt(rhs), self, rhs);
    }

    /// `if self > rhs { self } else { rhs }` in each lane (`maxpd`: `rhs` where either is
    /// NaN or both are zero, whatever their signs).
    #[inline(always)]
    pub fn max(self, rhs: F2) -> F2 {
        #[cfg(target_arch = "x86_64")]
        return F2(unsafe { _mm_max_pd(self.0, rhs.0) });
        #[cfg(not(target_arch = "x86_64"))]
        return F2::select(self.gt(rhs), self, rhs);
    }

    /// Mask of the lanes that are NaN.
    #[inline(always)]
    pub fn is_nan(self) -> F2 {
        #[cfg(target_arch = "x86_64")]
        return F2(unsafe { _mm_cmpunord_pd(self.0, self.0) });
        #[cfg(not(target_arch = "x86_64"))]
        return F2::new(mask(self.0[0].is_nan()), mask(self.0[1].is_nan()));
    }

    /// Where `mask` is set, `if_set`, elsewhere `otherwise`: a bitwise select.
    #[inline(always)]
    pub fn select(mask: F2, if_set: F2, otherwise: F2) -> F2 {
        #[cfg(target_arch = "x86_64")]
        return F2(unsafe {
            _mm_or_pd(
                _mm_and_pd(mask.0, if_set.0),
                _mm_andnot_pd(mask.0, otherwise.0),
            )
        });
        #[cfg(not(target_arch = "x86_64"))]
        return F2(bits(|m, x| m & x, mask.0, if_set.0)).or(F2(bits(
            |m, o| !m & o,
            mask.0,
            otherwise.0,
        )));
    }

    #[cfg(not(target_arch = "x86_64"))]
    fn or(self, rhs: F2) -> F2 {
        F2(bits(|a, b| a | b, self.0, rhs.0))
    }

    /// Which lanes of a mask are set: bit 0 for lane 0, bit 1 for lane 1.
    #[inline(always)]
    pub fn bitmask(self) -> u32 {
        #[cfg(target_arch = "x86_64")]
        return unsafe { _mm_movemask_pd(self.0) as u32 };
        #[cfg(not(target_arch = "x86_64"))]
        return (self.0[0].is_sign_negative() as u32)
            | ((self.0[1].is_sign_negative() as u32) << 1);
    }

    /// Whether lane `l` of a mask is set.
    #[inline(always)]
    pub fn is_set(self, l: usize) -> bool {
        self.bitmask() & (1 << l) != 0
    }
}

#[cfg(not(target_arch = "x86_64"))]
fn mask(t: bool) -> f64 {
    f64::from_bits(if t { u64::MAX } else { 0 })
}

/// A packed width of `f64` lanes, for kernels written once for two lanes ([`F2`]) and four
/// ([`F4`], AVX): every operation is the IEEE operation of each lane, so a kernel gives each
/// lane bitwise the same number whatever the width it runs at.
pub(crate) trait Lanes:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + BitAnd<Output = Self>
    + BitOr<Output = Self>
{
    /// How many lanes.
    const N: usize;
    /// Lane `l` is `f(l)`, called for `l = 0, 1, ...` in order.
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self;
    /// Every lane `v`.
    fn splat(v: f64) -> Self;
    /// Every lane `+0.0`.
    #[inline(always)]
    fn zero() -> Self {
        Self::splat(0.0)
    }
    /// Lane `l` holds `l`.
    // Used by the tests alone since the fused sweep stopped counting pairs in lanes.
    #[allow(dead_code)]
    #[inline(always)]
    fn iota() -> Self {
        Self::from_fn(|l| l as f64)
    }
    /// Lane `l`.
    fn lane(self, l: usize) -> f64;
    /// Correctly rounded square root of each lane.
    fn sqrt(self) -> Self;
    /// Mask of `self < rhs` (false where either is NaN).
    fn lt(self, rhs: Self) -> Self;
    /// Mask of `self > rhs` (false where either is NaN).
    #[inline(always)]
    fn gt(self, rhs: Self) -> Self {
        rhs.lt(self)
    }
    /// Mask of `self >= rhs` (false where either is NaN).
    fn ge(self, rhs: Self) -> Self;
    /// `if self < rhs { self } else { rhs }` in each lane.
    fn min(self, rhs: Self) -> Self;
    /// `if self > rhs { self } else { rhs }` in each lane.
    fn max(self, rhs: Self) -> Self;
    /// Where `mask` is set, `if_set`, elsewhere `otherwise`; each lane of `mask` is all ones
    /// or all zeros (a comparison's result).
    fn select(mask: Self, if_set: Self, otherwise: Self) -> Self;
    /// Which lanes of a mask are set: bit `l` for lane `l`.
    fn bitmask(self) -> u32;
    /// Whether lane `l` of a mask is set.
    #[inline(always)]
    fn is_set(self, l: usize) -> bool {
        self.bitmask() & (1 << l) != 0
    }
    /// The two numbers `[x, y]` side by side at `at(l)`, for each lane `l`, as the lanes of
    /// every `x` and of every `y`: one load of both per lane and a transpose, where setting
    /// the lanes one number at a time takes a load and an insert each. Only loads and
    /// shuffles: the lanes hold the numbers' exact bits.
    ///
    /// # Safety
    /// Every `at(l)` must point to two readable `f64`.
    unsafe fn load_pairs(at: impl FnMut(usize) -> *const f64) -> (Self, Self);
}

impl Lanes for F2 {
    const N: usize = 2;
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> F2 {
        let a = f(0);
        F2::new(a, f(1))
    }
    #[inline(always)]
    fn splat(v: f64) -> F2 {
        F2::splat(v)
    }
    #[inline(always)]
    fn lane(self, l: usize) -> f64 {
        F2::lane(self, l)
    }
    #[inline(always)]
    fn sqrt(self) -> F2 {
        F2::sqrt(self)
    }
    #[inline(always)]
    fn lt(self, rhs: F2) -> F2 {
        F2::lt(self, rhs)
    }
    #[inline(always)]
    fn ge(self, rhs: F2) -> F2 {
        F2::ge(self, rhs)
    }
    #[inline(always)]
    fn min(self, rhs: F2) -> F2 {
        F2::min(self, rhs)
    }
    #[inline(always)]
    fn max(self, rhs: F2) -> F2 {
        F2::max(self, rhs)
    }
    #[inline(always)]
    fn select(mask: F2, if_set: F2, otherwise: F2) -> F2 {
        F2::select(mask, if_set, otherwise)
    }
    #[inline(always)]
    fn bitmask(self) -> u32 {
        F2::bitmask(self)
    }
    #[inline(always)]
    unsafe fn load_pairs(mut at: impl FnMut(usize) -> *const f64) -> (F2, F2) {
        let (p, q) = (at(0), at(1));
        // SAFETY: the caller's promise.
        #[cfg(target_arch = "x86_64")]
        let (a, b) = unsafe { (F2(_mm_loadu_pd(p)), F2(_mm_loadu_pd(q))) };
        #[cfg(not(target_arch = "x86_64"))]
        let (a, b) = unsafe { (F2([*p, *p.add(1)]), F2([*q, *q.add(1)])) };
        (F2::unpack_lo(a, b), F2::unpack_hi(a, b))
    }
}

/// Whether the kernels take the four-lane AVX path ([`F4`]): 0 not asked yet, 1 no, 2 yes.
#[cfg(target_arch = "x86_64")]
static AVX: std::sync::atomic::AtomicU8 = std::sync::atomic::AtomicU8::new(0);

/// Runs every lane kernel on two lanes from now on, even where the CPU has AVX (`tumble run
/// --two-lanes`). The results are bitwise those of four lanes, only slower: this exists so
/// that a run can show it, on a machine that would otherwise only ever take the AVX path.
pub fn use_two_lanes() {
    #[cfg(target_arch = "x86_64")]
    AVX.store(1, std::sync::atomic::Ordering::Relaxed);
}

/// Whether this CPU runs AVX, so that kernels may take the four-lane path ([`F4`]). Asked of
/// the CPU once and kept (unless [`use_two_lanes`] said no first): the one place where the
/// lane width of the kernels is decided.
#[cfg(target_arch = "x86_64")]
#[inline]
pub(crate) fn avx() -> bool {
    use std::sync::atomic::Ordering;
    match AVX.load(Ordering::Relaxed) {
        0 => {
            let yes = std::is_x86_feature_detected!("avx");
            AVX.store(1 + yes as u8, Ordering::Relaxed);
            yes
        }
        known => known == 2,
    }
}

/// Four `f64` lanes (or four lane masks) in an AVX register: the same IEEE operations as
/// [`F2`], twice as many per instruction (AVX has no fused multiply-add: FMA is a separate
/// extension, never enabled here, so products are rounded before they are added as on two
/// lanes).
///
/// Every method executes AVX instructions: use it only inside a function compiled with
/// `#[target_feature(enable = "avx")]`, reached after [`avx`] said yes (the methods are
/// inlined there, which is also what lets the intrinsics inline).
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy, Debug)]
pub(crate) struct F4(__m256d);

#[cfg(target_arch = "x86_64")]
macro_rules! binary4 {
    ($trait:ident, $method:ident, $intrinsic:ident) => {
        impl $trait for F4 {
            type Output = F4;
            #[inline(always)]
            fn $method(self, rhs: F4) -> F4 {
                // SAFETY: AVX is enabled where F4 is used (see the type).
                F4(unsafe { $intrinsic(self.0, rhs.0) })
            }
        }
    };
}

#[cfg(target_arch = "x86_64")]
binary4!(Add, add, _mm256_add_pd);
#[cfg(target_arch = "x86_64")]
binary4!(Sub, sub, _mm256_sub_pd);
#[cfg(target_arch = "x86_64")]
binary4!(Mul, mul, _mm256_mul_pd);
#[cfg(target_arch = "x86_64")]
binary4!(Div, div, _mm256_div_pd);
#[cfg(target_arch = "x86_64")]
binary4!(BitAnd, bitand, _mm256_and_pd);
#[cfg(target_arch = "x86_64")]
binary4!(BitOr, bitor, _mm256_or_pd);
// The bits that differ: the per-particle sweeps compare rates bit for bit with it.
#[cfg(target_arch = "x86_64")]
binary4!(BitXor, bitxor, _mm256_xor_pd);

#[cfg(target_arch = "x86_64")]
impl Neg for F4 {
    type Output = F4;
    /// Flips the sign bits, as scalar negation does.
    #[inline(always)]
    fn neg(self) -> F4 {
        // SAFETY: AVX is enabled where F4 is used (see the type).
        F4(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
    }
}

// SAFETY (every block below): AVX is enabled where F4 is used (see the type).
#[cfg(target_arch = "x86_64")]
impl Lanes for F4 {
    const N: usize = 4;
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> F4 {
        let (a, b, c, d) = (f(0), f(1), f(2), f(3));
        F4(unsafe { _mm256_set_pd(d, c, b, a) })
    }
    #[inline(always)]
    fn splat(v: f64) -> F4 {
        F4(unsafe { _mm256_set1_pd(v) })
    }
    #[inline(always)]
    fn lane(self, l: usize) -> f64 {
        let mut out = [0.0; 4];
        unsafe { _mm256_storeu_pd(out.as_mut_ptr(), self.0) };
        out[l]
    }
    #[inline(always)]
    fn sqrt(self) -> F4 {
        F4(unsafe { _mm256_sqrt_pd(self.0) })
    }
    #[inline(always)]
    fn lt(self, rhs: F4) -> F4 {
        // Ordered, as `cmpltpd`: false where either is NaN.
        F4(unsafe { _mm256_cmp_pd::<_CMP_LT_OS>(self.0, rhs.0) })
    }
    #[inline(always)]
    fn ge(self, rhs: F4) -> F4 {
        // Ordered, as `cmpgepd` (`cmplepd` with the operands swapped).
        F4(unsafe { _mm256_cmp_pd::<_CMP_GE_OS>(self.0, rhs.0) })
    }
    #[inline(always)]
    fn min(self, rhs: F4) -> F4 {
        // `vminpd`: `rhs` where either is NaN or both are zero, as `minpd`.
        F4(unsafe { _mm256_min_pd(self.0, rhs.0) })
    }
    #[inline(always)]
    fn max(self, rhs: F4) -> F4 {
        F4(unsafe { _mm256_max_pd(self.0, rhs.0) })
    }
    #[inline(always)]
    fn select(mask: F4, if_set: F4, otherwise: F4) -> F4 {
        // One blend where F2 takes and, and-not and or: the same lanes for a mask of all ones
        // or all zeros in each lane, which is what comparisons (and their `&`, `|`) make.
        F4(unsafe { _mm256_blendv_pd(otherwise.0, if_set.0, mask.0) })
    }
    #[inline(always)]
    fn bitmask(self) -> u32 {
        unsafe { _mm256_movemask_pd(self.0) as u32 }
    }
    #[inline(always)]
    unsafe fn load_pairs(mut at: impl FnMut(usize) -> *const f64) -> (F4, F4) {
        let (p0, p1, p2, p3) = (at(0), at(1), at(2), at(3));
        // SAFETY: the caller's promise. `[x0, y0 | x2, y2]` and `[x1, y1 | x3, y3]`, whose
        // unpacks within each half are `[x0, x1 | x2, x3]` and `[y0, y1 | y2, y3]`.
        unsafe {
            let a = _mm256_loadu2_m128d(p2, p0);
            let b = _mm256_loadu2_m128d(p3, p1);
            (F4(_mm256_unpacklo_pd(a, b)), F4(_mm256_unpackhi_pd(a, b)))
        }
    }
}

/// Loads and stores of four consecutive records of `f64` (one, two or three numbers each) as
/// lanes, lane `l` the record `l`: only moves and shuffles, so the lanes hold the records'
/// exact bits. For the per-particle sweeps, whose arrays hold one record per particle (a
/// number, a `DVec2`, an angle with its axis).
///
/// The whole-register loads and the shuffles are kept apart by [`opaque`]: left to itself
/// the compiler recombines them into a load and an insert per number, and the stores into
/// stores of halves and quarters (measured: 17 instructions to store four angles where these
/// take 9).
///
/// # Safety (every method)
/// The CPU runs AVX (see [`F4`]), and `p` points to `4 * width` readable (for a load) or
/// writable (for a store) `f64`, where `width` is the record's count of numbers.
#[cfg(target_arch = "x86_64")]
impl F4 {
    /// Lanes `p[0..4]`.
    #[inline(always)]
    pub(crate) unsafe fn load(p: *const f64) -> F4 {
        F4(unsafe { _mm256_loadu_pd(p) })
    }

    /// Writes the lanes to `p[0..4]`.
    #[inline(always)]
    pub(crate) unsafe fn store(self, p: *mut f64) {
        unsafe { _mm256_storeu_pd(p, self.0) }
    }

    /// Of four records `[x, y]` at `p`, the lanes of the `x` and of the `y`.
    #[target_feature(enable = "avx")]
    #[inline]
    pub(crate) unsafe fn load2(p: *const f64) -> (F4, F4) {
        unsafe {
            let m0 = opaque(_mm256_loadu_pd(p)); // [x0, y0, x1, y1]
            let m1 = opaque(_mm256_loadu_pd(p.add(4))); // [x2, y2, x3, y3]
            let a = _mm256_permute2f128_pd::<0x20>(m0, m1); // [x0, y0, x2, y2]
            let b = _mm256_permute2f128_pd::<0x31>(m0, m1); // [x1, y1, x3, y3]
            (F4(_mm256_unpacklo_pd(a, b)), F4(_mm256_unpackhi_pd(a, b)))
        }
    }

    /// Writes lanes `x` and `y` as four records `[x, y]` at `p` (the inverse of
    /// [`load2`](Self::load2)).
    #[target_feature(enable = "avx")]
    #[inline]
    pub(crate) unsafe fn store2(x: F4, y: F4, p: *mut f64) {
        unsafe {
            let a = opaque(_mm256_unpacklo_pd(x.0, y.0)); // [x0, y0, x2, y2]
            let b = opaque(_mm256_unpackhi_pd(x.0, y.0)); // [x1, y1, x3, y3]
            _mm256_storeu_pd(p, opaque(_mm256_permute2f128_pd::<0x20>(a, b)));
            _mm256_storeu_pd(p.add(4), opaque(_mm256_permute2f128_pd::<0x31>(a, b)));
        }
    }

    /// Of four records `[t, x, y]` at `p`, the lanes of the `t`, of the `x` and of the `y`.
    #[target_feature(enable = "avx")]
    #[inline]
    pub(crate) unsafe fn load3(p: *const f64) -> (F4, F4, F4) {
        unsafe {
            let m0 = opaque(_mm256_loadu_pd(p)); // [t0, x0, y0, t1]
            let m1 = opaque(_mm256_loadu_pd(p.add(4))); // [x1, y1, t2, x2]
            let m2 = opaque(_mm256_loadu_pd(p.add(8))); // [y2, t3, x3, y3]
            let a = _mm256_blend_pd::<0b1100>(m0, m1); // [t0, x0, t2, x2]
            let b = _mm256_permute2f128_pd::<0x21>(m0, m2); // [y0, t1, y2, t3]
            let c = _mm256_blend_pd::<0b1100>(m1, m2); // [x1, y1, x3, y3]
            (
                F4(_mm256_shuffle_pd::<0b1010>(a, b)),
                F4(_mm256_shuffle_pd::<0b0101>(a, c)),
                F4(_mm256_shuffle_pd::<0b1010>(b, c)),
            )
        }
    }

    /// Writes lanes `t`, `x` and `y` as four records `[t, x, y]` at `p` (the inverse of
    /// [`load3`](Self::load3)).
    #[target_feature(enable = "avx")]
    #[inline]
    pub(crate) unsafe fn store3(t: F4, x: F4, y: F4, p: *mut f64) {
        unsafe {
            let a = opaque(_mm256_shuffle_pd::<0b0000>(t.0, x.0)); // [t0, x0, t2, x2]
            let b = opaque(_mm256_shuffle_pd::<0b1010>(y.0, t.0)); // [y0, t1, y2, t3]
            let c = opaque(_mm256_shuffle_pd::<0b1111>(x.0, y.0)); // [x1, y1, x3, y3]
            _mm256_storeu_pd(p, opaque(_mm256_permute2f128_pd::<0x20>(a, b)));
            _mm256_storeu_pd(p.add(4), opaque(_mm256_blend_pd::<0b1100>(c, a)));
            _mm256_storeu_pd(p.add(8), opaque(_mm256_permute2f128_pd::<0x31>(b, c)));
        }
    }

    /// Mask of the lanes that are NaN.
    #[inline(always)]
    pub(crate) fn is_nan(self) -> F4 {
        // SAFETY: AVX is enabled where F4 is used (see the type).
        F4(unsafe { _mm256_cmp_pd::<_CMP_UNORD_Q>(self.0, self.0) })
    }
}

/// `x` itself, through an empty `asm!` block: the compiler cannot see where the register
/// came from or what it becomes, so it keeps a whole-register load or store and the shuffles
/// beside it as written (no instruction is emitted).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
fn opaque(mut x: __m256d) -> __m256d {
    // SAFETY: an empty block that reads and writes only the register.
    unsafe {
        std::arch::asm!(
            "/* {0} */",
            inout(ymm_reg) x,
            options(pure, nomem, nostack, preserves_flags)
        );
    }
    x
}

/// Defines `fn NAME(args) -> R` that calls `BODY(args)` compiled for AVX where the CPU runs it
/// (chosen at run time) and as it is elsewhere. `BODY` is `#[inline(always)]` two-lane code:
/// compiled for AVX it runs the same IEEE operations in the VEX encoding, whose three
/// operands spare the register copies of SSE2's two-operand forms, so the bits are the same
/// in fewer instructions.
///
/// `= BODY, avx: AVX_BODY;` calls `AVX_BODY(args)` (compiled for AVX) where the CPU runs AVX
/// instead: code on four lanes that gives the same bits as `BODY`.
macro_rules! compiled_for_avx {
    ($(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) -> $ret:ty = $body:path;) => {
        $crate::lanes::compiled_for_avx! {
            $(#[$meta])* $vis fn $name($($arg: $ty),*) -> $ret = $body, avx: $body;
        }
    };
    ($(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) -> $ret:ty = $body:path, avx: $avx_body:path;) => {
        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) -> $ret {
            /// `AVX_BODY` compiled for AVX.
            ///
            /// # Safety
            /// The CPU runs AVX.
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx")]
            unsafe fn avx($($arg: $ty),*) -> $ret {
                $avx_body($($arg),*)
            }
            #[cfg(target_arch = "x86_64")]
            if crate::lanes::avx() {
                // SAFETY: the CPU runs AVX.
                return unsafe { avx($($arg),*) };
            }
            $body($($arg),*)
        }
    };
}
pub(crate) use compiled_for_avx;

/// Lanes that add per-lane rows to memory: four lane values `a`, `b`, `c`, `d` as the row
/// `[a_l, b_l, c_l, d_l]` of each lane `l`, added to four `f64` side by side (a per-particle
/// record of sums), and its opposite `[-a_l, -b_l, -d_l, -c_l]` (negated, the last two
/// swapped) to four others. The rows come out of the lanes by one transpose (shuffles only),
/// the opposite from the row by a swap and a sign flip, and each is added with one packed
/// addition: the same IEEE additions, lane by lane, as adding each number on its own (and
/// negation is a sign flip there too), in fewer instructions.
pub(crate) trait AddRows: Lanes {
    /// For each lane `l` in order: adds `[a_l, b_l, c_l, d_l]` (`v = [a, b, c, d]`) to the
    /// four `f64` at `at_first(l)`, then `[-a_l, -b_l, -d_l, -c_l]` to those at
    /// `at_second(l)` (so a record named twice gets its additions in that order).
    ///
    /// # Safety
    /// Every pointer must point to four writable `f64`, aligned to 32 bytes, that nothing
    /// else reads or writes meanwhile.
    unsafe fn add_rows(
        at_first: impl FnMut(usize) -> *mut f64,
        v: [Self; 4],
        at_second: impl FnMut(usize) -> *mut f64,
    );
}

impl AddRows for F2 {
    #[inline(always)]
    unsafe fn add_rows(
        mut at_first: impl FnMut(usize) -> *mut f64,
        v: [F2; 4],
        mut at_second: impl FnMut(usize) -> *mut f64,
    ) {
        // Rows of lanes 0 and 1, each as two halves `[a, b]` and `[c, d]`.
        let rows = [
            (F2::unpack_lo(v[0], v[1]), F2::unpack_lo(v[2], v[3])),
            (F2::unpack_hi(v[0], v[1]), F2::unpack_hi(v[2], v[3])),
        ];
        for (l, (ab, cd)) in rows.into_iter().enumerate() {
            // SAFETY: the caller's promise.
            unsafe {
                add_row2(at_first(l), (ab, cd));
                // `[d, c]`: the high lane of `cd`, then its low one.
                let dc = F2::unpack_lo(F2::unpack_hi(cd, cd), cd);
                add_row2(at_second(l), (-ab, -dc));
            }
        }
    }
}

/// Adds the row `lo, hi` to the four `f64` at `p` (the row first, as a compiled `+=` takes
/// its operands: where both are NaN, x86 keeps the first one's payload).
///
/// # Safety
/// As [`AddRows::add_rows`].
#[inline(always)]
unsafe fn add_row2(p: *mut f64, (lo, hi): (F2, F2)) {
    // SAFETY: the caller's promise.
    #[cfg(target_arch = "x86_64")]
    unsafe {
        _mm_store_pd(p, _mm_add_pd(lo.0, _mm_load_pd(p)));
        _mm_store_pd(p.add(2), _mm_add_pd(hi.0, _mm_load_pd(p.add(2))));
    }
    #[cfg(not(target_arch = "x86_64"))]
    unsafe {
        for (k, x) in lo.0.iter().chain(&hi.0).enumerate() {
            *p.add(k) = x + *p.add(k);
        }
    }
}

#[cfg(target_arch = "x86_64")]
impl AddRows for F4 {
    #[inline(always)]
    unsafe fn add_rows(
        mut at_first: impl FnMut(usize) -> *mut f64,
        v: [F4; 4],
        mut at_second: impl FnMut(usize) -> *mut f64,
    ) {
        let rows = rows4(v);
        // SAFETY: the caller's promise; AVX is enabled where F4 is used.
        unsafe {
            for (l, row) in rows.into_iter().enumerate() {
                add_row4(at_first(l), row);
                add_row4(at_second(l), opposite4(row));
            }
        }
    }
}

/// The rows `[a_l, b_l, c_l, d_l]` of the four lanes of `[a, b, c, d]`: a 4 x 4 transpose,
/// whose unpacks pair lanes 0 and 1 (and 2 and 3) within each half and whose permutes take
/// the halves apart. (Functions, not closures: a closure is not compiled for the target
/// features of the function it is written in, so its intrinsics would not inline there.)
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn rows4(v: [F4; 4]) -> [__m256d; 4] {
    // SAFETY: AVX is enabled where F4 is used (see the type).
    unsafe {
        let ab_even = _mm256_unpacklo_pd(v[0].0, v[1].0); // [a0 b0 | a2 b2]
        let ab_odd = _mm256_unpackhi_pd(v[0].0, v[1].0); // [a1 b1 | a3 b3]
        let cd_even = _mm256_unpacklo_pd(v[2].0, v[3].0); // [c0 d0 | c2 d2]
        let cd_odd = _mm256_unpackhi_pd(v[2].0, v[3].0); // [c1 d1 | c3 d3]
        [
            _mm256_permute2f128_pd::<0x20>(ab_even, cd_even),
            _mm256_permute2f128_pd::<0x20>(ab_odd, cd_odd),
            _mm256_permute2f128_pd::<0x31>(ab_even, cd_even),
            _mm256_permute2f128_pd::<0x31>(ab_odd, cd_odd),
        ]
    }
}

/// `[-a, -b, -d, -c]` of the row `[a, b, c, d]`.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn opposite4(row: __m256d) -> __m256d {
    // SAFETY: AVX is enabled where F4 is used (see the type). Within each half, element 0
    // takes element `imm` bit 0 (or 2), element 1 takes bit 1 (or 3): `0b0110` keeps the low
    // half and swaps the high one.
    unsafe { _mm256_xor_pd(_mm256_permute_pd::<0b0110>(row), _mm256_set1_pd(-0.0)) }
}

/// Adds `row` to the four `f64` at `p` (the row first, as a compiled `+=` takes its
/// operands: where both are NaN, x86 keeps the first one's payload).
///
/// # Safety
/// As [`AddRows::add_rows`], and AVX is enabled (see [`F4`]).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn add_row4(p: *mut f64, row: __m256d) {
    // SAFETY: the caller's promise.
    unsafe { _mm256_store_pd(p, _mm256_add_pd(row, _mm256_load_pd(p))) }
}

/// Lanes that add per-lane pairs to memory, for central forces (whose torques are zero):
/// `[a_l, b_l]` of lanes `a`, `b` to two `f64` side by side (the force of a per-particle
/// record of sums), and `[-a_l, -b_l]` to two others, with one packed addition each: the
/// same IEEE additions, lane by lane, as adding each number on its own, where
/// [`AddRows`] also adds the two zero torques.
pub(crate) trait AddPairs: AddRows {
    /// For each lane `l` in order: adds `[a_l, b_l]` (`v = [a, b]`) to the two `f64` at
    /// `at_first(l)`, then `[-a_l, -b_l]` to those at `at_second(l)`.
    ///
    /// # Safety
    /// Every pointer must point to two writable `f64`, aligned to 16 bytes, that nothing
    /// else reads or writes meanwhile.
    unsafe fn add_pairs(
        at_first: impl FnMut(usize) -> *mut f64,
        v: [Self; 2],
        at_second: impl FnMut(usize) -> *mut f64,
    );
}

/// Adds `row` to the two `f64` at `p` (the row first, as [`add_row2`]).
///
/// # Safety
/// As [`AddPairs::add_pairs`].
#[inline(always)]
unsafe fn add_pair2(p: *mut f64, row: F2) {
    // SAFETY: the caller's promise.
    #[cfg(target_arch = "x86_64")]
    unsafe {
        _mm_store_pd(p, _mm_add_pd(row.0, _mm_load_pd(p)));
    }
    #[cfg(not(target_arch = "x86_64"))]
    unsafe {
        for (k, x) in row.0.iter().enumerate() {
            *p.add(k) = x + *p.add(k);
        }
    }
}

impl AddPairs for F2 {
    #[inline(always)]
    unsafe fn add_pairs(
        mut at_first: impl FnMut(usize) -> *mut f64,
        v: [F2; 2],
        mut at_second: impl FnMut(usize) -> *mut f64,
    ) {
        let rows = [F2::unpack_lo(v[0], v[1]), F2::unpack_hi(v[0], v[1])];
        for (l, row) in rows.into_iter().enumerate() {
            // SAFETY: the caller's promise.
            unsafe {
                add_pair2(at_first(l), row);
                add_pair2(at_second(l), -row);
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
impl AddPairs for F4 {
    #[inline(always)]
    unsafe fn add_pairs(
        mut at_first: impl FnMut(usize) -> *mut f64,
        v: [F4; 2],
        mut at_second: impl FnMut(usize) -> *mut f64,
    ) {
        // SAFETY: AVX is enabled where F4 is used (see the type); the rest is the caller's
        // promise. `[a0 b0 | a2 b2]` and `[a1 b1 | a3 b3]`, whose halves are the rows.
        unsafe {
            let even = _mm256_unpacklo_pd(v[0].0, v[1].0);
            let odd = _mm256_unpackhi_pd(v[0].0, v[1].0);
            let rows = [
                _mm256_castpd256_pd128(even),
                _mm256_castpd256_pd128(odd),
                _mm256_extractf128_pd::<1>(even),
                _mm256_extractf128_pd::<1>(odd),
            ];
            for (l, row) in rows.into_iter().enumerate() {
                add_pair2(at_first(l), F2(row));
                add_pair2(at_second(l), -F2(row));
            }
        }
    }
}

/// Lanes read from `N` consecutive `f64` (lane `l` from `p[l]`): one load, which the
/// compiler can fold into the instruction that uses it (a table of per-pair constants).
pub(crate) trait LoadLanes: AddPairs {
    /// Lanes `p[0..N]`.
    ///
    /// # Safety
    /// `p` points to `N` readable `f64`.
    unsafe fn load_at(p: *const f64) -> Self;
}

impl LoadLanes for F2 {
    #[inline(always)]
    unsafe fn load_at(p: *const f64) -> F2 {
        // SAFETY: the caller's promise.
        #[cfg(target_arch = "x86_64")]
        unsafe {
            F2(_mm_loadu_pd(p))
        }
        #[cfg(not(target_arch = "x86_64"))]
        unsafe {
            F2([*p, *p.add(1)])
        }
    }
}

#[cfg(target_arch = "x86_64")]
impl LoadLanes for F4 {
    #[inline(always)]
    unsafe fn load_at(p: *const f64) -> F4 {
        // SAFETY: the caller's promise; AVX is enabled where F4 is used (see the type).
        unsafe { F4(_mm256_loadu_pd(p)) }
    }
}

/// Three components, one vector per lane (a particle, a pair or a contact), with glam's
/// `DVec3` operations written out in glam's order, so a lane gets the bits glam would give.
#[derive(Clone, Copy)]
pub(crate) struct V3<L> {
    pub(crate) x: L,
    pub(crate) y: L,
    pub(crate) z: L,
}

impl<L: Lanes> V3<L> {
    /// The first `L::N` vectors of `v`.
    #[inline(always)]
    pub(crate) fn new(v: &[DVec3]) -> Self {
        Self::gather(|l| v[l])
    }

    /// Lane `l` holds `f(l)`.
    #[inline(always)]
    pub(crate) fn gather(f: impl Fn(usize) -> DVec3) -> Self {
        V3 {
            x: L::from_fn(|l| f(l).x),
            y: L::from_fn(|l| f(l).y),
            z: L::from_fn(|l| f(l).z),
        }
    }

    /// Lane `l` holds `v[at[l]]`.
    #[inline(always)]
    pub(crate) fn load(v: &[DVec3], at: &[usize]) -> Self {
        Self::gather(|l| v[at[l]])
    }

    /// Lane `l`'s vector.
    #[inline(always)]
    pub(crate) fn lane(self, l: usize) -> DVec3 {
        DVec3::new(self.x.lane(l), self.y.lane(l), self.z.lane(l))
    }

    /// Writes the first `used` lanes to `out[k..k + used]`.
    #[inline(always)]
    pub(crate) fn store(self, out: &mut [DVec3], k: usize, used: usize) {
        for l in 0..used {
            out[k + l] = self.lane(l);
        }
    }

    #[inline(always)]
    pub(crate) fn add(self, o: Self) -> Self {
        V3 {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }

    #[inline(always)]
    pub(crate) fn sub(self, o: Self) -> Self {
        V3 {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }

    /// Component-wise product (glam's `DVec3 * DVec3`).
    #[inline(always)]
    pub(crate) fn mul(self, o: Self) -> Self {
        V3 {
            x: self.x * o.x,
            y: self.y * o.y,
            z: self.z * o.z,
        }
    }

    /// Component-wise quotient (glam's `DVec3 / DVec3`).
    #[inline(always)]
    pub(crate) fn div(self, o: Self) -> Self {
        V3 {
            x: self.x / o.x,
            y: self.y / o.y,
            z: self.z / o.z,
        }
    }

    /// `v * s`, glam's `DVec3 * f64` (and `f64 * DVec3`: a product does not depend on the
    /// order of its factors, bit for bit).
    #[inline(always)]
    pub(crate) fn scale(self, s: L) -> Self {
        V3 {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }

    /// glam's order: `(x x' + y y') + z z'`.
    #[inline(always)]
    pub(crate) fn dot(self, o: Self) -> L {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    /// glam's `DVec3::cross`.
    #[inline(always)]
    pub(crate) fn cross(self, o: Self) -> Self {
        V3 {
            x: self.y * o.z - o.y * self.z,
            y: self.z * o.x - o.z * self.x,
            z: self.x * o.y - o.x * self.y,
        }
    }

    #[inline(always)]
    pub(crate) fn neg(self) -> Self {
        V3 {
            x: -self.x,
            y: -self.y,
            z: -self.z,
        }
    }

    /// Lane by lane, `a` where `mask` is set, `b` elsewhere.
    #[inline(always)]
    pub(crate) fn select(mask: L, a: Self, b: Self) -> Self {
        V3 {
            x: L::select(mask, a.x, b.x),
            y: L::select(mask, a.y, b.y),
            z: L::select(mask, a.z, b.z),
        }
    }
}

#[cfg(target_arch = "x86_64")]
impl F4 {
    /// Of four records `[a, b, c, ·]` of four `f64` each at `p` (32-byte aligned), the lanes
    /// of the `a`, of the `b` and of the `c`; leaves the four records zero. What a pass that
    /// consumes per-particle sum records (`[f_x, f_y, tau, ·]`, the fused pair pass's) reads
    /// of four particles, in the pass, where copying them out first took a pass of its own.
    ///
    /// # Safety
    /// `p` points to 16 `f64`, 32-byte aligned, that nothing else reads or writes meanwhile;
    /// the CPU runs AVX.
    #[target_feature(enable = "avx")]
    #[inline]
    pub(crate) unsafe fn take_rows3(p: *mut f64) -> (F4, F4, F4) {
        unsafe {
            let r0 = opaque(_mm256_load_pd(p)); // [a0, b0, c0, d0]
            let r1 = opaque(_mm256_load_pd(p.add(4))); // [a1, b1, c1, d1]
            let r2 = opaque(_mm256_load_pd(p.add(8)));
            let r3 = opaque(_mm256_load_pd(p.add(12)));
            let ac01 = _mm256_unpacklo_pd(r0, r1); // [a0, a1, c0, c1]
            let bd01 = _mm256_unpackhi_pd(r0, r1); // [b0, b1, d0, d1]
            let ac23 = _mm256_unpacklo_pd(r2, r3); // [a2, a3, c2, c3]
            let bd23 = _mm256_unpackhi_pd(r2, r3);
            // Zero as a value the compiler cannot see, so that the stores stay four vector
            // stores (a known zero may become a `memset`, which callgrind counts by the byte).
            let zero = opaque(_mm256_setzero_pd());
            for k in 0..4 {
                _mm256_store_pd(p.add(4 * k), zero);
            }
            (
                F4(_mm256_permute2f128_pd::<0x20>(ac01, ac23)),
                F4(_mm256_permute2f128_pd::<0x20>(bd01, bd23)),
                F4(_mm256_permute2f128_pd::<0x31>(ac01, ac23)),
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::F2;

    #[test]
    fn lanes_are_the_scalar_operations() {
        let xs = [1.0, -0.0, 0.0, 3.7e-300, -2.5, f64::MAX, 1e-310, 7.0 / 3.0];
        for &a in &xs {
            for &b in &xs {
                let (u, v) = (F2::new(a, b), F2::new(b, a));
                let same = |l: F2, x: [f64; 2]| {
                    let l = l.to_array();
                    assert_eq!(l[0].to_bits(), x[0].to_bits(), "{a} {b}");
                    assert_eq!(l[1].to_bits(), x[1].to_bits(), "{a} {b}");
                };
                same(u + v, [a + b, b + a]);
                same(u - v, [a - b, b - a]);
                same(u * v, [a * b, b * a]);
                same(u / v, [a / b, b / a]);
                same(-u, [-a, -b]);
                same(u.sqrt(), [a.sqrt(), b.sqrt()]);
                let min = |x: f64, y: f64| if x < y { x } else { y };
                let max = |x: f64, y: f64| if x > y { x } else { y };
                same(F2::select(u.lt(v), u, v), [min(a, b), min(b, a)]);
                same(u.min(v), [min(a, b), min(b, a)]);
                same(u.max(v), [max(a, b), max(b, a)]);
                same(
                    u & u.lt(v),
                    [if a < b { a } else { 0.0 }, if b < a { b } else { 0.0 }],
                );
                assert_eq!(u.lt(v).bitmask(), (a < b) as u32 | (((b < a) as u32) << 1));
                assert_eq!(u.gt(v).is_set(1), b > a);
                // NaN: the second operand of min and max, a lane of the mask of is_nan.
                let nan = F2::splat(f64::NAN);
                assert!(u.min(nan).lane(0).is_nan());
                assert_eq!(nan.min(u).lane(0).to_bits(), a.to_bits());
                assert_eq!(nan.max(u).lane(1).to_bits(), b.to_bits());
                assert_eq!(F2::new(a, f64::NAN).is_nan().bitmask(), 2);
                assert_eq!(
                    u.ge(v).bitmask(),
                    (a >= b) as u32 | (((b >= a) as u32) << 1)
                );
                same(F2::unpack_lo(u, v), [a, b]);
                same(F2::unpack_hi(u, v), [b, a]);
            }
        }
    }

    /// Each lane of [`F4`](super::F4) is the lane of [`F2`] (and so the scalar operation).
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn four_lanes_are_two_lanes() {
        if !std::is_x86_feature_detected!("avx") {
            return;
        }
        // SAFETY: the CPU runs AVX.
        unsafe { four_lanes_are_two_lanes_avx() }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn four_lanes_are_two_lanes_avx() {
        use super::{Lanes, F4};
        let xs = [1.0, -0.0, 0.0, 3.7e-300, -2.5, f64::MAX, 1e-310, f64::NAN];
        for l in 0..4 {
            assert_eq!(F4::iota().lane(l), l as f64);
        }
        for &a in &xs {
            for &b in &xs {
                // Lanes 0..4 hold (a, b), (b, a), (a, a), (b, b).
                let (u, v) = (
                    F4::from_fn(|l| [a, b, a, b][l]),
                    F4::from_fn(|l| [b, a, a, b][l]),
                );
                let (p, q) = (F2::new(a, b), F2::new(b, a));
                let (r, s) = (F2::new(a, b), F2::new(a, b));
                let same = |x: F4, lo: F2, hi: F2| {
                    for l in 0..2 {
                        assert_eq!(x.lane(l).to_bits(), lo.lane(l).to_bits(), "{a} {b}");
                        assert_eq!(x.lane(l + 2).to_bits(), hi.lane(l).to_bits(), "{a} {b}");
                    }
                };
                let mask = |x: F4, lo: F2, hi: F2| {
                    assert_eq!(x.bitmask(), lo.bitmask() | (hi.bitmask() << 2), "{a} {b}");
                };
                same(u + v, p + q, r + s);
                same(u - v, p - q, r - s);
                same(u * v, p * q, r * s);
                same(u / v, p / q, r / s);
                same(-u, -p, -r);
                same(Lanes::sqrt(u), p.sqrt(), r.sqrt());
                same(Lanes::min(u, v), p.min(q), r.min(s));
                same(Lanes::max(u, v), p.max(q), r.max(s));
                mask(Lanes::lt(u, v), p.lt(q), r.lt(s));
                mask(Lanes::gt(u, v), p.gt(q), r.gt(s));
                mask(Lanes::ge(u, v), p.ge(q), r.ge(s));
                let m = Lanes::lt(u, v);
                let (m2, n2) = (p.lt(q), r.lt(s));
                same(m & u, m2 & p, n2 & r);
                same(m | Lanes::ge(u, v), m2 | p.ge(q), n2 | r.ge(s));
                same(
                    F4::select(m, u, v),
                    F2::select(m2, p, q),
                    F2::select(n2, r, s),
                );
                assert_eq!(F4::splat(a).lane(3).to_bits(), a.to_bits());
            }
        }
        // Pairs loaded side by side: lane l holds the x and the y of pair l (a pair out of
        // place, swapped or shifted by a lane would show), at both widths.
        let pairs: Vec<[f64; 2]> = (0..6).map(|k| [xs[k], -(k as f64) - 0.5]).collect();
        let order = [4usize, 0, 5, 2];
        let (x, y) = unsafe { F4::load_pairs(|l| pairs[order[l]].as_ptr()) };
        let (x2, y2) = unsafe { F2::load_pairs(|l| pairs[order[l + 2]].as_ptr()) };
        for l in 0..4 {
            assert_eq!(x.lane(l).to_bits(), pairs[order[l]][0].to_bits());
            assert_eq!(y.lane(l).to_bits(), pairs[order[l]][1].to_bits());
        }
        for l in 0..2 {
            assert_eq!(x2.lane(l).to_bits(), pairs[order[l + 2]][0].to_bits());
            assert_eq!(y2.lane(l).to_bits(), pairs[order[l + 2]][1].to_bits());
        }
    }

    /// Four records of one, two and three numbers load into lanes record by record, field
    /// by field, and store back to exactly where they came from (and nowhere else).
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn records_load_into_their_lanes_and_store_back() {
        if !std::is_x86_feature_detected!("avx") {
            return;
        }
        // SAFETY: the CPU runs AVX.
        unsafe { records_avx() }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn records_avx() {
        use super::{Lanes, F4};
        // Distinct numbers, a NaN and a signed zero among them; one spare at each end.
        let data: Vec<f64> = (0..14)
            .map(|k| match k {
                5 => f64::NAN,
                8 => -0.0,
                _ => k as f64 + 0.25,
            })
            .collect();
        let at = |i: usize| data[1 + i].to_bits();
        let p = data[1..].as_ptr();
        unsafe {
            let x = F4::load(p);
            let (a, b) = F4::load2(p);
            let (t, u, v) = F4::load3(p);
            for l in 0..4 {
                assert_eq!(x.lane(l).to_bits(), at(l));
                assert_eq!(
                    (a.lane(l).to_bits(), b.lane(l).to_bits()),
                    (at(2 * l), at(2 * l + 1))
                );
                let lane = (
                    t.lane(l).to_bits(),
                    u.lane(l).to_bits(),
                    v.lane(l).to_bits(),
                );
                assert_eq!(lane, (at(3 * l), at(3 * l + 1), at(3 * l + 2)));
            }
            for width in 1..=3 {
                let mut out = [7.5f64; 14];
                let q = out[1..].as_mut_ptr();
                match width {
                    1 => x.store(q),
                    2 => F4::store2(a, b, q),
                    _ => F4::store3(t, u, v, q),
                }
                for (k, o) in out.iter().enumerate() {
                    let want = if (1..=4 * width).contains(&k) {
                        data[k].to_bits()
                    } else {
                        7.5f64.to_bits()
                    };
                    assert_eq!(o.to_bits(), want, "width {width}, at {k}");
                }
            }
            assert_eq!(
                F4::from_fn(|l| [1.0, f64::NAN, 0.0, f64::NAN][l])
                    .is_nan()
                    .bitmask(),
                0b1010
            );
        }
    }
}
