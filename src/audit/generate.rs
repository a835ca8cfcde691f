//! The seeded generator of random reachable trajectories for coverage studies (`--generate N
//! --seed S`): lines, arcs and joint-space segments.
//!
//! Trajectory i is drawn from a SplitMix64 stream keyed by (seed, i) only, so it is the same
//! whichever shard, thread count or resume computes it. Reachability by construction:
//! - every trajectory starts at a random configuration q0 inside the joint limits (shrunk by
//!   [`LIMIT_MARGIN`] of each range), and the Cartesian primitives start at its tip FK(q0), so
//!   the IK starts on a solution;
//! - a **line** runs from FK(q0) to FK(q1), q1 a random joint-space neighbour of q0, so its end
//!   is reachable too and the IK follows a short path between two solutions;
//! - an **arc** of random radius, sweep and plane starts at FK(q0);
//! - a **joint** segment is a rest-to-rest quintic from q0 to q1 (monotone per joint, so it
//!   stays inside the limits; always valid).
//!
//! A line or arc whose IK fails (out of reach, a joint limit, the tip-deviation check) is drawn
//! again from (seed, i, attempt), up to [`MAX_ATTEMPTS`] times, then replaced by the joint
//! segment of the first attempt: every index yields a trajectory.

use crate::analysis::scan::{SplitMixStream, splitmix64};
use crate::input::InputLog;
use crate::kinematics::TaskSpace;
use crate::kinematics::ik::{Elbow, Planar2R};
use crate::kinematics::tip_position;
use crate::model::{Chain, JointKind};
use crate::trajectory::{self, BuiltTrajectory, JointTrajectory, TrajectoryDto};
use nalgebra::Vector3;
use std::collections::BTreeMap;
use std::f64::consts::PI;

/// Fraction of each joint range kept free at both ends for the start configuration.
pub const LIMIT_MARGIN: f64 = 0.05;
/// Attempts at a line or arc before falling back to a joint segment.
pub const MAX_ATTEMPTS: u64 = 6;
/// IK knot spacing of generated lines and arcs (m). Coarser than the study default (1 mm) to
/// bound the IK cost; the builder still rejects any spline deviating more than 1 µm from the
/// primitive at segment midpoints, so accuracy is checked, not assumed.
pub const KNOT_SPACING_M: f64 = 4e-3;
/// Largest joint step between q0 and q1 (rad; prismatic joints: this fraction of the range).
const JOINT_STEP_RAD: f64 = 0.4;
/// Shortest generated line (m).
const MIN_LINE_M: f64 = 0.02;

/// The kind of a generated trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum GeneratedKind {
    /// Straight tip line.
    Line,
    /// Circular tip arc.
    Arc,
    /// Joint-space rest-to-rest quintic.
    Joint,
}

/// One generated trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct Generated {
    /// What was drawn first.
    pub drawn: GeneratedKind,
    /// What it is (a joint segment when every line/arc attempt failed).
    pub kind: GeneratedKind,
    /// Attempts made.
    pub attempts: u64,
    /// The trajectory.
    pub trajectory: BuiltTrajectory,
}

/// A counter-based stream: SplitMix64 outputs from a key.
/// Trajectory `index`'s stream (attempt `attempt`) of the audit `seed`.
fn stream(seed: u64, index: u64, attempt: u64) -> SplitMixStream {
    SplitMixStream::new(splitmix64(
        seed ^ splitmix64(index ^ splitmix64(attempt ^ 0x6761_696e_6365_7274)),
    ))
}

/// The generator for one chain and task.
#[derive(Debug)]
pub struct Generator<'a> {
    chain: &'a Chain,
    task: TaskSpace,
    seed: u64,
    names: Vec<String>,
    /// Joint limits (unlimited revolute joints: [−π, π]).
    lo: Vec<f64>,
    hi: Vec<f64>,
    planar: Option<Planar2R>,
}

impl<'a> Generator<'a> {
    /// A generator of trajectories for `chain` in `task`, keyed by `seed`.
    pub fn new(chain: &'a Chain, task: TaskSpace, seed: u64) -> Self {
        let (lo, hi) = chain
            .joints
            .iter()
            .map(|j| match j.limits {
                Some(l) => (l.lower, l.upper),
                None => (-PI, PI),
            })
            .unzip();
        Self {
            chain,
            task,
            seed,
            names: chain.joints.iter().map(|j| j.name.clone()).collect(),
            lo,
            hi,
            planar: Planar2R::detect(chain, &task),
        }
    }

    fn random_q(&self, s: &mut SplitMixStream) -> Vec<f64> {
        (0..self.lo.len())
            .map(|k| {
                let m = LIMIT_MARGIN * (self.hi[k] - self.lo[k]);
                s.uniform(self.lo[k] + m, self.hi[k] - m)
            })
            .collect()
    }

    fn neighbour(&self, q0: &[f64], s: &mut SplitMixStream) -> Vec<f64> {
        q0.iter()
            .enumerate()
            .map(|(k, &q)| {
                let range = self.hi[k] - self.lo[k];
                let step = match self.chain.joints[k].kind {
                    JointKind::Revolute => JOINT_STEP_RAD.min(0.5 * range),
                    JointKind::Prismatic => JOINT_STEP_RAD * range,
                };
                (q + s.uniform(-step, step)).clamp(self.lo[k], self.hi[k])
            })
            .collect()
    }

    fn point(&self, p: &Vector3<f64>) -> Vec<f64> {
        if self.task == TaskSpace::PlanarXy {
            vec![p.x, p.y]
        } else {
            vec![p.x, p.y, p.z]
        }
    }

    /// IK settings of a primitive starting at q0: the elbow branch of a planar 2R arm, else the
    /// damped-least-squares seed q0.
    fn ik(&self, q0: &[f64]) -> (Option<Elbow>, Option<BTreeMap<String, f64>>) {
        match &self.planar {
            Some(arm) => {
                let rho = arm.relative_link_angle_rad(q0[1]);
                (Some(if rho >= 0.0 { Elbow::Positive } else { Elbow::Negative }), None)
            }
            None => (None, Some(self.names.iter().cloned().zip(q0.iter().copied()).collect())),
        }
    }

    /// A Cartesian spec for this attempt, or `None` when the draw is degenerate.
    fn primitive(&self, kind: GeneratedKind, s: &mut SplitMixStream) -> Option<TrajectoryDto> {
        let q0 = self.random_q(s);
        let p0 = tip_position(self.chain, &q0);
        let speed = s.uniform(0.05, 0.25);
        let (elbow, ik_seed_rad) = self.ik(&q0);
        let planar = self.task == TaskSpace::PlanarXy;
        match kind {
            GeneratedKind::Line => {
                let q1 = self.neighbour(&q0, s);
                let mut p1 = tip_position(self.chain, &q1);
                if planar {
                    p1.z = p0.z;
                }
                if (p1 - p0).norm() < MIN_LINE_M {
                    return None;
                }
                Some(TrajectoryDto::Line {
                    start_m: self.point(&p0),
                    end_m: self.point(&p1),
                    speed_m_per_s: speed,
                    elbow,
                    ik_seed_rad,
                    knot_spacing_m: Some(KNOT_SPACING_M),
                    comment: None,
                })
            }
            GeneratedKind::Arc => {
                let r = s.uniform(0.03, 0.15);
                let sweep_deg = s.uniform(45.0, 180.0) * if s.uniform(0.0, 1.0) < 0.5 { -1.0 } else { 1.0 };
                let phi0_deg = s.uniform(0.0, 360.0);
                let (u, v) = if planar {
                    (Vector3::x(), Vector3::y())
                } else {
                    // u uniform on the sphere, v uniform on the circle orthogonal to it.
                    let z = s.uniform(-1.0, 1.0);
                    let a = s.uniform(0.0, 2.0 * PI);
                    let rxy = (1.0 - z * z).max(0.0).sqrt();
                    let u = Vector3::new(rxy * a.cos(), rxy * a.sin(), z);
                    let helper = if u.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
                    let e1 = u.cross(&helper).normalize();
                    let e2 = u.cross(&e1);
                    let b = s.uniform(0.0, 2.0 * PI);
                    (u, e1 * b.cos() + e2 * b.sin())
                };
                let phi0 = phi0_deg.to_radians();
                let c = p0 - (u * phi0.cos() + v * phi0.sin()) * r;
                Some(TrajectoryDto::Arc {
                    center_m: self.point(&c),
                    radius_m: r,
                    start_angle_deg: phi0_deg,
                    end_angle_deg: phi0_deg + sweep_deg,
                    speed_m_per_s: speed,
                    plane_u: (!planar).then(|| [u.x, u.y, u.z]),
                    plane_v: (!planar).then(|| [v.x, v.y, v.z]),
                    elbow,
                    ik_seed_rad,
                    knot_spacing_m: Some(KNOT_SPACING_M),
                    comment: None,
                })
            }
            GeneratedKind::Joint => None,
        }
    }

    /// The rest-to-rest joint segment of a stream: q0 → q1 in T = max(0.5 s, max|Δq| / v).
    fn joint_segment(&self, s: &mut SplitMixStream) -> BuiltTrajectory {
        let q0 = self.random_q(s);
        let q1 = self.neighbour(&q0, s);
        let v = s.uniform(0.3, 1.0);
        let dq = q0.iter().zip(&q1).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        let t = (dq / v).max(0.5);
        let z = vec![0.0; q0.len()];
        // Invariant: two strictly increasing finite times and finite values of the chain's
        // length (drawn inside the limits), which is all the constructor checks.
        let tr = JointTrajectory::quintic_hermite(
            self.names.clone(),
            &[0.0, t],
            &[q0, q1],
            &[z.clone(), z.clone()],
            &[z.clone(), z],
        )
        .expect("generated joint segment is valid");
        BuiltTrajectory {
            trajectory: tr.with_scheme("generated rest-to-rest quintic joint segment"),
            cartesian: None,
        }
    }

    /// Trajectory number `index`.
    pub fn generate(&self, index: u64) -> Generated {
        let mut s0 = stream(self.seed, index, 0);
        let u = s0.uniform(0.0, 3.0);
        let drawn = if u < 1.0 {
            GeneratedKind::Line
        } else if u < 2.0 {
            GeneratedKind::Arc
        } else {
            GeneratedKind::Joint
        };
        if drawn != GeneratedKind::Joint {
            for attempt in 1..=MAX_ATTEMPTS {
                let mut s = stream(self.seed, index, attempt);
                let Some(spec) = self.primitive(drawn, &mut s) else {
                    continue;
                };
                let mut log = InputLog::default();
                if let Ok(trajectory) = trajectory::build(
                    &spec,
                    &crate::input::Folder::working_directory(),
                    self.chain,
                    &self.task,
                    &mut log,
                ) {
                    return Generated {
                        drawn,
                        kind: drawn,
                        attempts: attempt,
                        trajectory,
                    };
                }
            }
        }
        let trajectory = self.joint_segment(&mut s0);
        Generated {
            drawn,
            kind: GeneratedKind::Joint,
            attempts: if drawn == GeneratedKind::Joint { 1 } else { MAX_ATTEMPTS },
            trajectory,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::Study;
    use crate::trajectory::MAX_TIP_DEVIATION_M;

    /// Tip polyline length over `n` uniform samples.
    fn polyline_m(chain: &Chain, t: &JointTrajectory, n: usize) -> f64 {
        let mut q = vec![0.0; chain.dof()];
        let mut prev: Option<Vector3<f64>> = None;
        let mut len = 0.0;
        for i in 0..=n {
            t.position(
                t.t_start_s() + (t.t_end_s() - t.t_start_s()) * i as f64 / n as f64,
                &mut q,
            );
            let p = tip_position(chain, &q);
            if let Some(pp) = prev {
                len += (p - pp).norm();
            }
            prev = Some(p);
        }
        len
    }

    fn check(study_path: &str, count: u64) {
        let study = Study::load(std::path::Path::new(study_path)).unwrap();
        let chain = &study.chain;
        let g = Generator::new(chain, study.task, 11);
        let other = Generator::new(chain, study.task, 12);
        let mut kinds = std::collections::HashMap::new();
        let mut fallbacks = 0;
        let mut q = vec![0.0; chain.dof()];
        for i in 0..count {
            let a = g.generate(i);
            // Determinism: (seed, index) alone decide the trajectory.
            assert_eq!(a, Generator::new(chain, study.task, 11).generate(i));
            assert_ne!(a.trajectory, other.generate(i).trajectory, "seed must matter");
            *kinds.entry(a.kind).or_insert(0) += 1;
            if a.kind != a.drawn {
                fallbacks += 1;
            }
            let t = &a.trajectory.trajectory;
            // Inside the joint limits at 200 samples (knots are checked by the builder; between
            // knots a cubic may bulge by far less than the 5 % margin).
            for k in 0..=200 {
                t.position(t.t_start_s() + (t.t_end_s() - t.t_start_s()) * k as f64 / 200.0, &mut q);
                for (j, joint) in chain.joints.iter().enumerate() {
                    if let Some(l) = joint.limits {
                        assert!(
                            q[j] >= l.lower - 1e-9 && q[j] <= l.upper + 1e-9,
                            "#{i} joint {} at {}",
                            joint.name,
                            q[j]
                        );
                    }
                }
            }
            match (a.kind, &a.trajectory.cartesian) {
                (GeneratedKind::Joint, c) => assert!(c.is_none()),
                (kind, Some(c)) => {
                    assert!(c.max_tip_deviation_m <= MAX_TIP_DEVIATION_M);
                    // The forward kinematics of the joint spline traces the primitive's length
                    // (the polyline of 4000 chords of a ≤ 180° arc is short by < 1e-6 relative).
                    let len = polyline_m(chain, t, 4000);
                    assert!(
                        (len - c.length_m).abs() <= 1e-5 * c.length_m + 1e-5,
                        "#{i} {kind:?}: {len} vs {}",
                        c.length_m
                    );
                    if kind == GeneratedKind::Line {
                        t.position(t.t_start_s(), &mut q);
                        let p0 = tip_position(chain, &q);
                        t.position(t.t_end_s(), &mut q);
                        let p1 = tip_position(chain, &q);
                        let chord = if study.task == TaskSpace::PlanarXy {
                            (p1 - p0).xy().norm()
                        } else {
                            (p1 - p0).norm()
                        };
                        assert!((chord - c.length_m).abs() < 1e-8, "a line's chord is its length");
                    }
                }
                (kind, None) => panic!("#{i}: {kind:?} without Cartesian info"),
            }
        }
        for k in [GeneratedKind::Line, GeneratedKind::Arc, GeneratedKind::Joint] {
            assert!(kinds.get(&k).copied().unwrap_or(0) >= count as usize / 6, "{kinds:?}");
        }
        assert!(
            fallbacks * 10 <= count,
            "{fallbacks} of {count} fell back to joint segments"
        );
    }

    #[test]
    fn panda_trajectories_are_deterministic_reachable_and_mixed() {
        check("specs/panda/study.json", 48);
    }

    #[test]
    fn planar_2r_trajectories_use_the_closed_form_ik() {
        check("specs/umn/study.json", 48);
    }
}
