//! The four-lane f64 operations of the dynamics' 3-vector algebra, as the trait [`Lane`] over
//! the padded 3-vector [`V4`].
//!
//! The recursions, the contact law and the task force are written against [`Lane`]; [`V4`]
//! implements it as plain lane-wise arithmetic with explicit fused multiply-adds
//! (`f64::mul_add`, correctly rounded), which LLVM vectorises for whichever instruction set the
//! caller is compiled for. Every lane is one IEEE operation and the horizontal sum has a fixed
//! order, so the results do not depend on the instruction set (see `super::dispatch`).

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
