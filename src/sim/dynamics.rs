//! Rigid-body dynamics of a serial chain: the joint-space inertia M(θ) by the composite-rigid-body
//! algorithm (CRBA) and the bias C(θ, θ̇) (Coriolis, centrifugal and gravity) by the recursive
//! Newton–Euler algorithm (RNEA), after Featherstone, *Rigid Body Dynamics Algorithms* (2008),
//! chs. 5–6, written in world (base-frame) Plücker coordinates.
//!
//! World coordinates mean that no 6×6 transform is ever formed: every spatial vector is
//! referred to the world origin, a joint's motion subspace is s = (a, p × a) for a revolute joint
//! with world axis a through the point p and s = (0, a) for a prismatic one, and composite
//! inertias are plain sums. The recursions (Featherstone §5.3, "RNEA in absolute coordinates"):
//!
//! - v_i = v_{i−1} + s_i θ̇_i,  a_i = a_{i−1} + s_i θ̈_i + (v_i ×ₘ s_i) θ̇_i,  a_0 = (0, −g)
//! - f_i = I_i a_i + v_i ×* (I_i v_i),  τ_i = s_iᵀ Σ_{j ≥ i} f_j + armature_i θ̈_i
//! - CRBA: I^c_i = Σ_{j ≥ i} I_j,  M_ij = s_jᵀ I^c_i s_i (j ≤ i),  M_ii += armature_i
//!
//! Bodies are [`crate::model::Joint::body`] in their joint frames; the armature (reflected
//! rotor inertia) adds to M_ii only, as in Pinocchio and MuJoCo. Everything here works on a
//! caller-owned [`Frames`] workspace and fixed-size buffers: no allocation.
//!
//! **Speed.** The recursions run at every RK4 stage, so they are written for it: 3-vectors are
//! padded to four lanes ([`V4`], through the [`Lane`] operations) so that their arithmetic
//! vectorises, products are accumulated with fused multiply-adds, 3×3 matrices are three padded
//! columns, joint frames are axis-aligned (each joint turns about its local z, so a frame step is
//! one 3×3 product and a two-column rotation), body inertias are kept as rank-one sums of
//! principal second moments, and the per-size code paths are compiled for each dof
//! (1..=MAX_JOINTS) so that loops unroll. The public entry points run a copy compiled for
//! AVX2/FMA when the CPU has both, with the same bits as the baseline copy (see
//! `super::lanes`). They compute on [`V4`] in both copies, because the public [`Frames`] hold
//! portable lanes; the AVX2/FMA copy still makes every fused multiply-add one instruction.

use super::lanes::{Kernel, Lane, with_avx2_fma};
use crate::linalg::{NotPositiveDefinite, SquareBuf, cholesky_in_place, cholesky_solve};
use crate::model::{Chain, JointKind, MAX_JOINTS};
use nalgebra::{Matrix3, Rotation3, Vector3};

/// A 3-vector padded to four lanes (lane 3 is always 0), so that its arithmetic vectorises:
/// the portable [`Lane`] and the storage form of every constant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C, align(32))]
pub struct V4(pub [f64; 4]);

impl V4 {
    /// The zero vector.
    pub const ZERO: V4 = V4([0.0; 4]);

    /// From components.
    #[inline(always)]
    pub fn new(x: f64, y: f64, z: f64) -> Self {
        V4([x, y, z, 0.0])
    }

    /// From a nalgebra vector.
    #[inline(always)]
    pub fn from_na(v: &Vector3<f64>) -> Self {
        V4([v.x, v.y, v.z, 0.0])
    }

    /// To a nalgebra vector.
    #[inline(always)]
    pub fn na(&self) -> Vector3<f64> {
        Vector3::new(self.0[0], self.0[1], self.0[2])
    }

    /// Squared norm.
    #[inline(always)]
    pub fn norm_squared(self) -> f64 {
        self.dot(self)
    }
}

impl std::ops::Add for V4 {
    type Output = V4;
    /// Lane-wise sum.
    #[inline(always)]
    fn add(self, o: V4) -> V4 {
        let (a, b) = (self.0, o.0);
        V4([a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3]])
    }
}

impl std::ops::Sub for V4 {
    type Output = V4;
    /// Lane-wise difference.
    #[inline(always)]
    fn sub(self, o: V4) -> V4 {
        let (a, b) = (self.0, o.0);
        V4([a[0] - b[0], a[1] - b[1], a[2] - b[2], a[3] - b[3]])
    }
}

impl std::ops::Neg for V4 {
    type Output = V4;
    /// Lane-wise negation (exact).
    #[inline(always)]
    fn neg(self) -> V4 {
        let a = self.0;
        V4([-a[0], -a[1], -a[2], -a[3]])
    }
}

impl std::ops::Mul for V4 {
    type Output = V4;
    /// Lane-wise product.
    #[inline(always)]
    fn mul(self, o: V4) -> V4 {
        let (a, b) = (self.0, o.0);
        V4([a[0] * b[0], a[1] * b[1], a[2] * b[2], a[3] * b[3]])
    }
}

/// A 3×3 matrix as three padded columns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct M3<L = V4>(pub [L; 3]);

impl M3 {
    /// The identity.
    pub const IDENTITY: M3 = M3([
        V4([1.0, 0.0, 0.0, 0.0]),
        V4([0.0, 1.0, 0.0, 0.0]),
        V4([0.0, 0.0, 1.0, 0.0]),
    ]);
    /// Zero.
    pub const ZERO: M3 = M3([V4::ZERO; 3]);

    /// From a nalgebra matrix.
    pub fn from_na(m: &Matrix3<f64>) -> Self {
        let c = |j: usize| V4([m[(0, j)], m[(1, j)], m[(2, j)], 0.0]);
        M3([c(0), c(1), c(2)])
    }

    /// To a nalgebra matrix.
    pub fn na(&self) -> Matrix3<f64> {
        Matrix3::from_fn(|i, j| self.0[j].0[i])
    }
}

impl<L: Lane> M3<L> {
    /// The columns in the lane type `L`.
    #[inline(always)]
    pub(crate) fn load(m: &M3) -> Self {
        M3([L::from_v4(m.0[0]), L::from_v4(m.0[1]), L::from_v4(m.0[2])])
    }

    /// M v.
    #[inline(always)]
    pub fn mul_v(&self, v: L) -> L {
        let c = &self.0;
        c[2].mul_add(v.bcast2(), c[1].mul_add(v.bcast1(), c[0] * v.bcast0()))
    }

    /// M v + a (fused).
    #[inline(always)]
    pub fn mul_v_add(&self, v: L, a: L) -> L {
        let c = &self.0;
        c[2].mul_add(v.bcast2(), c[1].mul_add(v.bcast1(), c[0].mul_add(v.bcast0(), a)))
    }

    /// M N.
    #[inline(always)]
    pub fn mul_m(&self, o: &M3<L>) -> M3<L> {
        M3([self.mul_v(o.0[0]), self.mul_v(o.0[1]), self.mul_v(o.0[2])])
    }

    /// Lane-wise sum.
    #[inline(always)]
    pub fn add(&self, o: &M3<L>) -> M3<L> {
        M3([self.0[0] + o.0[0], self.0[1] + o.0[1], self.0[2] + o.0[2]])
    }

    /// a aᵀ · s (a scaled outer product).
    #[inline(always)]
    pub fn outer(a: L, s: f64) -> M3<L> {
        let b = a.scale(s);
        M3([b * a.bcast0(), b * a.bcast1(), b * a.bcast2()])
    }

    /// self + a aᵀ · s (a scaled outer product added, fused).
    #[inline(always)]
    pub fn add_outer(&self, a: L, s: f64) -> M3<L> {
        let b = a.scale(s);
        let c = &self.0;
        M3([
            b.mul_add(a.bcast0(), c[0]),
            b.mul_add(a.bcast1(), c[1]),
            b.mul_add(a.bcast2(), c[2]),
        ])
    }

    /// tr(J) 1 − J (the rotational inertia of the second moment J), each column as one fused
    /// e_k·tr − J_k (exact: the same values as tr − J_kk on the diagonal and −J_ik off it).
    #[inline(always)]
    pub fn trace_minus(&self) -> M3<L> {
        let c = &self.0;
        let tr = L::splat(c[0].to_v4().0[0] + c[1].to_v4().0[1] + c[2].to_v4().0[2]);
        let e = &M3::<L>::load(&M3::IDENTITY).0;
        M3([
            e[0].mul_add(tr, -c[0]),
            e[1].mul_add(tr, -c[1]),
            e[2].mul_add(tr, -c[2]),
        ])
    }
}

/// A spatial (6D) vector in world Plücker coordinates referred to the world origin: a motion
/// (angular velocity ω, velocity of the body point at the origin) or a force (moment about the
/// origin, force).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpatialVec<L = V4> {
    /// Angular part: ω (rad/s) or the moment about the world origin (N·m).
    pub ang: L,
    /// Linear part: velocity of the point at the origin (m/s) or the force (N).
    pub lin: L,
}

impl SpatialVec {
    /// The zero vector.
    pub const ZERO: SpatialVec = SpatialVec {
        ang: V4::ZERO,
        lin: V4::ZERO,
    };
}

impl<L: Lane> SpatialVec<L> {
    /// The zero vector.
    #[inline(always)]
    pub fn zero() -> Self {
        SpatialVec {
            ang: L::zero(),
            lin: L::zero(),
        }
    }

    /// Motion cross product v ×ₘ m = (ω × m_ω, ω × m_v + v × m_ω).
    #[inline(always)]
    pub fn cross_motion(&self, m: &SpatialVec<L>) -> SpatialVec<L> {
        SpatialVec {
            ang: self.ang.cross(m.ang),
            lin: self.ang.cross_add(m.lin, self.lin, m.ang),
        }
    }

    /// Force cross product v ×* f = (ω × n + v × f, ω × f).
    #[inline(always)]
    pub fn cross_force(&self, f: &SpatialVec<L>) -> SpatialVec<L> {
        SpatialVec {
            ang: self.ang.cross_add(f.ang, self.lin, f.lin),
            lin: self.ang.cross(f.lin),
        }
    }

    /// Pairing of a motion with a force (power): the six products summed lane-wise first,
    /// then across the lanes (one vector multiply-add and one horizontal sum).
    #[inline(always)]
    pub fn dot(&self, f: &SpatialVec<L>) -> f64 {
        self.lin.mul_add(f.lin, self.ang * f.ang).sum()
    }

    /// Sum.
    #[inline(always)]
    pub fn add(&self, o: &SpatialVec<L>) -> SpatialVec<L> {
        SpatialVec {
            ang: self.ang + o.ang,
            lin: self.lin + o.lin,
        }
    }

    /// Difference.
    #[inline(always)]
    pub fn sub(&self, o: &SpatialVec<L>) -> SpatialVec<L> {
        SpatialVec {
            ang: self.ang - o.ang,
            lin: self.lin - o.lin,
        }
    }

    /// Scaled copy.
    #[inline(always)]
    pub fn scale(&self, s: f64) -> SpatialVec<L> {
        SpatialVec {
            ang: self.ang.scale(s),
            lin: self.lin.scale(s),
        }
    }

    /// self · s + a (fused).
    #[inline(always)]
    pub fn scale_add(&self, s: f64, a: &SpatialVec<L>) -> SpatialVec<L> {
        SpatialVec {
            ang: self.ang.scale_add(s, a.ang),
            lin: self.lin.scale_add(s, a.lin),
        }
    }

    /// The spatial force of a force `f` (N) applied at the world point `x` (m).
    #[inline(always)]
    pub fn force_at(x: L, f: L) -> SpatialVec<L> {
        SpatialVec {
            ang: x.cross(f),
            lin: f,
        }
    }
}

/// The spatial inertia of a rigid body referred to the world origin: mass m, first moment
/// h = m c (c the world centre of mass) and the rotational inertia about the origin I_O.
///
/// I_O is formed from the second moment J_O = ∫ρ x xᵀ dV as I_O = tr(J_O) 1 − J_O, because J_O
/// is a sum of rank-one terms: with the principal second moments μ_k and axes u_k of the body
/// about its centre of mass, J_O = Σ_k μ_k (R u_k)(R u_k)ᵀ + m c cᵀ, which is cheaper to form than
/// R I Rᵀ and skips the vanishing moments of slender links.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpatialInertia<L = V4> {
    /// Mass (kg).
    pub mass_kg: f64,
    /// First moment m c (kg·m).
    pub first_moment_kg_m: L,
    /// Rotational inertia about the world origin (kg·m²).
    pub inertia_origin_kg_m2: M3<L>,
}

impl<L: Lane> SpatialInertia<L> {
    /// A massless body.
    #[inline(always)]
    pub fn zero() -> Self {
        SpatialInertia {
            mass_kg: 0.0,
            first_moment_kg_m: L::zero(),
            inertia_origin_kg_m2: M3([L::zero(); 3]),
        }
    }

    /// Momentum I v of the body moving with spatial velocity v: linear m v_O + ω × h, angular
    /// I_O ω + h × v_O. The two terms of each part are formed side by side and added last
    /// (rather than one accumulated onto the other), which keeps the RNEA's chain from θ̇ short.
    #[inline(always)]
    pub fn apply(&self, v: &SpatialVec<L>) -> SpatialVec<L> {
        let h = self.first_moment_kg_m;
        SpatialVec {
            ang: self.inertia_origin_kg_m2.mul_v(v.ang) + h.cross(v.lin),
            lin: v.lin.scale(self.mass_kg) + v.ang.cross(h),
        }
    }

    /// Rigid union of two bodies (composite inertia): parameters add in a common frame.
    #[inline(always)]
    pub fn add(&self, o: &SpatialInertia<L>) -> SpatialInertia<L> {
        SpatialInertia {
            mass_kg: self.mass_kg + o.mass_kg,
            first_moment_kg_m: self.first_moment_kg_m + o.first_moment_kg_m,
            inertia_origin_kg_m2: self.inertia_origin_kg_m2.add(&o.inertia_origin_kg_m2),
        }
    }
}

/// Per-joint constants of the dynamics, derived once from the chain, in *axis-aligned* frames:
/// body frame i is joint frame i turned by a constant B_i with B_i e_z = axis_i, so that every
/// joint rotates (or slides) about its local z. A step of the recursion is then
/// R_i = R_{i−1} A_i Rz(θ_i) with A_i = B_{i−1}ᵀ R0_i B_i: one 3×3 product and a two-column
/// rotation.
#[derive(Debug, Clone, Copy)]
struct BodyConst {
    prismatic: bool,
    /// A_i = B_{i−1}ᵀ R0_i B_i.
    a: M3,
    /// A_i is exactly the identity (no origin rotation, parallel axes): R_{i−1} A_i is skipped.
    a_is_identity: bool,
    /// Joint origin in the parent's aligned frame, B_{i−1}ᵀ p0_i.
    p0: V4,
    mass_kg: f64,
    /// Centre of mass in the aligned body frame.
    com_m: V4,
    /// √|μ_k| u_k for the non-zero principal second moments about the centre of mass (aligned
    /// body frame); `n_moments` of them are used.
    moments: [V4; 3],
    /// sign(μ_k): +1 for every physical body (the triangle inequality of the principal moments
    /// of inertia is μ_k ≥ 0); kept so that any symmetric tensor given in code is represented.
    moment_signs: [f64; 3],
    n_moments: usize,
    armature: f64,
}

/// An immutable dynamics model of a chain: body constants and the gravity vector. `Sync`; all
/// mutable state lives in a [`Frames`] workspace.
#[derive(Debug, Clone)]
pub struct RigidBodyModel {
    n: usize,
    gravity_world_m_per_s2: Vector3<f64>,
    bodies: [BodyConst; MAX_JOINTS],
    /// The tip point in the last aligned frame.
    tip_m: V4,
}

/// World-frame kinematics of every body at one configuration (the workspace of the
/// recursions). Create once with [`Frames::new`], refill with [`RigidBodyModel::update_frames`].
///
/// `C` is the capacity in bodies and `L` the lane type of the vector algebra. The public API
/// uses [`MAX_JOINTS`] and the portable [`V4`]; each RK4 stage of the integrator makes a fresh
/// `Frames<N, L>` of exactly the chain's size, which is smaller and, being written before it is
/// read, lets the compiler keep its entries in registers.
#[derive(Debug, Clone)]
pub struct Frames<const C: usize = MAX_JOINTS, L = V4> {
    /// Number of bodies in use.
    pub n: usize,
    /// World position of the tip point (m), see [`Self::tip_m`].
    tip: L,
    /// Motion subspace of each joint in world Plücker coordinates.
    s: [SpatialVec<L>; C],
    /// World spatial inertia of each body.
    inertia: [SpatialInertia<L>; C],
    /// Spatial velocity of each body (filled by the velocity pass of the RNEA).
    velocity: [SpatialVec<L>; C],
    /// Per-body forces of the RNEA (scratch).
    force: [SpatialVec<L>; C],
}

impl Default for Frames {
    fn default() -> Self {
        Self::new()
    }
}

impl Frames {
    /// An empty workspace.
    pub fn new() -> Self {
        Self::zeroed()
    }
}

impl<const C: usize, L: Lane> Frames<C, L> {
    /// An empty workspace of capacity `C`.
    #[inline(always)]
    pub(crate) fn zeroed() -> Self {
        Self {
            n: 0,
            tip: L::zero(),
            s: [SpatialVec::zero(); C],
            inertia: [SpatialInertia::zero(); C],
            velocity: [SpatialVec::zero(); C],
            force: [SpatialVec::zero(); C],
        }
    }

    /// World linear velocity (m/s) of the point `x_m` of the last body, after an RNEA pass.
    #[inline(always)]
    pub fn last_body_point_velocity(&self, x_m: &Vector3<f64>) -> Vector3<f64> {
        self.last_body_point_velocity_lanes(L::from_v4(V4::from_na(x_m)))
            .to_v4()
            .na()
    }

    /// [`Self::last_body_point_velocity`] in lane form.
    #[inline(always)]
    pub(crate) fn last_body_point_velocity_lanes(&self, x_m: L) -> L {
        let v = &self.velocity[self.n - 1];
        v.lin + v.ang.cross(x_m)
    }

    /// World position of the tip point (m).
    #[inline(always)]
    pub fn tip_m(&self) -> Vector3<f64> {
        self.tip.to_v4().na()
    }

    /// The tip point in lane form (world, m).
    #[inline(always)]
    pub(crate) fn tip(&self) -> L {
        self.tip
    }

    /// Linear Jacobian column of joint i at the world point `x_m` of the last body (m/rad or m/m).
    #[inline(always)]
    pub fn point_jacobian_column(&self, i: usize, x_m: &Vector3<f64>) -> Vector3<f64> {
        (self.s[i].lin + self.s[i].ang.cross(L::from_v4(V4::from_na(x_m))))
            .to_v4()
            .na()
    }

    /// World centre of mass of body i (m); the origin for a massless body.
    pub fn body_com_world_m(&self, i: usize) -> Vector3<f64> {
        let b = &self.inertia[i];
        if b.mass_kg > 0.0 {
            b.first_moment_kg_m.scale(1.0 / b.mass_kg).to_v4().na()
        } else {
            Vector3::zeros()
        }
    }
}

/// A rotation B with B e_z = a (a unit).
fn align_z_to(a: &Vector3<f64>) -> Matrix3<f64> {
    match Rotation3::rotation_between(&Vector3::z(), a) {
        Some(r) => *r.matrix(),
        // a = −e_z: a half turn about x.
        None => Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0),
    }
}

/// sin and cos of θ_base + d from those of θ_base for N angles at once (bases sin `sb`, cos
/// `cb`, offsets `d`), with Taylor series of sin d, cos d (|d| ≤ 0.05: truncation below 1e-20,
/// i.e. exact to rounding), evaluated with the Taylor coefficients as constants:
/// multiplications only (a division has many times their latency, and this runs at every
/// stage), four angles per vector of the lane type `L` (every lane the same operations as a
/// scalar evaluation).
#[inline(always)]
pub(crate) fn sin_cos_shifted_n<const N: usize, L: Lane>(
    sb: &[f64; N],
    cb: &[f64; N],
    d: &[f64; N],
) -> ([f64; N], [f64; N]) {
    const S3: f64 = -1.0 / 6.0;
    const S5: f64 = 1.0 / 120.0;
    const S7: f64 = -1.0 / 5040.0;
    const S9: f64 = 1.0 / 362_880.0;
    const C2: f64 = -0.5;
    const C4: f64 = 1.0 / 24.0;
    const C6: f64 = -1.0 / 720.0;
    const C8: f64 = 1.0 / 40_320.0;
    const C10: f64 = -1.0 / 3_628_800.0;
    let mut s = [0.0; N];
    let mut c = [0.0; N];
    for k in (0..N).step_by(4) {
        let pack = |a: &[f64; N]| L::from_v4(V4(std::array::from_fn(|j| if k + j < N { a[k + j] } else { 0.0 })));
        let (d, sb, cb) = (pack(d), pack(sb), pack(cb));
        let d2 = d * d;
        let d4 = d2 * d2;
        // Estrin's scheme, (S3 + S5 d²) + d⁴ (S7 + S9 d²): two levels instead of Horner's three.
        let ps = d4.mul_add(
            d2.mul_add(L::splat(S9), L::splat(S7)),
            d2.mul_add(L::splat(S5), L::splat(S3)),
        );
        let pc = d4.mul_add(
            d2.mul_add(L::splat(C10), L::splat(C8)),
            d2.mul_add(L::splat(C6), L::splat(C4)),
        );
        // sin d = d + d·d²·(S3 + …), cos d = 1 + d²·(C2 + d²·(C4 + …)).
        let sd = (d * d2).mul_add(ps, d);
        let cd = d2.mul_add(d2.mul_add(pc, L::splat(C2)), L::splat(1.0));
        let sv = sb.mul_add(cd, cb * sd).to_v4();
        let cv = cb.mul_add(cd, -(sb * sd)).to_v4();
        for j in 0..4 {
            if k + j < N {
                s[k + j] = sv.0[j];
                c[k + j] = cv.0[j];
            }
        }
    }
    (s, c)
}

impl RigidBodyModel {
    /// Builds the model of a chain under the gravity vector `gravity_world_m_per_s2`
    /// (e.g. (0, 0, −9.81) for a base with z up; zero for a horizontal planar arm).
    pub fn new(chain: &Chain, gravity_world_m_per_s2: Vector3<f64>) -> Self {
        let zero = BodyConst {
            prismatic: false,
            a: M3::IDENTITY,
            a_is_identity: true,
            p0: V4::ZERO,
            mass_kg: 0.0,
            com_m: V4::ZERO,
            moments: [V4::ZERO; 3],
            moment_signs: [1.0; 3],
            n_moments: 0,
            armature: 0.0,
        };
        let mut bodies = [zero; MAX_JOINTS];
        let mut b_parent = Matrix3::identity();
        for (i, j) in chain.joints.iter().enumerate() {
            let b = align_z_to(&j.axis);
            let r0 = *j.origin.rotation.to_rotation_matrix().matrix();
            // Principal second moments about the COM: J_c = tr(I_c)/2 · 1 − I_c (μ_k ≥ 0 for a
            // physical body).
            let ic = j.body.inertia_kg_m2;
            let jc = Matrix3::from_diagonal_element(0.5 * ic.trace()) - ic;
            let eig = jc.symmetric_eigen();
            let scale = eig.eigenvalues.amax();
            let mut moments = [V4::ZERO; 3];
            let mut moment_signs = [1.0; 3];
            let mut n_moments = 0;
            for k in 0..3 {
                let mu = eig.eigenvalues[k];
                if mu.abs() > 1e-15 * scale {
                    let u = b.transpose() * eig.eigenvectors.column(k).into_owned() * mu.abs().sqrt();
                    moments[n_moments] = V4::from_na(&u);
                    moment_signs[n_moments] = mu.signum();
                    n_moments += 1;
                }
            }
            let a = b_parent.transpose() * r0 * b;
            bodies[i] = BodyConst {
                prismatic: j.kind == JointKind::Prismatic,
                a: M3::from_na(&a),
                a_is_identity: a == Matrix3::identity(),
                p0: V4::from_na(&(b_parent.transpose() * j.origin.translation.vector)),
                mass_kg: j.body.mass_kg,
                com_m: V4::from_na(&(b.transpose() * j.body.com_m)),
                moments,
                moment_signs,
                n_moments,
                armature: j.armature,
            };
            b_parent = b;
        }
        Self {
            n: chain.dof(),
            gravity_world_m_per_s2,
            bodies,
            tip_m: V4::from_na(&(b_parent.transpose() * chain.tip_in_last_m)),
        }
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.n
    }

    /// The gravity vector (m/s²).
    pub fn gravity_world_m_per_s2(&self) -> Vector3<f64> {
        self.gravity_world_m_per_s2
    }

    /// Forward kinematics of every body and its world spatial inertia at `q` into `fr`.
    pub fn update_frames(&self, q: &[f64], fr: &mut Frames) {
        let mut sc = [(0.0, 1.0); MAX_JOINTS];
        for i in 0..self.n {
            if !self.bodies[i].prismatic {
                sc[i] = q[i].sin_cos();
            }
        }
        self.update_frames_trig(q, &sc, fr);
    }

    /// [`Self::update_frames`] with sin θ_i, cos θ_i supplied (`sc[i]`, ignored for prismatic
    /// joints): the integrator reuses them across RK4 stages.
    pub fn update_frames_trig(&self, q: &[f64], sc: &[(f64, f64)], fr: &mut Frames) {
        struct Op<'a> {
            model: &'a RigidBodyModel,
            q: &'a [f64],
            sc: &'a [(f64, f64)],
            fr: &'a mut Frames,
        }
        impl Kernel for Op<'_> {
            type Output = ();
            #[inline(always)]
            fn run<L: Lane>(self) {
                let Self { model, q, sc, fr } = self;
                dispatch_n!(model.n, N => model.frames_n::<N, MAX_JOINTS, V4>(q, sc, fr))
            }
        }
        with_avx2_fma(Op { model: self, q, sc, fr })
    }

    #[inline(always)]
    pub(crate) fn frames_n<const N: usize, const C: usize, L: Lane>(
        &self,
        q: &[f64],
        sc: &[(f64, f64)],
        fr: &mut Frames<C, L>,
    ) {
        let (q, sc) = (&q[..N], &sc[..N]);
        let mut r = M3::<L>::load(&M3::IDENTITY);
        let mut p = L::zero();
        for i in 0..N {
            let b = &self.bodies[i];
            let g = if i == 0 {
                p = L::from_v4(b.p0);
                M3::load(&b.a)
            } else {
                p = r.mul_v_add(L::from_v4(b.p0), p);
                if b.a_is_identity { r } else { r.mul_m(&M3::load(&b.a)) }
            };
            let a = g.0[2];
            if b.prismatic {
                r = g;
                fr.s[i] = SpatialVec { ang: L::zero(), lin: a };
                p = a.scale_add(q[i], p);
            } else {
                let (sn, cs) = sc[i];
                let (g0, g1) = (g.0[0], g.0[1]);
                r = M3([g1.scale_add(sn, g0.scale(cs)), g0.scale_add(-sn, g1.scale(cs)), a]);
                fr.s[i] = SpatialVec {
                    ang: a,
                    lin: p.cross(a),
                };
            }
            let m = b.mass_kg;
            let c_w = r.mul_v_add(L::from_v4(b.com_m), p);
            let h = c_w.scale(m);
            let mut jo = M3::outer(c_w, m);
            for k in 0..b.n_moments {
                let w = r.mul_v(L::from_v4(b.moments[k]));
                jo = jo.add_outer(w, b.moment_signs[k]);
            }
            let io = jo.trace_minus();
            fr.inertia[i] = SpatialInertia {
                mass_kg: m,
                first_moment_kg_m: h,
                inertia_origin_kg_m2: io,
            };
        }
        fr.n = N;
        fr.tip = r.mul_v_add(L::from_v4(self.tip_m), p);
    }

    /// Joint-space inertia M(θ) by the CRBA from frames filled by [`Self::update_frames`].
    pub fn mass_matrix_frames(&self, fr: &Frames, m: &mut SquareBuf) {
        struct Op<'a> {
            model: &'a RigidBodyModel,
            fr: &'a Frames,
            m: &'a mut SquareBuf,
        }
        impl Kernel for Op<'_> {
            type Output = ();
            #[inline(always)]
            fn run<L: Lane>(self) {
                let Self { model, fr, m } = self;
                m.n = model.n;
                dispatch_n!(model.n, N => model.crba_n::<N, MAX_JOINTS, V4>(fr, &mut m.a))
            }
        }
        with_avx2_fma(Op { model: self, fr, m })
    }

    /// The CRBA into the leading N×N block of `m` (both triangles).
    #[inline(always)]
    pub(crate) fn crba_n<const N: usize, const C: usize, L: Lane>(&self, fr: &Frames<C, L>, m: &mut [[f64; C]; C]) {
        let mut ic = SpatialInertia::zero();
        for i in (0..N).rev() {
            ic = if i + 1 == N {
                fr.inertia[i]
            } else {
                ic.add(&fr.inertia[i])
            };
            let f = ic.apply(&fr.s[i]);
            for j in 0..i {
                let v = fr.s[j].dot(&f);
                m[i][j] = v;
                m[j][i] = v;
            }
            m[i][i] = fr.s[i].dot(&f) + self.bodies[i].armature;
        }
    }

    /// RNEA from frames: τ = M(θ) θ̈ + C(θ, θ̇) with θ̈ = `qdd` (zero when `None`, giving the bias
    /// C alone). Gravity is included when `with_gravity`. Stores the body velocities in `fr`.
    pub fn rnea_frames(&self, fr: &mut Frames, qd: &[f64], qdd: Option<&[f64]>, with_gravity: bool, tau: &mut [f64]) {
        struct Op<'a> {
            model: &'a RigidBodyModel,
            fr: &'a mut Frames,
            qd: &'a [f64],
            qdd: Option<&'a [f64]>,
            with_gravity: bool,
            tau: &'a mut [f64],
        }
        impl Kernel for Op<'_> {
            type Output = ();
            #[inline(always)]
            fn run<L: Lane>(self) {
                let Self {
                    model,
                    fr,
                    qd,
                    qdd,
                    with_gravity,
                    tau,
                } = self;
                dispatch_n!(model.n, N => match qdd {
                    Some(qdd) => model.rnea_impl::<N, true, MAX_JOINTS, V4>(fr, qd, qdd, with_gravity, tau),
                    None => model.rnea_impl::<N, false, MAX_JOINTS, V4>(fr, qd, &[], with_gravity, tau),
                })
            }
        }
        with_avx2_fma(Op {
            model: self,
            fr,
            qd,
            qdd,
            with_gravity,
            tau,
        })
    }

    /// The RNEA's forward then backward pass; `ACC` = whether θ̈ is given (monomorphised: the
    /// bias path has no branches on it).
    #[inline(always)]
    pub(crate) fn rnea_impl<const N: usize, const ACC: bool, const C: usize, L: Lane>(
        &self,
        fr: &mut Frames<C, L>,
        qd: &[f64],
        qdd: &[f64],
        with_gravity: bool,
        tau: &mut [f64],
    ) {
        self.rnea_forward::<N, ACC, C, L>(fr, qd, qdd, with_gravity);
        self.rnea_backward::<N, ACC, C, L>(fr, qdd, None, tau);
    }

    /// The RNEA's forward pass: body velocities and body forces f_i = I_i a_i + v_i ×* I_i v_i
    /// into `fr`.
    #[inline(always)]
    pub(crate) fn rnea_forward<const N: usize, const ACC: bool, const C: usize, L: Lane>(
        &self,
        fr: &mut Frames<C, L>,
        qd: &[f64],
        qdd: &[f64],
        with_gravity: bool,
    ) {
        let qd = &qd[..N];
        let mut v = SpatialVec::zero();
        let gravity = with_gravity && self.gravity_world_m_per_s2 != Vector3::zeros();
        let g = if gravity {
            V4::from_na(&self.gravity_world_m_per_s2)
        } else {
            V4::ZERO
        };
        // The base's fictitious upward acceleration −g carries gravity to every body.
        let mut a = SpatialVec {
            ang: L::zero(),
            lin: L::from_v4(V4::ZERO - g),
        };
        for i in 0..N {
            let s = fr.s[i];
            let sq = s.scale(qd[i]);
            // v_i ×ₘ s_i θ̇_i = v_{i−1} ×ₘ s_i θ̇_i (s ×ₘ s = 0), zero for the first body (the
            // unrolled loop drops the branch; floating point cannot fold 0·x itself).
            if i > 0 {
                a = a.add(&v.cross_motion(&sq));
                v = v.add(&sq);
            } else {
                v = sq;
            }
            if ACC {
                a = s.scale_add(qdd[i], &a);
            }
            let inertia = &fr.inertia[i];
            let iv = inertia.apply(&v);
            let gyro = v.cross_force(&iv);
            // Without gravity the first body's acceleration is s_0 θ̈_0, zero for the bias.
            fr.force[i] = if i == 0 && !ACC && !gravity {
                gyro
            } else {
                inertia.apply(&a).add(&gyro)
            };
            fr.velocity[i] = v;
        }
    }

    /// The RNEA's backward pass after [`Self::rnea_forward`]: τ_i = s_iᵀ Σ_{j ≥ i} f_j
    /// (+ armature θ̈_i). An external spatial force `ext_on_last` on the last body (world
    /// Plücker, about the origin) is subtracted from its force, so that τ becomes
    /// M θ̈ + C − J_cᵀ f in the same pass instead of a separate Jᵀ f product.
    #[inline(always)]
    pub(crate) fn rnea_backward<const N: usize, const ACC: bool, const C: usize, L: Lane>(
        &self,
        fr: &Frames<C, L>,
        qdd: &[f64],
        ext_on_last: Option<&SpatialVec<L>>,
        tau: &mut [f64],
    ) {
        let tau = &mut tau[..N];
        let mut acc = SpatialVec::zero();
        for i in (0..N).rev() {
            acc = if i + 1 == N { fr.force[i] } else { acc.add(&fr.force[i]) };
            if i + 1 == N
                && let Some(w) = ext_on_last
            {
                acc = acc.sub(w);
            }
            tau[i] = fr.s[i].dot(&acc);
            if ACC {
                tau[i] += self.bodies[i].armature * qdd[i];
            }
        }
    }

    /// Joint-space inertia M(θ) (CRBA), using `fr` as workspace.
    pub fn mass_matrix(&self, q: &[f64], fr: &mut Frames, m: &mut SquareBuf) {
        self.update_frames(q, fr);
        self.mass_matrix_frames(fr, m);
    }

    /// Bias C(θ, θ̇): Coriolis, centrifugal and gravity torques (RNEA with θ̈ = 0).
    pub fn bias(&self, q: &[f64], qd: &[f64], fr: &mut Frames, c: &mut [f64]) {
        self.update_frames(q, fr);
        self.rnea_frames(fr, qd, None, true, c);
    }

    /// Inverse dynamics τ = M(θ) θ̈ + C(θ, θ̇) (RNEA, gravity included).
    pub fn rnea(&self, q: &[f64], qd: &[f64], qdd: &[f64], fr: &mut Frames, tau: &mut [f64]) {
        self.update_frames(q, fr);
        self.rnea_frames(fr, qd, Some(qdd), true, tau);
    }

    /// Forward dynamics θ̈ = M⁻¹ (τ − C) (CRBA + RNEA + Cholesky), gravity included.
    pub fn forward_dynamics(
        &self,
        q: &[f64],
        qd: &[f64],
        tau: &[f64],
        fr: &mut Frames,
        m: &mut SquareBuf,
        qdd: &mut [f64],
    ) -> Result<(), NotPositiveDefinite> {
        self.update_frames(q, fr);
        self.rnea_frames(fr, qd, None, true, qdd);
        for i in 0..self.n {
            qdd[i] = tau[i] - qdd[i];
        }
        self.mass_matrix_frames(fr, m);
        cholesky_in_place(m)?;
        cholesky_solve(m, qdd);
        Ok(())
    }

    /// Kinetic energy ½ Σ v_iᵀ I_i v_i + ½ Σ armature_i θ̇_i² (J) at frames of the current θ.
    pub fn kinetic_energy(&self, fr: &mut Frames, qd: &[f64]) -> f64 {
        let mut v = SpatialVec::<V4>::zero();
        let mut e = 0.0;
        for i in 0..self.n {
            v = v.add(&fr.s[i].scale(qd[i]));
            e += 0.5 * v.dot(&fr.inertia[i].apply(&v)) + 0.5 * self.bodies[i].armature * qd[i] * qd[i];
        }
        e
    }

    /// Potential energy −Σ m_i g·c_i (J) at frames of the current θ (zero at the world origin).
    pub fn potential_energy(&self, fr: &Frames) -> f64 {
        let mut e = 0.0;
        for i in 0..self.n {
            e -= self.gravity_world_m_per_s2.dot(&fr.inertia[i].first_moment_kg_m.na());
        }
        e
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Inertial, Joint, JointKind, JointLimits, pose_from_xyz_rpy};

    /// A 3-joint chain mixing revolute and prismatic joints with tilted axes and full inertias.
    fn mixed_chain() -> Chain {
        let body = |m: f64, c: [f64; 3], d: [f64; 3]| Inertial {
            mass_kg: m,
            com_m: Vector3::from(c),
            inertia_kg_m2: Matrix3::new(d[0], 0.01, 0.0, 0.01, d[1], -0.02, 0.0, -0.02, d[2]),
        };
        let j = |name: &str, kind, xyz, rpy, axis: [f64; 3], b| Joint {
            name: name.into(),
            kind,
            origin: pose_from_xyz_rpy(xyz, rpy),
            axis: Vector3::from(axis).normalize(),
            limits: Some(JointLimits {
                lower: -1.0,
                upper: 1.0,
            }),
            armature: 0.03,
            body: b,
        };
        Chain::new(
            "mixed".into(),
            "base".into(),
            "tip".into(),
            vec![
                j(
                    "a",
                    JointKind::Revolute,
                    [0.0, 0.0, 0.1],
                    [0.1, 0.0, 0.2],
                    [0.0, 0.0, 1.0],
                    body(2.0, [0.1, 0.02, 0.0], [0.1, 0.12, 0.08]),
                ),
                j(
                    "b",
                    JointKind::Prismatic,
                    [0.3, 0.0, 0.0],
                    [0.0, 0.3, 0.0],
                    [1.0, 0.2, 0.0],
                    body(1.0, [0.0, 0.05, 0.1], [0.05, 0.06, 0.07]),
                ),
                j(
                    "c",
                    JointKind::Revolute,
                    [0.0, 0.2, 0.1],
                    [0.0, 0.0, -0.4],
                    [0.0, 1.0, 1.0],
                    body(0.5, [0.05, 0.0, 0.02], [0.02, 0.03, 0.04]),
                ),
            ],
            Vector3::new(0.1, 0.0, 0.05),
            Inertial::zero(),
        )
        .unwrap()
    }

    #[test]
    fn tip_position_matches_kinematics_module() {
        let chain = mixed_chain();
        let model = RigidBodyModel::new(&chain, Vector3::zeros());
        let mut fr = Frames::new();
        let q = [0.3, 0.2, -0.7];
        model.update_frames(&q, &mut fr);
        let tip = crate::kinematics::tip_position(&chain, &q);
        assert!((tip - fr.tip_m()).norm() < 1e-14);
    }

    #[test]
    fn bias_matches_lagrangian_from_finite_differences_of_m_and_potential() {
        // C_i = Σ_jk (∂M_ij/∂q_k − ½ ∂M_jk/∂q_i) q̇_j q̇_k + ∂V/∂q_i, with the partials by
        // central differences of the CRBA inertia and of the potential energy.
        let chain = mixed_chain();
        let model = RigidBodyModel::new(&chain, Vector3::new(0.3, -1.0, -9.81));
        let mut fr = Frames::new();
        let q = [0.4, -0.1, 0.9];
        let qd = [1.1, -0.6, 0.8];
        let eps = 1e-6;
        let mut dm = [[[0.0; 3]; 3]; 3]; // dm[k][i][j] = ∂M_ij/∂q_k
        let mut dv = [0.0; 3];
        for k in 0..3 {
            let (mut qp, mut qm) = (q, q);
            qp[k] += eps;
            qm[k] -= eps;
            let (mut mp, mut mm) = (SquareBuf::zeros(3), SquareBuf::zeros(3));
            model.mass_matrix(&qp, &mut fr, &mut mp);
            let vp = model.potential_energy(&fr);
            model.mass_matrix(&qm, &mut fr, &mut mm);
            let vm = model.potential_energy(&fr);
            dv[k] = (vp - vm) / (2.0 * eps);
            for i in 0..3 {
                for j in 0..3 {
                    dm[k][i][j] = (mp.a[i][j] - mm.a[i][j]) / (2.0 * eps);
                }
            }
        }
        let mut c = [0.0; 3];
        model.bias(&q, &qd, &mut fr, &mut c);
        for i in 0..3 {
            let mut e = dv[i];
            for j in 0..3 {
                for k in 0..3 {
                    e += (dm[k][i][j] - 0.5 * dm[i][j][k]) * qd[j] * qd[k];
                }
            }
            assert!(
                (c[i] - e).abs() < 1e-7 * (1.0 + e.abs()),
                "C[{i}] = {} vs Lagrangian {e}",
                c[i]
            );
        }
    }

    #[test]
    fn mass_matrix_matches_sum_over_body_jacobians() {
        // M = Σ_i (J_v,iᵀ m_i J_v,i + J_ω,iᵀ I_i J_ω,i) + diag(armature), with each body's COM
        // Jacobian from the kinematics module on the chain truncated at that body.
        let chain = mixed_chain();
        let model = RigidBodyModel::new(&chain, Vector3::zeros());
        let q = [0.2, 0.15, -0.5];
        let mut fr = Frames::new();
        let mut m = SquareBuf::zeros(3);
        model.mass_matrix(&q, &mut fr, &mut m);
        let mut expect = [[0.0; 3]; 3];
        for b in 0..3 {
            let body = chain.joints[b].body;
            let sub = Chain::new(
                "s".into(),
                "base".into(),
                "t".into(),
                chain.joints[..=b].to_vec(),
                body.com_m,
                Inertial::zero(),
            )
            .unwrap();
            let mut jac = crate::kinematics::Jacobian::default();
            crate::kinematics::jacobian(&sub, &q[..=b], &mut jac);
            let r = jac.world_tip_rot;
            let iw = r * body.inertia_kg_m2 * r.transpose();
            for i in 0..=b {
                for j in 0..=b {
                    expect[i][j] += body.mass_kg * jac.lin[i].dot(&jac.lin[j]) + jac.ang[i].dot(&(iw * jac.ang[j]));
                }
            }
        }
        for i in 0..3 {
            expect[i][i] += chain.joints[i].armature;
            for j in 0..3 {
                assert!(
                    (m.a[i][j] - expect[i][j]).abs() < 1e-12,
                    "M[{i}][{j}] {} vs {}",
                    m.a[i][j],
                    expect[i][j]
                );
            }
        }
    }

    /// The addition-theorem shortcut equals libm's sin_cos of the shifted angle to a few ulps
    /// over the whole range it is used on (|d| ≤ 0.05) and any base angle.
    #[test]
    fn shifted_sin_cos_matches_libm() {
        let mut worst: f64 = 0.0;
        for i in 0..2001 {
            let base = -7.0 + 14.0 * (i as f64) / 2000.0;
            for j in 0..101 {
                let d = -0.05 + 0.1 * (j as f64) / 100.0;
                let (sb, cb) = base.sin_cos();
                let (s, c) = sin_cos_shifted_n::<1, V4>(&[sb], &[cb], &[d]);
                let (s, c) = (s[0], c[0]);
                let (se, ce) = (base + d).sin_cos();
                worst = worst.max((s - se).abs()).max((c - ce).abs());
            }
        }
        // Rounding of base + d alone is up to 8.9e-16 · |θ| / 8; a few ulps of 1 on top.
        assert!(worst < 2e-15, "worst deviation {worst:e}");
        // Lanes are independent: three angles at once give each angle's single-lane bits.
        let (bases, ds) = ([0.3f64, -2.0, 5.5], [0.049, -1e-5, -0.03]);
        let (sb, cb) = (bases.map(|b| b.sin()), bases.map(|b| b.cos()));
        let (s3, c3) = sin_cos_shifted_n::<3, V4>(&sb, &cb, &ds);
        for k in 0..3 {
            let (s1, c1) = sin_cos_shifted_n::<1, V4>(&[sb[k]], &[cb[k]], &[ds[k]]);
            assert_eq!((s3[k].to_bits(), c3[k].to_bits()), (s1[0].to_bits(), c1[0].to_bits()));
        }
    }
}
