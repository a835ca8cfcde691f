//! The environment: a plane wall that pushes back on the robot's contact point.
//!
//! - **Geometry.** The wall is the half-space behind the plane through `point_world_m` with the
//!   unit outward normal n (pointing from the wall into free space, towards the robot). The
//!   contact point is the tip point, or, for a spherical end effector of radius r centred on the
//!   tip point, the sphere's point nearest the wall, x_c = x_tip − r n. Penetration
//!   δ = (p_wall − x_tip)·n + r.
//! - **Normal force** (compressive only): f_n = max(0, k_e δ + b δ̇) while δ > 0, else 0, with
//!   δ̇ = −(v_c − v_surface)·n. The paper's wall is a pure spring (b = 0).
//! - **Friction** (regularised Coulomb): f_t = −μ f_n tanh(|v_t| / v_s) v_t / |v_t|, with v_t the
//!   tangential slip velocity of the contact point relative to the wall surface. tanh makes the
//!   law smooth (RK4 and the finite-difference monodromy need a differentiable right-hand side);
//!   below v_s it acts as viscous friction of coefficient μ f_n / v_s, above a few v_s it is
//!   Coulomb friction. Paper default v_s = 1e-3 m/s.
//! - The force on the robot, f = f_n n + f_t, acts at x_c; the joints feel τ_ext = J_cᵀ f.
//!
//! `surface_velocity_world_m_per_s` is the tangential velocity of the wall surface itself: zero
//! for a fixed wall; the monodromy analysis uses it to keep a frozen robot in steady sliding.

use super::dynamics::V4;
use super::lanes::Lane;
use crate::input::checks::{FieldError, non_negative, positive};
use nalgebra::Vector3;

/// A plane wall with a compressive spring-damper and regularised Coulomb friction.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Environment {
    /// A point on the wall surface (world, m).
    #[serde(serialize_with = "ser_vec3")]
    pub point_world_m: Vector3<f64>,
    /// Unit outward normal of the wall (world), pointing from the wall towards free space.
    #[serde(serialize_with = "ser_vec3")]
    pub normal_world: Vector3<f64>,
    /// Contact stiffness k_e (N/m), > 0.
    pub stiffness_n_per_m: f64,
    /// Contact damping b (N·s/m), ≥ 0 (0 = pure spring, the paper's wall).
    pub damping_n_s_per_m: f64,
    /// Coulomb friction coefficient μ, ≥ 0.
    pub friction_coefficient: f64,
    /// Velocity scale v_s of the tanh friction regularisation (m/s), > 0.
    pub friction_velocity_scale_m_per_s: f64,
    /// Radius r of a spherical end effector centred on the tip point (m); 0 = the tip point.
    pub contact_radius_m: f64,
    /// Tangential velocity of the wall surface (world, m/s); zero for a fixed wall.
    #[serde(serialize_with = "ser_vec3")]
    pub surface_velocity_world_m_per_s: Vector3<f64>,
}

/// The uncertain wall parameters a sampled-data certificate must hold over: closed ranges of
/// k_e and μ. `None`: the environment's single value.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct WallRanges {
    /// [lo, hi] of k_e (N/m).
    pub stiffness_n_per_m: Option<[f64; 2]>,
    /// [lo, hi] of μ.
    pub friction_coefficient: Option<[f64; 2]>,
}

impl WallRanges {
    /// The k_e range, `env`'s single value without one.
    pub fn stiffness_or(&self, env: &Environment) -> [f64; 2] {
        let k = env.stiffness_n_per_m;
        self.stiffness_n_per_m.unwrap_or([k, k])
    }

    /// The μ range, `env`'s single value without one.
    pub fn friction_or(&self, env: &Environment) -> [f64; 2] {
        let m = env.friction_coefficient;
        self.friction_coefficient.unwrap_or([m, m])
    }
}

fn ser_vec3<S: serde::Serializer>(v: &Vector3<f64>, s: S) -> Result<S::Ok, S::Error> {
    serde::Serialize::serialize(&[v.x, v.y, v.z], s)
}

/// The contact force at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactForce {
    /// Penetration δ (m); ≤ 0 means no contact.
    pub penetration_m: f64,
    /// Normal force magnitude f_n ≥ 0 (N).
    pub normal_n: f64,
    /// Tangential (friction) force on the robot (world, N).
    pub tangential_world_n: Vector3<f64>,
    /// Total force on the robot, f_n n + f_t (world, N).
    pub force_world_n: Vector3<f64>,
    /// World point where the force acts (m).
    pub point_world_m: Vector3<f64>,
    /// ∂|f_t|/∂|v_t| scale of the friction law at this state, max(sech², tanh(x)/x)·μ f_n / v_s
    /// (N·s/m): the largest viscous coefficient the regularised friction presents, used for the
    /// integrator step warning.
    pub friction_viscosity_n_s_per_m: f64,
}

impl Environment {
    /// Checks the wall parameters; the error names the field.
    pub fn validate(&self) -> Result<(), FieldError> {
        if !self.point_world_m.iter().all(|v| v.is_finite()) {
            return Err(FieldError::new("wall.point_world_m", "expected finite numbers"));
        }
        let nn = self.normal_world.norm();
        if !nn.is_finite() || (nn - 1.0).abs() > 1e-9 {
            return Err(FieldError::new(
                "wall.normal_world",
                format!("expected a unit vector, norm is {nn}"),
            ));
        }
        positive("stiffness_n_per_m", self.stiffness_n_per_m)?;
        non_negative("damping_n_s_per_m", self.damping_n_s_per_m)?;
        non_negative("friction_coefficient", self.friction_coefficient)?;
        positive("friction_velocity_scale_m_per_s", self.friction_velocity_scale_m_per_s)?;
        non_negative("contact_radius_m", self.contact_radius_m)?;
        let vs = self.surface_velocity_world_m_per_s;
        if !vs.iter().all(|v| v.is_finite()) || vs.dot(&self.normal_world).abs() > 1e-12 * (1.0 + vs.norm()) {
            return Err(FieldError::new(
                "surface_velocity_world_m_per_s",
                "expected a finite velocity tangent to the wall",
            ));
        }
        Ok(())
    }

    /// Penetration of a tip point (m): positive inside the wall.
    #[inline(always)]
    pub fn penetration_m(&self, tip_world_m: &Vector3<f64>) -> f64 {
        self.lanes().penetration_m(V4::from_na(tip_world_m))
    }

    /// Contact point on the end effector for a tip point (world, m).
    #[inline(always)]
    pub fn contact_point_m(&self, tip_world_m: &Vector3<f64>) -> Vector3<f64> {
        self.lanes().contact_point_m(V4::from_na(tip_world_m)).na()
    }

    /// The contact force for a tip point at `tip_world_m` whose contact point moves with
    /// `contact_velocity_world_m_per_s` (m/s).
    pub fn force(&self, tip_world_m: &Vector3<f64>, contact_velocity_world_m_per_s: &Vector3<f64>) -> ContactForce {
        let c = self
            .lanes()
            .force(V4::from_na(tip_world_m), V4::from_na(contact_velocity_world_m_per_s));
        ContactForce {
            penetration_m: c.penetration_m,
            normal_n: c.normal_n,
            tangential_world_n: c.tangential_world_n.na(),
            force_world_n: c.force_world_n.na(),
            point_world_m: c.point_world_m.na(),
            friction_viscosity_n_s_per_m: c.friction_viscosity_n_s_per_m,
        }
    }

    /// The wall in the padded-vector form of the dynamics, with 1/v_s precomputed: built once
    /// per closed loop, evaluated at every RK4 stage.
    pub(crate) fn lanes(&self) -> WallLanes {
        WallLanes {
            point_world_m: V4::from_na(&self.point_world_m),
            normal_world: V4::from_na(&self.normal_world),
            surface_velocity_world_m_per_s: V4::from_na(&self.surface_velocity_world_m_per_s),
            stiffness_n_per_m: self.stiffness_n_per_m,
            damping_n_s_per_m: self.damping_n_s_per_m,
            friction_coefficient: self.friction_coefficient,
            inv_velocity_scale_s_per_m: 1.0 / self.friction_velocity_scale_m_per_s,
            contact_radius_m: self.contact_radius_m,
        }
    }
}

/// [`Environment`] with its vectors as [`V4`]: the one implementation of the contact law, for
/// any [`Lane`] type (the integrator's stages and [`Environment::force`] alike).
#[derive(Debug, Clone, Copy)]
pub(crate) struct WallLanes {
    point_world_m: V4,
    normal_world: V4,
    surface_velocity_world_m_per_s: V4,
    stiffness_n_per_m: f64,
    damping_n_s_per_m: f64,
    friction_coefficient: f64,
    inv_velocity_scale_s_per_m: f64,
    contact_radius_m: f64,
}

/// [`ContactForce`] in lane form.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ContactLanes<L> {
    pub penetration_m: f64,
    pub normal_n: f64,
    pub tangential_world_n: L,
    pub force_world_n: L,
    pub point_world_m: L,
    pub friction_viscosity_n_s_per_m: f64,
}

impl WallLanes {
    /// Penetration δ = (p_wall − x_tip)·n + r (m).
    #[inline(always)]
    pub(crate) fn penetration_m<L: Lane>(&self, tip: L) -> f64 {
        (L::from_v4(self.point_world_m) - tip).dot(L::from_v4(self.normal_world)) + self.contact_radius_m
    }

    /// Contact point x_c = x_tip − r n (m).
    #[inline(always)]
    pub(crate) fn contact_point_m<L: Lane>(&self, tip: L) -> L {
        L::from_v4(self.normal_world).scale_add(-self.contact_radius_m, tip)
    }

    /// The contact law of the module documentation at a tip point `tip` whose contact point
    /// moves with `vc` (world, m and m/s).
    #[inline(always)]
    pub(crate) fn force<L: Lane>(&self, tip: L, vc: L) -> ContactLanes<L> {
        let n = L::from_v4(self.normal_world);
        let delta = self.penetration_m(tip);
        let point = self.contact_point_m(tip);
        if delta <= 0.0 {
            return ContactLanes {
                penetration_m: delta,
                normal_n: 0.0,
                tangential_world_n: L::zero(),
                force_world_n: L::zero(),
                point_world_m: point,
                friction_viscosity_n_s_per_m: 0.0,
            };
        }
        let v_rel = vc - L::from_v4(self.surface_velocity_world_m_per_s);
        let vn = v_rel.dot(n);
        let f_n = self
            .stiffness_n_per_m
            .mul_add(delta, -(self.damping_n_s_per_m * vn))
            .max(0.0);
        let v_t = n.scale_add(-vn, v_rel);
        let speed = v_t.dot(v_t).sqrt();
        let inv_vs = self.inv_velocity_scale_s_per_m;
        let x = speed * inv_vs;
        let mu_fn = self.friction_coefficient * f_n;
        // f_t = −g v_t with g = μ f_n tanh(x)/(x v_s) = μ f_n tanh(x)/|v_t|: the series of
        // tanh(x)/x near 0, so that a sticking contact stays smooth, and otherwise one division
        // right after the square root (the slip-to-force path is on the RK4 stage's critical
        // dependency chain).
        let (gain, tanh_over_x, th) = if x < 1e-4 {
            let t = 1.0 - x * x / 3.0;
            (mu_fn * inv_vs * t, t, x)
        } else {
            // tanh(x) rounds to 1 for x > 19.1; libm's own branch returns exactly 1 from 22 on,
            // so this shortcut is bit-identical and skips the call while sliding.
            let th = if x >= 22.0 { 1.0 } else { x.tanh() };
            ((mu_fn * th) / speed, th / x, th)
        };
        let f_t = v_t.scale(-gain);
        let viscosity = mu_fn * inv_vs * tanh_over_x.max(1.0 - th * th);
        ContactLanes {
            penetration_m: delta,
            normal_n: f_n,
            tangential_world_n: f_t,
            force_world_n: n.scale_add(f_n, f_t),
            point_world_m: point,
            friction_viscosity_n_s_per_m: viscosity,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wall() -> Environment {
        Environment {
            point_world_m: Vector3::new(0.53, 0.0, 0.0),
            normal_world: Vector3::new(-1.0, 0.0, 0.0),
            stiffness_n_per_m: 80_000.0,
            damping_n_s_per_m: 0.0,
            friction_coefficient: 0.4,
            friction_velocity_scale_m_per_s: 1e-3,
            contact_radius_m: 0.0,
            surface_velocity_world_m_per_s: Vector3::zeros(),
        }
    }

    #[test]
    fn spring_pushes_back_along_the_normal_and_friction_opposes_sliding() {
        let w = wall();
        let c = w.force(&Vector3::new(0.531, 0.1, 0.0), &Vector3::new(0.0, 0.42, 0.0));
        assert!((c.penetration_m - 0.001).abs() < 1e-12);
        assert!((c.normal_n - 80.0).abs() < 1e-9);
        assert!(c.force_world_n.x < 0.0, "the wall pushes the robot back towards −x");
        // Sliding at 420 v_s: tanh = 1 to machine precision, f_t = −μ f_n ŷ.
        assert!((c.tangential_world_n.y + 0.4 * 80.0).abs() < 1e-9);
        let free = w.force(&Vector3::new(0.529, 0.0, 0.0), &Vector3::new(1.0, 1.0, 0.0));
        assert_eq!(free.force_world_n, Vector3::zeros());
    }

    #[test]
    fn friction_is_viscous_below_the_velocity_scale_and_damper_is_compressive_only() {
        let mut w = wall();
        let c = w.force(&Vector3::new(0.5305, 0.0, 0.0), &Vector3::new(0.0, 1e-8, 0.0));
        // μ f_n v / v_s for v ≪ v_s.
        assert!((c.tangential_world_n.y + 0.4 * 40.0 * 1e-8 / 1e-3).abs() < 1e-12);
        w.damping_n_s_per_m = 1000.0;
        // Leaving the wall fast: the damper would pull, the wall cannot: f_n = 0.
        let c = w.force(&Vector3::new(0.5305, 0.0, 0.0), &Vector3::new(-1.0, 0.0, 0.0));
        assert_eq!(c.normal_n, 0.0);
        // Entering: spring plus damper, δ̇ = 0.01 m/s.
        let c = w.force(&Vector3::new(0.5305, 0.0, 0.0), &Vector3::new(0.01, 0.0, 0.0));
        assert!((c.normal_n - (40.0 + 10.0)).abs() < 1e-9);
    }

    #[test]
    fn sphere_contact_point_is_offset_along_the_normal() {
        let mut w = wall();
        w.contact_radius_m = 0.02;
        let c = w.force(&Vector3::new(0.511, 0.0, 0.0), &Vector3::zeros());
        assert!((c.penetration_m - 0.001).abs() < 1e-12);
        assert!((c.point_world_m.x - 0.531).abs() < 1e-12);
    }
}
