//! The workspace map of σmin(S) for figure 5: where in the workspace the sufficient condition
//! (eq. 19) can certify a compensator gain H0 at all.
//!
//! - **Planar 2R arms** (task `planar_xy`, [`Planar2R`]): a square grid over the reachable
//!   disc; at each cell centre the closed-form IK on the study's elbow branch (the branch of the
//!   trajectory's start configuration), then σmin(S) there (eq. 14). Cells outside the annulus
//!   |‖a‖ − ‖b‖| ≤ r ≤ ‖a‖ + ‖b‖ are unreachable (NaN).
//! - **Other arms**: a slice of joint space through the trajectory's argmin configuration,
//!   varying the two joints along which σmin(S) changes most there (central differences), the
//!   others held at their argmin values.
//!
//! Rows are computed in parallel (rayon) and collected in order: the map is identical for any
//! thread count.

use crate::analysis::certify::PathCertificate;
use crate::analysis::metrics::{SensitivityProblem, evaluate};
use crate::kinematics::ik::{Elbow, Planar2R};
use crate::kinematics::{Jacobian, jacobian};
use crate::model::{Chain, JointKind};
use crate::study::Scenario;
use rayon::prelude::*;
use std::f64::consts::PI;

/// Which kind of map.
#[derive(Debug, Clone, PartialEq)]
pub enum MapKind {
    /// World xy grid over the reachable disc of a planar 2R arm.
    PlanarDisc {
        /// Elbow branch used by the IK.
        elbow: Elbow,
        /// Joint 1's axis position (world xy, m).
        origin_xy_m: [f64; 2],
        /// Inner radius of the reachable annulus (m).
        r_min_m: f64,
        /// Outer radius of the reachable annulus (m).
        r_max_m: f64,
    },
    /// A two-joint slice of joint space.
    JointSlice {
        /// Names of the two varied joints (x axis, y axis).
        joints: [String; 2],
        /// The other joints and the values they are held at (rad or m).
        fixed: Vec<(String, f64)>,
    },
}

/// σmin(S) over a 2-D grid, with the trajectory in the same coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct WorkspaceMap {
    /// What the axes are.
    pub kind: MapKind,
    /// x-axis label with unit.
    pub x_label: String,
    /// y-axis label with unit.
    pub y_label: String,
    /// x range [min, max] of the grid's outer edges.
    pub x_range: [f64; 2],
    /// y range [min, max] of the grid's outer edges.
    pub y_range: [f64; 2],
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
    /// σmin(S) at the cell centres (m/N), row-major from the lowest y row; NaN = unreachable.
    pub sigma_min_s: Vec<f64>,
    /// The commanded trajectory in map coordinates (at the certificate's samples).
    pub path: Vec<[f64; 2]>,
}

impl WorkspaceMap {
    /// Centre of cell (i, j) (column i along x, row j along y).
    pub fn cell_centre(&self, i: usize, j: usize) -> [f64; 2] {
        let dx = (self.x_range[1] - self.x_range[0]) / self.nx as f64;
        let dy = (self.y_range[1] - self.y_range[0]) / self.ny as f64;
        [
            self.x_range[0] + (i as f64 + 0.5) * dx,
            self.y_range[0] + (j as f64 + 0.5) * dy,
        ]
    }

    /// σmin(S) at cell (i, j).
    pub fn at(&self, i: usize, j: usize) -> f64 {
        self.sigma_min_s[j * self.nx + i]
    }

    /// Largest finite value on the map (0 if none).
    pub fn max_finite(&self) -> f64 {
        self.sigma_min_s
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max)
    }

    /// Fraction of the reachable cells where σmin(S) ≤ h0, i.e. where eq. (19) cannot certify
    /// H0 even at a single configuration.
    pub fn uncertified_fraction(&self, h0_m_per_n: f64) -> f64 {
        let (mut bad, mut all) = (0usize, 0usize);
        for v in self.sigma_min_s.iter().filter(|v| v.is_finite()) {
            all += 1;
            if *v <= h0_m_per_n {
                bad += 1;
            }
        }
        if all == 0 { 0.0 } else { bad as f64 / all as f64 }
    }
}

/// Evaluates σmin(S) at the cells of a grid: `config(x, y, q)` writes the configuration of a
/// cell centre into `q` and returns false where the cell is unreachable.
fn fill_grid(
    chain: &Chain,
    prob: &SensitivityProblem,
    x_range: [f64; 2],
    y_range: [f64; 2],
    n: [usize; 2],
    config: &(dyn Fn(f64, f64, &mut [f64]) -> bool + Sync),
) -> Vec<f64> {
    let dof = chain.dof();
    let dx = (x_range[1] - x_range[0]) / n[0] as f64;
    let dy = (y_range[1] - y_range[0]) / n[1] as f64;
    let rows: Vec<Vec<f64>> = crate::with_task_dim!(prob.task, M => {
        let proj = prob.projector::<M>();
        (0..n[1])
            .into_par_iter()
            .map_init(
                || (Jacobian::default(), vec![0.0; dof]),
                |(jac, q), j| {
                    let y = y_range[0] + (j as f64 + 0.5) * dy;
                    (0..n[0])
                        .map(|i| {
                            let x = x_range[0] + (i as f64 + 0.5) * dx;
                            if config(x, y, q) {
                                evaluate::<M>(chain, prob, &proj, q, jac).sigma_min_s
                            } else {
                                f64::NAN
                            }
                        })
                        .collect()
                },
            )
            .collect()
    });
    rows.concat()
}

/// The workspace map of a study (`cells` along each axis, at least 8). Planar 2R arms get the
/// disc, all others a joint slice through the argmin of σmin(S) on the path.
pub fn workspace_map(scenario: &Scenario, pc: &PathCertificate, cells: usize) -> WorkspaceMap {
    let study = scenario.study();
    let cells = cells.max(8);
    let chain = &study.chain;
    let prob = scenario.problem();
    let traj = &study.trajectory.trajectory;
    let dof = chain.dof();
    let mut q = vec![0.0; dof];
    let path_q: Vec<Vec<f64>> = pc
        .samples
        .iter()
        .map(|s| {
            traj.position(s.t_s, &mut q);
            q.clone()
        })
        .collect();
    if let Some(arm) = Planar2R::detect(chain, &study.task) {
        let q0 = path_q.first().cloned().unwrap_or_else(|| vec![0.0; dof]);
        let elbow = if arm.relative_link_angle_rad(q0[1]) >= 0.0 {
            Elbow::Positive
        } else {
            Elbow::Negative
        };
        // Link vectors at q = 0, as Planar2R::detect measures them.
        let mut jac = Jacobian::default();
        jacobian(chain, &[0.0, 0.0], &mut jac);
        let o = jac.world_joint_pos_m[0];
        let a = (jac.world_joint_pos_m[1] - o).xy().norm();
        let b = (jac.world_tip_m - jac.world_joint_pos_m[1]).xy().norm();
        let (r_min, r_max) = ((a - b).abs(), a + b);
        let x_range = [o.x - r_max, o.x + r_max];
        let y_range = [o.y - r_max, o.y + r_max];
        let config = move |x: f64, y: f64, q: &mut [f64]| -> bool {
            let r = (x - o.x).hypot(y - o.y);
            // Strictly inside the annulus: on its edges S is singular and IK ill-conditioned.
            if r <= r_min || r >= r_max {
                return false;
            }
            match arm.solve([x, y], elbow) {
                Ok(s) => {
                    q[..2].copy_from_slice(&s);
                    true
                }
                Err(_) => false,
            }
        };
        let sigma = fill_grid(chain, &prob, x_range, y_range, [cells, cells], &config);
        let path = pc
            .samples
            .iter()
            .map(|s| [s.m.world_tip_m[0], s.m.world_tip_m[1]])
            .collect();
        return WorkspaceMap {
            kind: MapKind::PlanarDisc {
                elbow,
                origin_xy_m: [o.x, o.y],
                r_min_m: r_min,
                r_max_m: r_max,
            },
            x_label: "world x (m)".into(),
            y_label: "world y (m)".into(),
            x_range,
            y_range,
            nx: cells,
            ny: cells,
            sigma_min_s: sigma,
            path,
        };
    }
    if dof == 0 {
        // Nothing to vary: an empty map (all cells unreachable).
        return WorkspaceMap {
            kind: MapKind::JointSlice {
                joints: [String::new(), String::new()],
                fixed: Vec::new(),
            },
            x_label: String::new(),
            y_label: String::new(),
            x_range: [0.0, 1.0],
            y_range: [0.0, 1.0],
            nx: cells,
            ny: cells,
            sigma_min_s: vec![f64::NAN; cells * cells],
            path: Vec::new(),
        };
    }
    joint_slice(study, pc, &prob, &path_q, cells)
}

/// The joint-space slice map (see the module documentation).
fn joint_slice(
    study: &crate::study::Study,
    pc: &PathCertificate,
    prob: &SensitivityProblem,
    path_q: &[Vec<f64>],
    cells: usize,
) -> WorkspaceMap {
    let chain = &study.chain;
    let dof = chain.dof();
    let (imin, _) = pc.argmin_sigma_min_s();
    let q_star = path_q.get(imin).cloned().unwrap_or_else(|| vec![0.0; dof]);
    let limits: Vec<(f64, f64)> = chain
        .joints
        .iter()
        .map(|j| match (j.limits, j.kind) {
            (Some(l), _) => (l.lower, l.upper),
            (None, JointKind::Prismatic) => (f64::NEG_INFINITY, f64::INFINITY),
            (None, _) => (-PI, PI),
        })
        .collect();
    // Sensitivity of σmin(S) to each joint at the argmin, by central differences.
    let delta = 0.05;
    let mut score: Vec<(usize, f64)> = crate::with_task_dim!(prob.task, M => {
        let proj = prob.projector::<M>();
        let mut jac = Jacobian::default();
        let mut q = q_star.clone();
        (0..dof)
            .map(|k| {
                q[k] = q_star[k] + delta;
                let hi = evaluate::<M>(chain, prob, &proj, &q, &mut jac).sigma_min_s;
                q[k] = q_star[k] - delta;
                let lo = evaluate::<M>(chain, prob, &proj, &q, &mut jac).sigma_min_s;
                q[k] = q_star[k];
                (k, (hi - lo).abs())
            })
            .collect()
    });
    // Largest change first; ties (e.g. joints that only rotate S) by chain order.
    score.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    let (ka, kb) = match dof {
        0 | 1 => (0, 0),
        _ => {
            let (x, y) = (score[0].0, score[1].0);
            (x.min(y), x.max(y))
        }
    };
    let range = |k: usize| -> [f64; 2] {
        // ±0.8 rad (±0.2 m for prismatic joints) around the argmin, widened to hold the
        // trajectory, clipped to the joint limits.
        let half = if chain.joints[k].kind == JointKind::Prismatic {
            0.2
        } else {
            0.8
        };
        let (mut lo, mut hi) = (q_star[k] - half, q_star[k] + half);
        for q in path_q {
            lo = lo.min(q[k] - 0.1 * half);
            hi = hi.max(q[k] + 0.1 * half);
        }
        let (l0, l1) = limits[k];
        [lo.max(l0), hi.min(l1)]
    };
    let x_range = range(ka);
    let y_range = if dof > 1 { range(kb) } else { [0.0, 1.0] };
    let base = q_star.clone();
    let config = move |x: f64, y: f64, q: &mut [f64]| -> bool {
        q.copy_from_slice(&base);
        q[ka] = x;
        if dof > 1 {
            q[kb] = y;
        }
        true
    };
    let sigma = fill_grid(chain, prob, x_range, y_range, [cells, cells], &config);
    let unit = |k: usize| {
        if chain.joints[k].kind == JointKind::Prismatic {
            "m"
        } else {
            "rad"
        }
    };
    let name = |k: usize| chain.joints[k].name.clone();
    WorkspaceMap {
        kind: MapKind::JointSlice {
            joints: [name(ka), name(kb)],
            fixed: (0..dof)
                .filter(|&k| k != ka && k != kb)
                .map(|k| (name(k), q_star[k]))
                .collect(),
        },
        x_label: format!("{} ({})", name(ka), unit(ka)),
        y_label: format!("{} ({})", name(kb), unit(kb)),
        x_range,
        y_range,
        nx: cells,
        ny: cells,
        sigma_min_s: sigma,
        path: path_q
            .iter()
            .map(|q| [q[ka], if dof > 1 { q[kb] } else { 0.0 }])
            .collect(),
    }
}
