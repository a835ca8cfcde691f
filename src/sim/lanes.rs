//! The four-lane f64 operations of the dynamics' 3-vector algebra ([`Lane`]), their two
//! implementations, and the one place that chooses between them at run time
//! ([`with_avx2_fma`]).
//!
//! The recursions, the contact law and the task force are written once, generic over [`Lane`],
//! and reach the step loop as a [`Kernel`]. [`V4`] implements the lanes as plain lane-wise
//! arithmetic with explicit fused multiply-adds (`f64::mul_add`, correctly rounded): the copy
//! compiled for the baseline target. On x86-64 CPUs with AVX2 and FMA, [`with_avx2_fma`] runs the
//! kernel instead on a lane type private to this module whose every operation is one AVX2/FMA
//! instruction, in a function compiled with those features: LLVM vectorises the portable lanes
//! much less well, even compiled for the same instructions.
//! Both types perform the same IEEE operation in every lane (lane-wise add, subtract, multiply,
//! fused multiply-add, negation, lane moves, and the same order of the horizontal sum), so they
//! give bit-identical results (tested over a whole UMN run in `monodromy::tests`).
//!
//! All of the simulator's `unsafe` is in this module: the AVX type's intrinsics and the one call
//! into the AVX2/FMA copy, both after the CPU check. The type cannot be named outside this module,
//! so no other code can run it without that check.

use super::dynamics::V4;
use std::ops::{Add, Mul, Neg, Sub};

/// A 3-vector in four f64 lanes (lane 3 is 0 by construction everywhere it is used).
pub trait Lane: Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Neg<Output = Self> {
    /// From the portable storage form.
    fn from_v4(v: V4) -> Self;
    /// To the portable storage form.
    fn to_v4(self) -> V4;
    /// Every lane set to `s`.
    fn splat(s: f64) -> Self;
    /// self ⊙ m + a, one rounding per lane.
    fn mul_add(self, m: Self, a: Self) -> Self;
    /// Lanes rotated: (y, z, x, w).
    fn yzx(self) -> Self;
    /// Lane 0 in every lane.
    fn bcast0(self) -> Self;
    /// Lane 1 in every lane.
    fn bcast1(self) -> Self;
    /// Lane 2 in every lane.
    fn bcast2(self) -> Self;
    /// (x + z) + (y + w).
    fn sum(self) -> f64;

    /// The zero vector.
    #[inline(always)]
    fn zero() -> Self {
        Self::splat(0.0)
    }

    /// Scaled copy.
    #[inline(always)]
    fn scale(self, s: f64) -> Self {
        self * Self::splat(s)
    }

    /// self · s + a, one rounding per lane.
    #[inline(always)]
    fn scale_add(self, s: f64, a: Self) -> Self {
        self.mul_add(Self::splat(s), a)
    }

    /// Dot product: the lane-wise products summed over the four lanes by [`Lane::sum`].
    #[inline(always)]
    fn dot(self, o: Self) -> f64 {
        (self * o).sum()
    }

    /// Cross product with three lane rotations: t = a ⊙ b.yzx − a.yzx ⊙ b holds
    /// (c_z, c_x, c_y), so a × b = t.yzx; each component is one product and one fused
    /// multiply-subtract.
    #[inline(always)]
    fn cross(self, o: Self) -> Self {
        let u = self.yzx() * o;
        self.mul_add(o.yzx(), -u).yzx()
    }

    /// a × b + c × d with one final lane rotation instead of two (the rotation is linear);
    /// the two products are formed side by side and added, not chained, for a shorter
    /// dependency chain.
    #[inline(always)]
    fn cross_add(self, b: Self, c: Self, d: Self) -> Self {
        let t = self.mul_add(b.yzx(), -(self.yzx() * b));
        let u = c.mul_add(d.yzx(), -(c.yzx() * d));
        (t + u).yzx()
    }
}

impl Lane for V4 {
    #[inline(always)]
    fn from_v4(v: V4) -> Self {
        v
    }
    #[inline(always)]
    fn to_v4(self) -> V4 {
        self
    }
    #[inline(always)]
    fn splat(s: f64) -> Self {
        V4([s; 4])
    }
    #[inline(always)]
    fn mul_add(self, m: V4, a: V4) -> V4 {
        let (x, y, z) = (self.0, m.0, a.0);
        V4([
            x[0].mul_add(y[0], z[0]),
            x[1].mul_add(y[1], z[1]),
            x[2].mul_add(y[2], z[2]),
            x[3].mul_add(y[3], z[3]),
        ])
    }
    #[inline(always)]
    fn yzx(self) -> V4 {
        let a = self.0;
        V4([a[1], a[2], a[0], a[3]])
    }
    #[inline(always)]
    fn bcast0(self) -> V4 {
        V4([self.0[0]; 4])
    }
    #[inline(always)]
    fn bcast1(self) -> V4 {
        V4([self.0[1]; 4])
    }
    #[inline(always)]
    fn bcast2(self) -> V4 {
        V4([self.0[2]; 4])
    }
    #[inline(always)]
    fn sum(self) -> f64 {
        let t = self.0;
        (t[0] + t[2]) + (t[1] + t[3])
    }
}

/// A computation written once over the lane type: the argument of [`with_avx2_fma`]. `run` must
/// be `#[inline(always)]` and call `#[inline(always)]` code, so that all of it is compiled into
/// each instruction-set copy (a closure would not do: its body stays one function, compiled for
/// the baseline target).
pub(crate) trait Kernel {
    /// What the computation returns.
    type Output;
    /// The computation on the lane type `L`.
    fn run<L: Lane>(self) -> Self::Output;
}

/// Runs `kernel` on the AVX2/FMA lanes in a copy compiled for those instructions when the CPU has
/// both, and on [`V4`] as compiled for the baseline target otherwise: the same bits either way.
#[inline(always)]
pub(crate) fn with_avx2_fma<K: Kernel>(kernel: K) -> K::Output {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU has AVX2 and FMA (checked just above), all that `run_avx2_fma` and the
        // lane type it runs on need.
        return unsafe { run_avx2_fma(kernel) };
    }
    baseline(kernel)
}

/// Runs `kernel` on [`V4`] as compiled for the baseline target, whatever the CPU: the reference
/// the AVX2/FMA copy must match bit for bit.
#[inline(always)]
pub(crate) fn baseline<K: Kernel>(kernel: K) -> K::Output {
    kernel.run::<V4>()
}

/// `kernel` on the AVX lanes, compiled with AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn run_avx2_fma<K: Kernel>(kernel: K) -> K::Output {
    kernel.run::<avx::Avx4>()
}

/// The AVX2/FMA lanes (x86-64 only).
#[cfg(target_arch = "x86_64")]
mod avx {
    use super::{Lane, V4};
    use std::arch::x86_64::*;
    use std::ops::{Add, Mul, Neg, Sub};

    /// [`V4`] as one AVX register.
    ///
    /// **Only for code compiled with `target_feature(enable = "avx2,fma")` and entered after
    /// checking the CPU** ([`super::run_avx2_fma`]): every operation is an AVX2 or FMA intrinsic,
    /// inlined into that caller. The type is private to `lanes`, and nothing else creates one.
    #[derive(Clone, Copy, Debug)]
    pub(super) struct Avx4(__m256d);

    // SAFETY (every `unsafe` block below): the intrinsics need AVX, AVX2 or FMA, which the only
    // user of `Avx4` (`super::run_avx2_fma`) is compiled with and entered after checking;
    // the loads and stores go through `V4`, which is `repr(C, align(32))` over four f64 (the
    // size and alignment of `__m256d`).

    impl Add for Avx4 {
        type Output = Avx4;
        #[inline(always)]
        fn add(self, o: Avx4) -> Avx4 {
            Avx4(unsafe { _mm256_add_pd(self.0, o.0) })
        }
    }

    impl Sub for Avx4 {
        type Output = Avx4;
        #[inline(always)]
        fn sub(self, o: Avx4) -> Avx4 {
            Avx4(unsafe { _mm256_sub_pd(self.0, o.0) })
        }
    }

    impl Mul for Avx4 {
        type Output = Avx4;
        #[inline(always)]
        fn mul(self, o: Avx4) -> Avx4 {
            Avx4(unsafe { _mm256_mul_pd(self.0, o.0) })
        }
    }

    impl Neg for Avx4 {
        type Output = Avx4;
        /// Sign bits flipped: the same as −x lane by lane.
        #[inline(always)]
        fn neg(self) -> Avx4 {
            Avx4(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
        }
    }

    impl Lane for Avx4 {
        #[inline(always)]
        fn from_v4(v: V4) -> Self {
            Avx4(unsafe { _mm256_load_pd(v.0.as_ptr()) })
        }
        #[inline(always)]
        fn to_v4(self) -> V4 {
            let mut v = V4::ZERO;
            unsafe { _mm256_store_pd(v.0.as_mut_ptr(), self.0) };
            v
        }
        #[inline(always)]
        fn splat(s: f64) -> Self {
            Avx4(unsafe { _mm256_set1_pd(s) })
        }
        #[inline(always)]
        fn mul_add(self, m: Avx4, a: Avx4) -> Avx4 {
            Avx4(unsafe { _mm256_fmadd_pd(self.0, m.0, a.0) })
        }
        #[inline(always)]
        fn yzx(self) -> Avx4 {
            // Result lane i takes source lane (imm >> 2i) & 3: 1, 2, 0, 3.
            Avx4(unsafe { _mm256_permute4x64_pd::<0b11_00_10_01>(self.0) })
        }
        #[inline(always)]
        fn bcast0(self) -> Avx4 {
            Avx4(unsafe { _mm256_permute4x64_pd::<0b00_00_00_00>(self.0) })
        }
        #[inline(always)]
        fn bcast1(self) -> Avx4 {
            Avx4(unsafe { _mm256_permute4x64_pd::<0b01_01_01_01>(self.0) })
        }
        #[inline(always)]
        fn bcast2(self) -> Avx4 {
            Avx4(unsafe { _mm256_permute4x64_pd::<0b10_10_10_10>(self.0) })
        }
        #[inline(always)]
        fn sum(self) -> f64 {
            unsafe {
                // (x + z, y + w), then their sum.
                let s = _mm_add_pd(_mm256_castpd256_pd128(self.0), _mm256_extractf128_pd::<1>(self.0));
                _mm_cvtsd_f64(s) + _mm_cvtsd_f64(_mm_unpackhi_pd(s, s))
            }
        }
    }
}
