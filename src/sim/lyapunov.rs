//! The sampled-data certificate: a parameter-dependent Lyapunov function for the sampled contact
//! loop along the commanded path, robust over the walls (stiffness × friction nodes), found by
//! one semidefinite program (clarabel) and re-verified without the solver.
//!
//! **Model.** Near the sliding motion the loop's deviation obeys δz_{k+1} = A(s_k, k_e) δz_k,
//! A the one-period map of [`super::path_map`] at the path instant s_k (frozen-time
//! linearisation, see [`super::monodromy`]). The steady part of each commanded-contact interval
//! ([`super::monodromy::steady_contact_intervals_s`]: where contact is neither made nor lost) is
//! covered by points s_0 < s_1 < … (controller samples); point j owns the *cell* of samples
//! nearer to it than to its neighbours in the same interval, N_j periods long.
//!
//! **Coordinates that move with the configuration.** Each point has its own coordinates
//! δz̃ = T_j δz, T_j = D · diag(C_j, C_j, I): C_j = [J(θ_j); L Nᵀ(θ_j)] maps joint deviations
//! to task coordinates δx = J δθ completed, on a redundant arm, by an orthonormal null-space
//! basis N transported continuously along the path (L the mean ‖J‖ row norm, so that every row
//! is a length); on an arm with more task rows than joints C_j = (JᵀJ)^{1/2}. D is one diagonal
//! balancing (powers of 2) for the whole path, so that the program is well scaled whatever the
//! units of the filter and compensator states.
//!
//! **Conditions** (matrices in point j's coordinates, Ã = T_j A T_j⁻¹, M_j = T_j T_{j+1}⁻¹):
//! - I ⪯ P_j ⪯ κ I (normalisation, κ = `max_condition`);
//! - decrease: γ² P_j − Ãᵀ P_j Ã ⪰ t I for every map of the next finer grid inside point j's
//!   cell (the point itself and the cell's two boundaries, shared with the neighbours) at every
//!   stiffness node;
//! - switching at each forward cell change: μ_j M_jᵀ P_j M_j − P_{j+1} ⪰ t I, i.e.
//!   V_{j+1}(δz) ≤ μ_j V_j(δz) for the same deviation δz;
//! - dwell: γ^{2 N_j} μ_j = `dwell_product` < 1, so V shrinks over every cell.
//!
//! The cells follow the commanded time, which only moves forward, so no reverse switching
//! condition is imposed (imposing P_j ⪯ μ P_{j+1} as well cut UMN's certified H0 by 6.6×), and a
//! P_j is asked to contract the maps of its own cell rather than its neighbouring points' (on UMN
//! a P_j for the maps 16 periods away on either side did not exist even at H0 = 0).
//!
//! For each γ tried (fractions of the way from the grids' largest ρ to 1) the program maximises
//! t (bounded through P_j ⪯ κ I, so t/κ is the relative margin); it certifies when t > 0 and the
//! solution passes the **independent check**: Cholesky factorisations (nalgebra, not the solver)
//! of P_j − allowance·I and of every decrease and switching matrix minus its rounding allowance
//! (64 d ε ‖·‖), and the achieved contraction max ‖Ã‖_{P_j} = λ_max(L⁻¹ÃᵀPÃL⁻ᵀ)^{1/2} < γ.
//!
//! **Gaps.** Between the grid's instants the maps are checked, not bounded: every map of the grid
//! refined once more (midpoints on controller samples, geometric midpoints between stiffness
//! nodes) must satisfy the decrease of the cell that contains it. If a check fails for every γ
//! the certificate is redone one level finer (up to `max_refinements` times). The certificate
//! records the grid and the refinements used. This is a check at midpoints, not a guaranteed
//! bound on ‖A(s, k) − A(s_i, k_i)‖.
//!
//! **Scope.** Local: sliding with contact kept, in the frozen-time linearisation. The region it
//! covers is the level set V ≤ c, c = min f_n² / (g̃ᵀ P_j⁻¹ g̃) over the cells' maps with
//! g̃ = ∂f_n/∂z̃: V never grows across a cell and its switch (dwell < 1), so a deviation that
//! starts inside keeps the linearised normal force positive.

use super::SimSetup;
use super::monodromy::{MonodromyOptions, spectral_radius_of, steady_contact_intervals_s};
use super::path_map::{CellMap, PathAnalysis, PathGrid, Wall};
use crate::kinematics::{Jacobian, jacobian};
use crate::linalg::conic::{
    self, ClarabelSettings, ConicBuilder, ConicProgram, Row, SolveStatus, svec_positions, svec_weight,
};
use crate::model::MAX_JOINTS;
use clarabel::algebra::CscMatrix;
use nalgebra::DMatrix;
use rayon::prelude::*;
use serde::Serialize;
use std::f64::consts::SQRT_2;

/// Options of the sampled-data certificate (every default in [`crate::settings`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LyapunovOptions {
    /// Path points of the coarsest grid (spread over the steady commanded-contact intervals).
    pub path_points: usize,
    /// Stiffness nodes of the coarsest grid when the study gives a range (geometric; both ends).
    pub stiffness_nodes: usize,
    /// Friction nodes of the coarsest grid when the study gives a range (even; both ends).
    pub friction_nodes: usize,
    /// κ: the condition-number bound I ⪯ P_j ⪯ κ I.
    pub max_condition: f64,
    /// The program maximises the decrease margin t only up to this (in units of the
    /// normalisation P_j ⪰ I).
    pub margin_cap: f64,
    /// γ^{2 N_min} μ.
    pub dwell_product: f64,
    /// Grid refinements after a failed midpoint check.
    pub max_refinements: usize,
    /// Bisection on H0 stops when (hi − lo) ≤ tol · hi.
    pub relative_tolerance: f64,
    /// clarabel's duality-gap and feasibility tolerance.
    pub solver_tolerance: f64,
    /// clarabel's iteration limit.
    pub solver_max_iter: u32,
}

impl Default for LyapunovOptions {
    fn default() -> Self {
        use crate::settings as s;
        Self {
            path_points: s::SAMPLED_PATH_POINTS,
            stiffness_nodes: s::SAMPLED_STIFFNESS_NODES,
            friction_nodes: s::SAMPLED_FRICTION_NODES,
            max_condition: s::SAMPLED_MAX_CONDITION,
            margin_cap: s::SAMPLED_MARGIN_CAP,
            dwell_product: s::SAMPLED_DWELL_PRODUCT,
            max_refinements: s::SAMPLED_MAX_REFINEMENTS,
            relative_tolerance: s::SAMPLED_RELATIVE_TOLERANCE,
            solver_tolerance: s::SAMPLED_SOLVER_TOLERANCE,
            solver_max_iter: s::SAMPLED_SOLVER_MAX_ITER,
        }
    }
}

/// Fractions of the way from the grid's largest ρ to 1 at which γ is tried, in order.
const GAMMA_FRACTIONS: [f64; 5] = [0.5, 0.8, 0.25, 0.93, 0.1];
/// Programs (γ values) solved side by side: a fixed batch, so that the programs solved, and
/// every number reported, are the same for any thread count.
const GAMMA_BATCH: usize = 2;

/// One γ's program: its outcome and cost.
struct GammaTry {
    result: Attempt,
    iterations: u32,
    solve_time_s: f64,
}

/// Why an H0 is not certified.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum NotCertified {
    /// A grid cell's linearisation failed (no sliding fixed point, Newton not converging).
    CellFailed {
        /// The cell's instant (s).
        freeze_time_s: f64,
        /// Its stiffness (N/m).
        stiffness_n_per_m: f64,
        /// Its friction coefficient.
        friction_coefficient: f64,
        /// Why.
        reason: String,
    },
    /// A frozen map has ρ ≥ 1: no Lyapunov function exists.
    FrozenUnstable {
        /// The largest ρ.
        max_spectral_radius: f64,
    },
    /// No γ gave a program with t > 0 (the last solver status and t).
    Infeasible {
        /// clarabel's status of the last program.
        status: SolveStatus,
        /// Its t (≤ 0 or not verified).
        margin: f64,
    },
    /// A solution passed the solver but not the independent check.
    VerificationFailed {
        /// What failed.
        what: String,
    },
    /// The midpoint checks failed on every grid tried.
    MidpointCheckFailed {
        /// Refinements made.
        refinements: usize,
        /// Failed checks on the last grid.
        failed: usize,
    },
    /// The coordinates could not be built (task Jacobian singular on the path).
    Coordinates {
        /// Why.
        reason: String,
    },
}

impl NotCertified {
    /// One line for messages.
    pub fn describe(&self) -> String {
        match self {
            Self::CellFailed {
                freeze_time_s,
                stiffness_n_per_m,
                friction_coefficient,
                reason,
            } => format!(
                "the linearisation at t = {freeze_time_s:.4} s, k_e = {stiffness_n_per_m:.0} N/m, μ = {friction_coefficient} failed: {reason}"
            ),
            Self::FrozenUnstable { max_spectral_radius } => {
                format!("the frozen one-period map has spectral radius {max_spectral_radius:.4} ≥ 1")
            }
            Self::Infeasible { status, margin } => {
                format!("no Lyapunov function found (solver: {status:?}, margin {margin:.2e})")
            }
            Self::VerificationFailed { what } => format!("the solver's solution failed the independent check: {what}"),
            Self::MidpointCheckFailed { refinements, failed } => {
                format!("{failed} midpoint checks failed after {refinements} grid refinements")
            }
            Self::Coordinates { reason } => reason.clone(),
        }
    }
}

/// A verified Lyapunov certificate at one H0.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LyapunovSolution {
    /// H0 (m/N).
    pub h0_m_per_n: f64,
    /// Decrease rate γ per period.
    pub gamma: f64,
    /// Its index in the fractions tried (the next H0 of a bisection tries it first).
    #[serde(skip)]
    pub gamma_index: usize,
    /// μ_j of each switch j → j + 1 (path order).
    pub switching_factors: Vec<f64>,
    /// N_j: controller periods of each point's cell.
    pub cell_periods: Vec<usize>,
    /// γ^{2 N_j} μ_j, the same for every switch (< 1).
    pub dwell_product: f64,
    /// The solver's margin t (in units of the normalisation P_j ⪰ I).
    pub feasibility_margin: f64,
    /// Smallest eigenvalue over every checked matrix, relative to its P's largest (> 0).
    pub verified_margin: f64,
    /// max over the points and their maps of ‖Ã‖_{P_j} (< γ).
    pub achieved_contraction: f64,
    /// Largest condition number of the P_j.
    pub max_condition_of_p: f64,
    /// Largest ρ over the grid's frozen maps.
    pub max_spectral_radius: f64,
    /// The grid the program was solved on.
    pub grid: PathGrid,
    /// Refinements made before the midpoint check passed.
    pub refinements: usize,
    /// Midpoint checks made (all passed).
    pub midpoint_checks: usize,
    /// Certified region: V(δz̃) ≤ this keeps the linearised normal force positive at every
    /// integration step of the period, between the samples too.
    pub region_level: f64,
    /// Smallest normal force over the periods from the grid's fixed points (N, every step).
    pub min_normal_force_n: f64,
    /// The solver's status.
    pub solver_status: SolveStatus,
    /// Interior-point iterations (all programs solved for this H0 and grid).
    pub solver_iterations: u32,
    /// Solver time (s, all programs).
    #[serde(skip)]
    pub solve_time_s: f64,
    /// P_j in point j's coordinates (row-major), path order.
    #[serde(skip)]
    pub p: Vec<DMatrix<f64>>,
    /// T_j, map coordinates → point j's, path order.
    #[serde(skip)]
    pub coordinates: Vec<DMatrix<f64>>,
    /// Each point's cell [lo, hi] (s).
    #[serde(skip)]
    pub cells_s: Vec<[f64; 2]>,
}

impl LyapunovSolution {
    /// V(δz) / c for a deviation δz from the sliding state at the sample `t_s` (map
    /// coordinates, see [`super::monodromy`]): V in the coordinates of the point whose cell holds
    /// `t_s` (the nearest cell's point outside them), c = `region_level`. At most 1: inside the
    /// certified region, where the linearised loop keeps the contact.
    pub fn region_ratio(&self, t_s: f64, dz: &[f64]) -> Option<f64> {
        let distance = |c: &[f64; 2]| (c[0] - t_s).max(t_s - c[1]).max(0.0);
        let j = (0..self.cells_s.len())
            .min_by(|&a, &b| distance(&self.cells_s[a]).total_cmp(&distance(&self.cells_s[b])))?;
        let t = &self.coordinates[j];
        if dz.len() != t.ncols() || self.region_level.is_nan() || self.region_level <= 0.0 {
            return None;
        }
        let y = t * nalgebra::DVector::from_column_slice(dz);
        let v = (y.transpose() * &self.p[j] * &y)[(0, 0)];
        Some(v / self.region_level)
    }
}

/// The result at one H0.
pub type Attempt = Result<LyapunovSolution, NotCertified>;

/// The largest sampled-certified H0, by bisection on feasibility.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CertifiedBoundary {
    /// Largest H0 certified (m/N); `None` when H0 = 0 is not.
    pub certified_h0_m_per_n: Option<f64>,
    /// Smallest H0 tried and not certified (m/N).
    pub not_certified_h0_m_per_n: Option<f64>,
    /// The certificate at `certified_h0_m_per_n`.
    pub at_certified: Option<LyapunovSolution>,
    /// Why `not_certified_h0_m_per_n` (or H0 = 0) failed.
    pub reason_not_certified: Option<NotCertified>,
    /// Programs solved (all H0).
    pub evaluations: usize,
}

/// The grids of successive refinements and their analyses, built on demand and shared by every
/// H0 (the fixed points at H0 = 0 do not depend on H0).
pub struct SampledAnalysis<'s, 'a> {
    setup: &'s SimSetup<'a>,
    opts: LyapunovOptions,
    mono: MonodromyOptions,
    /// Level ℓ's grid; level ℓ + 1 is its refinement (levels 0 ..= `max_refinements` + 2).
    grids: Vec<PathGrid>,
    /// The fixed points of level 2, the finest grid the unrefined certificate needs (its
    /// instants and stiffness nodes contain the coarser levels').
    level2: PathAnalysis<'s, 'a>,
    intervals: Vec<[f64; 2]>,
}

impl<'s, 'a> SampledAnalysis<'s, 'a> {
    /// The analysis over the walls `stiffness_nodes_n_per_m` × `friction_nodes` (one node each:
    /// that wall only).
    pub fn new(
        setup: &'s SimSetup<'a>,
        stiffness_nodes_n_per_m: &[f64],
        friction_nodes: &[f64],
        opts: &LyapunovOptions,
        mono: &MonodromyOptions,
    ) -> Result<Self, super::SimError> {
        let grid = PathGrid::along_contact(setup, opts.path_points, stiffness_nodes_n_per_m, friction_nodes)?;
        let intervals = steady_contact_intervals_s(setup);
        let mut grids = vec![grid];
        while grids.len() < opts.max_refinements + 3 {
            let g = refine(
                grids.last().expect("non-empty"),
                setup.options().controller_period_s,
                &intervals,
            );
            grids.push(g);
        }
        let level2 = PathAnalysis::new(setup, grids[2].clone(), mono);
        Ok(Self {
            setup,
            opts: *opts,
            mono: *mono,
            grids,
            level2,
            intervals,
        })
    }

    /// The coarsest grid.
    pub fn grid(&self) -> &PathGrid {
        &self.grids[0]
    }

    /// The maps of grid level `level` ≥ 2 at `h0` (levels above 2 are analysed on demand: only a
    /// failed midpoint check needs them).
    fn cells(&self, level: usize, h0: f64) -> Result<Cells, NotCertified> {
        let grid = &self.grids[level];
        if level == 2 {
            return Cells::new(grid, &self.level2.linearised(h0));
        }
        Cells::new(
            grid,
            &PathAnalysis::new(self.setup, grid.clone(), &self.mono).linearised(h0),
        )
    }

    /// The Lyapunov certificate at `h0_m_per_n`, refining the grid where the midpoint check fails.
    pub fn certify(&self, h0_m_per_n: f64) -> Attempt {
        self.certify_from(h0_m_per_n, 0)
    }

    /// [`Self::certify`] trying the γ of index `first_gamma` first.
    fn certify_from(&self, h0_m_per_n: f64, first_gamma: usize) -> Attempt {
        // Level ℓ's points take their maps from level ℓ + 1 (which contains their instants) and
        // are checked on level ℓ + 2.
        let mut last = None;
        for level in 0..=self.opts.max_refinements {
            let check = self.cells(level + 2, h0_m_per_n)?;
            let fine = check.restrict(&self.grids[level + 1]);
            let lv = Level {
                points: Points::new(&self.grids[level], &fine, &self.intervals, self.setup)?,
                fine: &fine,
                check: &check,
            };
            match lv.solve(&self.opts, h0_m_per_n, first_gamma) {
                Ok(mut sol) => {
                    sol.refinements = level;
                    return Ok(sol);
                }
                Err(NotCertified::MidpointCheckFailed { failed, .. }) => {
                    last = Some(NotCertified::MidpointCheckFailed {
                        refinements: level,
                        failed,
                    })
                }
                Err(e) => return Err(e),
            }
        }
        Err(last.expect("at least one level"))
    }

    /// The largest certified H0 in [0, `upper_m_per_n`] by bisection on [`Self::certify`] (which
    /// assumes feasibility is monotone in H0; the proposed H0 is always tested itself), starting
    /// from `known` (an H0 already certified, with its certificate) or else from H0 = 0.
    pub fn certified_boundary(&self, upper_m_per_n: f64, known: Option<(f64, LyapunovSolution)>) -> CertifiedBoundary {
        let mut evaluations = 0;
        // Feasibility is monotone in H0 only up to the solver's accuracy: a slow mode (ρ near 1)
        // can leave H0 = 0 just short of a verified solution while a larger H0 passes, so a
        // certified H0 already known starts the bracket instead of a failed H0 = 0 ending it.
        let start = match known {
            Some(k) => Ok(k),
            None => {
                evaluations += 1;
                self.certify(0.0).map(|s| (0.0, s))
            }
        };
        let (lo0, mut best) = match start {
            Ok(k) => k,
            Err(e) => {
                return CertifiedBoundary {
                    certified_h0_m_per_n: None,
                    not_certified_h0_m_per_n: Some(0.0),
                    at_certified: None,
                    reason_not_certified: Some(e),
                    evaluations,
                };
            }
        };
        if lo0 >= upper_m_per_n {
            return CertifiedBoundary {
                certified_h0_m_per_n: Some(lo0),
                not_certified_h0_m_per_n: None,
                at_certified: Some(best),
                reason_not_certified: None,
                evaluations,
            };
        }
        let (mut lo, mut hi) = (lo0, upper_m_per_n);
        evaluations += 1;
        let mut reason = match self.certify_from(hi, best.gamma_index) {
            Ok(s) => {
                return CertifiedBoundary {
                    certified_h0_m_per_n: Some(hi),
                    not_certified_h0_m_per_n: None,
                    at_certified: Some(s),
                    reason_not_certified: None,
                    evaluations,
                };
            }
            Err(e) => Some(e),
        };
        while hi - lo > self.opts.relative_tolerance * hi {
            let mid = 0.5 * (lo + hi);
            evaluations += 1;
            match self.certify_from(mid, best.gamma_index) {
                Ok(s) => {
                    lo = mid;
                    best = s;
                }
                Err(e) => {
                    hi = mid;
                    reason = Some(e);
                }
            }
        }
        CertifiedBoundary {
            certified_h0_m_per_n: Some(lo),
            not_certified_h0_m_per_n: Some(hi),
            at_certified: Some(best),
            reason_not_certified: reason,
            evaluations,
        }
    }

    /// The monodromy options the cells use.
    pub fn monodromy_options(&self) -> &MonodromyOptions {
        &self.mono
    }
}

/// `grid` with the midpoint (on a controller sample) between consecutive instants of the same
/// commanded-contact interval, the geometric midpoint between consecutive stiffness nodes and
/// the midpoint between consecutive friction nodes.
fn refine(grid: &PathGrid, period_s: f64, intervals: &[[f64; 2]]) -> PathGrid {
    let interval_of = |t: f64| intervals.iter().position(|[a, b]| t >= a - 1e-9 && t <= b + 1e-9);
    let mut times = Vec::with_capacity(2 * grid.freeze_times_s.len());
    for (i, &t) in grid.freeze_times_s.iter().enumerate() {
        times.push(t);
        if let Some(&u) = grid.freeze_times_s.get(i + 1) {
            let between = (((u - t) / period_s).round() as usize) / 2;
            if interval_of(t) == interval_of(u) && between > 0 {
                times.push(t + between as f64 * period_s);
            }
        }
    }
    let with_midpoints = |nodes: &[f64], mid: fn(f64, f64) -> f64| {
        let mut out = Vec::with_capacity(2 * nodes.len());
        for (i, &k) in nodes.iter().enumerate() {
            out.push(k);
            if let Some(&l) = nodes.get(i + 1) {
                out.push(mid(k, l));
            }
        }
        out
    };
    PathGrid {
        freeze_times_s: times,
        stiffnesses_n_per_m: with_midpoints(&grid.stiffnesses_n_per_m, |k, l| (k * l).sqrt()),
        friction_coefficients: with_midpoints(&grid.friction_coefficients, |m, n| 0.5 * (m + n)),
    }
}

/// One grid level's linearised maps, in joint coordinates.
struct Cells {
    times: Vec<f64>,
    ks: Vec<f64>,
    mus: Vec<f64>,
    /// The walls of each instant ([`walls_of`] `ks` × `mus`).
    walls: Vec<Wall>,
    /// A(s_f, wall_l), index f · W + l.
    a: Vec<DMatrix<f64>>,
    /// f_n at each integration step of the period and ∂f_n/∂z (joint coordinates, steps ×
    /// dim, row-major), same index.
    force: Vec<(Vec<f64>, Vec<f64>)>,
    /// θ_d at each instant.
    q: Vec<[f64; MAX_JOINTS]>,
    /// Spectral radius of each map, same index.
    rho: Vec<f64>,
    max_rho: f64,
}

impl Cells {
    fn new(grid: &PathGrid, cells: &[CellMap]) -> Result<Self, NotCertified> {
        let walls = grid.walls();
        let mut a = Vec::with_capacity(cells.len());
        let mut force = Vec::with_capacity(cells.len());
        let mut rhos = Vec::with_capacity(cells.len());
        for c in cells {
            let failed = |reason: String| NotCertified::CellFailed {
                freeze_time_s: c.freeze_time_s,
                stiffness_n_per_m: c.wall.stiffness_n_per_m,
                friction_coefficient: c.wall.friction_coefficient,
                reason,
            };
            let m = c.map.as_ref().map_err(|r| failed(r.clone()))?;
            let d = m.z.len();
            let (rho, _) = spectral_radius_of(&m.a, d).map_err(|e| failed(e.to_string()))?;
            rhos.push(rho);
            a.push(DMatrix::from_row_slice(d, d, &m.a));
            force.push((m.step_forces_n.clone(), m.step_force_gradients.clone()));
        }
        let q = (0..grid.freeze_times_s.len())
            .map(|f| {
                cells[f * walls.len()]
                    .q_frozen
                    .expect("a cell with a map has a frozen command")
            })
            .collect();
        Ok(Self {
            times: grid.freeze_times_s.clone(),
            ks: grid.stiffnesses_n_per_m.clone(),
            mus: grid.friction_coefficients.clone(),
            walls,
            a,
            force,
            q,
            max_rho: rhos.iter().copied().fold(0.0, f64::max),
            rho: rhos,
        })
    }
}

impl Cells {
    /// The cells of a coarser level of the same refinement chain (its instants and stiffness
    /// nodes are among these).
    fn restrict(&self, grid: &PathGrid) -> Cells {
        let wn = self.walls.len();
        let fs: Vec<usize> = grid
            .freeze_times_s
            .iter()
            .map(|t| {
                self.times
                    .iter()
                    .position(|u| u == t)
                    .expect("refinement keeps instants")
            })
            .collect();
        let walls = grid.walls();
        let ls: Vec<usize> = (walls.iter())
            .map(|w| self.walls.iter().position(|u| u == w).expect("refinement keeps nodes"))
            .collect();
        let idx: Vec<usize> = fs.iter().flat_map(|&f| ls.iter().map(move |&l| f * wn + l)).collect();
        Cells {
            times: grid.freeze_times_s.clone(),
            ks: grid.stiffnesses_n_per_m.clone(),
            mus: grid.friction_coefficients.clone(),
            walls,
            a: idx.iter().map(|&i| self.a[i].clone()).collect(),
            force: idx.iter().map(|&i| self.force[i].clone()).collect(),
            q: fs.iter().map(|&f| self.q[f]).collect(),
            rho: idx.iter().map(|&i| self.rho[i]).collect(),
            max_rho: idx.iter().map(|&i| self.rho[i]).fold(0.0, f64::max),
        }
    }
}

/// The midpoint of two instants of a grid, on a controller sample (as [`refine`] places it).
fn sample_midpoint(t: f64, u: f64, period_s: f64) -> f64 {
    t + ((((u - t) / period_s).round() as usize) / 2) as f64 * period_s
}

/// The Lyapunov points (a coarse grid's instants), their cells and coordinates.
struct Points {
    times: Vec<f64>,
    /// Interval index of each point.
    interval: Vec<usize>,
    /// Cell [lo, hi] of each point (s): to the sample midpoints with its neighbours in the same
    /// interval, else to the interval's ends.
    cells: Vec<[f64; 2]>,
    /// Controller periods of each cell.
    cell_periods: Vec<usize>,
    /// T_j (d × d), joint coordinates → point j's, and its inverse.
    t: Vec<DMatrix<f64>>,
    t_inv: Vec<DMatrix<f64>>,
}

impl Points {
    /// The points of `coarse`, coordinates from `fine` (whose instants include the coarse ones).
    fn new(coarse: &PathGrid, fine: &Cells, intervals: &[[f64; 2]], setup: &SimSetup) -> Result<Self, NotCertified> {
        let period = setup.options().controller_period_s;
        let times = coarse.freeze_times_s.clone();
        let m = times.len();
        let interval: Vec<usize> = times
            .iter()
            .map(|&t| {
                intervals
                    .iter()
                    .position(|[lo, hi]| t >= lo - 1e-9 && t <= hi + 1e-9)
                    .unwrap_or(0)
            })
            .collect();
        let same = |i: usize, j: usize| interval[i] == interval[j];
        let cells: Vec<[f64; 2]> = (0..m)
            .map(|j| {
                let [a, b] = intervals.get(interval[j]).copied().unwrap_or([times[j], times[j]]);
                let lo = if j > 0 && same(j - 1, j) {
                    sample_midpoint(times[j - 1], times[j], period)
                } else {
                    a
                };
                let hi = if j + 1 < m && same(j, j + 1) {
                    sample_midpoint(times[j], times[j + 1], period)
                } else {
                    b
                };
                [lo, hi]
            })
            .collect();
        let cell_periods = cells
            .iter()
            .map(|[lo, hi]| ((hi - lo) / period).round() as usize)
            .collect();
        let qs: Vec<[f64; MAX_JOINTS]> = times
            .iter()
            .map(|t| {
                let f = fine
                    .times
                    .iter()
                    .position(|u| (u - t).abs() < 1e-9)
                    .expect("refinement keeps the points");
                fine.q[f]
            })
            .collect();
        let joint = configuration_coordinates(setup, &qs).map_err(|reason| NotCertified::Coordinates { reason })?;
        let d = fine.a[0].nrows();
        let n = setup.chain().dof();
        let blocks: Vec<DMatrix<f64>> = joint
            .iter()
            .map(|c| {
                let mut b = DMatrix::identity(d, d);
                b.view_mut((0, 0), (n, n)).copy_from(c);
                b.view_mut((n, n), (n, n)).copy_from(c);
                b
            })
            .collect();
        let singular = || NotCertified::Coordinates {
            reason: "the configuration coordinates are singular".into(),
        };
        let mid = m / 2;
        let fmid = fine
            .times
            .iter()
            .position(|u| (u - times[mid]).abs() < 1e-9)
            .expect("kept");
        let bm_inv = blocks[mid].clone().try_inverse().ok_or_else(singular)?;
        let scale = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(balance(
            &(&blocks[mid] * &fine.a[fmid * fine.walls.len()] * bm_inv),
        )));
        let t: Vec<DMatrix<f64>> = blocks.into_iter().map(|b| &scale * b).collect();
        let t_inv = t
            .iter()
            .map(|x| x.clone().try_inverse().ok_or_else(singular))
            .collect::<Result<_, _>>()?;
        Ok(Self {
            times,
            interval,
            cells,
            cell_periods,
            t,
            t_inv,
        })
    }

    fn len(&self) -> usize {
        self.times.len()
    }

    /// The points whose (closed) cells contain instant `tf`: one, or two at a cell boundary.
    fn owners(&self, tf: f64) -> impl Iterator<Item = usize> + '_ {
        (0..self.len()).filter(move |&j| tf >= self.cells[j][0] - 1e-9 && tf <= self.cells[j][1] + 1e-9)
    }

    /// A map in point j's coordinates.
    fn in_coordinates_of(&self, j: usize, a: &DMatrix<f64>) -> DMatrix<f64> {
        &self.t[j] * a * &self.t_inv[j]
    }

    /// M_j = T_j T_{j+1}⁻¹.
    fn transition(&self, j: usize) -> DMatrix<f64> {
        &self.t[j] * &self.t_inv[j + 1]
    }

    /// Each switch j → j + 1 with its factor μ_j = `dwell_product` / γ^{2 N_j}.
    fn switches(&self, gamma: f64, dwell_product: f64) -> Vec<(usize, f64)> {
        (0..self.len().saturating_sub(1))
            .filter(|&j| self.interval[j] == self.interval[j + 1])
            .map(|j| (j, dwell_product / gamma.powi(2 * self.cell_periods[j] as i32)))
            .collect()
    }

    /// Every (point, map) pair of `cells` a point's P must contract, in that point's
    /// coordinates: each cell instant with each of its owners, at every wall.
    fn owned_maps(&self, cells: &Cells, skip: Option<&Cells>) -> Vec<(usize, DMatrix<f64>)> {
        let wn = cells.walls.len();
        let mut out = Vec::new();
        for (f, &tf) in cells.times.iter().enumerate() {
            for (l, w) in cells.walls.iter().enumerate() {
                let known = skip.is_some_and(|s| s.times.iter().any(|u| (u - tf).abs() < 1e-9) && s.walls.contains(w));
                if known {
                    continue;
                }
                for j in self.owners(tf) {
                    out.push((j, self.in_coordinates_of(j, &cells.a[f * wn + l])));
                }
            }
        }
        out
    }
}

/// One attempt at a grid level: the points of `coarse`, the decrease imposed for every map of
/// `fine` in a point's cell, checked on every other map of `check`.
struct Level<'c> {
    points: Points,
    fine: &'c Cells,
    check: &'c Cells,
}

impl Level<'_> {
    /// Tries each γ of [`GAMMA_FRACTIONS`], `first` (an index into it) first and then the rest in
    /// order, [`GAMMA_BATCH`] programs at a time in parallel: the first solution in that order
    /// that passes the independent check and the midpoint check. Whether some γ passes does not
    /// depend on the order; the order only saves programs where a neighbouring H0 passed.
    fn solve(&self, opts: &LyapunovOptions, h0: f64, first: usize) -> Attempt {
        let max_rho = self.fine.max_rho.max(self.check.max_rho);
        if max_rho >= 1.0 {
            return Err(NotCertified::FrozenUnstable {
                max_spectral_radius: max_rho,
            });
        }
        let constraints = self.points.owned_maps(self.fine, None);
        let checks = self.points.owned_maps(self.check, Some(self.fine));
        let order: Vec<usize> = std::iter::once(first)
            .chain((0..GAMMA_FRACTIONS.len()).filter(|&i| i != first))
            .collect();
        let mut last = NotCertified::Infeasible {
            status: SolveStatus::Unsolved,
            margin: 0.0,
        };
        let (mut iterations, mut time) = (0, 0.0);
        for batch in order.chunks(GAMMA_BATCH) {
            let tries: Vec<GammaTry> = batch
                .par_iter()
                .map(|&i| self.try_gamma(opts, h0, max_rho, i, &constraints, &checks))
                .collect();
            for t in tries {
                iterations += t.iterations;
                time += t.solve_time_s;
                match t.result {
                    Ok(mut sol) => {
                        sol.solver_iterations = iterations;
                        sol.solve_time_s = time;
                        return Ok(sol);
                    }
                    Err(e) => last = e,
                }
            }
        }
        Err(last)
    }

    /// One program at γ = ρ_max + (1 − ρ_max) · `GAMMA_FRACTIONS[index]`, with its cost.
    fn try_gamma(
        &self,
        opts: &LyapunovOptions,
        h0: f64,
        max_rho: f64,
        index: usize,
        constraints: &[(usize, DMatrix<f64>)],
        checks: &[(usize, DMatrix<f64>)],
    ) -> GammaTry {
        let gamma = max_rho + (1.0 - max_rho) * GAMMA_FRACTIONS[index];
        let switches = self.points.switches(gamma, opts.dwell_product);
        let prog = self.program(constraints, gamma, &switches, opts);
        let raw = match prog.solve(opts) {
            Ok(raw) => raw,
            Err(_) => {
                return GammaTry {
                    result: Err(NotCertified::Infeasible {
                        status: SolveStatus::NumericalError,
                        margin: f64::NAN,
                    }),
                    iterations: 0,
                    solve_time_s: 0.0,
                };
            }
        };
        // A certificate when the margin is positive and the solution passes the independent
        // check and the midpoint check.
        let judge = || -> Attempt {
            let margin = raw.x.last().copied().unwrap_or(f64::NAN) / opts.max_condition;
            if !raw.status.is_solved() || margin.is_nan() || margin <= 0.0 {
                return Err(NotCertified::Infeasible {
                    status: raw.status,
                    margin,
                });
            }
            let p = prog.matrices(&raw.x);
            let (verified_margin, achieved) = self
                .verify(&p, constraints, gamma, &switches)
                .map_err(|what| NotCertified::VerificationFailed { what })?;
            let failed = checks
                .iter()
                .filter(|(j, a)| !p_norm(&p[*j], a).is_some_and(|c| c < gamma))
                .count();
            if failed > 0 {
                return Err(NotCertified::MidpointCheckFailed { refinements: 0, failed });
            }
            Ok(LyapunovSolution {
                h0_m_per_n: h0,
                gamma,
                gamma_index: index,
                switching_factors: switches.iter().map(|s| s.1).collect(),
                cell_periods: self.points.cell_periods.clone(),
                dwell_product: opts.dwell_product,
                feasibility_margin: margin,
                verified_margin,
                achieved_contraction: achieved,
                max_condition_of_p: p.iter().map(condition).fold(0.0, f64::max),
                max_spectral_radius: max_rho,
                grid: PathGrid {
                    freeze_times_s: self.points.times.clone(),
                    stiffnesses_n_per_m: self.fine.ks.clone(),
                    friction_coefficients: self.fine.mus.clone(),
                },
                refinements: 0,
                midpoint_checks: checks.len(),
                region_level: self.region_level(&p),
                min_normal_force_n: self
                    .fine
                    .force
                    .iter()
                    .flat_map(|f| f.0.iter().copied())
                    .fold(f64::INFINITY, f64::min),
                solver_status: raw.status,
                solver_iterations: 0,
                solve_time_s: 0.0,
                p,
                coordinates: self.points.t.clone(),
                cells_s: self.points.cells.clone(),
            })
        };
        GammaTry {
            result: judge(),
            iterations: raw.iterations,
            solve_time_s: raw.solve_time_s,
        }
    }

    /// The semidefinite program for fixed γ and μ: maximise t.
    fn program(
        &self,
        constraints: &[(usize, DMatrix<f64>)],
        gamma: f64,
        switches: &[(usize, f64)],
        opts: &LyapunovOptions,
    ) -> Program {
        let d = self.points.t[0].nrows();
        let pos = svec_positions(d);
        let nv = pos.len();
        let m = self.points.len();
        let t_var = m * nv;
        let var = |j: usize| j * nv;
        let mut bld = ConicBuilder::default();
        for j in 0..m {
            // I ⪯ P_j ⪯ κ I.
            bld.lmi(d, &affine(&pos, &[(var(j), None, 1.0)], -1.0, None), false);
            bld.lmi(
                d,
                &affine(&pos, &[(var(j), None, -1.0)], opts.max_condition, None),
                false,
            );
        }
        for (j, at) in constraints {
            let rows = affine(
                &pos,
                &[(var(*j), None, gamma * gamma), (var(*j), Some(at), -1.0)],
                0.0,
                Some(t_var),
            );
            bld.lmi(d, &rows, false);
        }
        for &(j, mu) in switches {
            let mj = self.points.transition(j);
            let rows = affine(
                &pos,
                &[(var(j), Some(&mj), mu), (var(j + 1), None, -1.0)],
                0.0,
                Some(t_var),
            );
            bld.lmi(d, &rows, false);
        }
        // t ≤ cap: any verified positive margin certifies; the largest one is not needed, and
        // maximising without a cap drives P_j to the condition bound in many slow iterations.
        bld.nonnegative(&[Row {
            terms: vec![(t_var, -1.0)],
            constant: opts.margin_cap,
        }]);
        let n_vars = t_var + 1;
        let mut q = vec![0.0; n_vars];
        q[t_var] = -1.0;
        let (a, b, cones) = bld.finish(n_vars);
        Program {
            p: CscMatrix::zeros((n_vars, n_vars)),
            q,
            a,
            b,
            cones,
            d,
            points: m,
        }
    }

    /// The independent check: (smallest relative eigenvalue margin, achieved contraction).
    fn verify(
        &self,
        p: &[DMatrix<f64>],
        constraints: &[(usize, DMatrix<f64>)],
        gamma: f64,
        switches: &[(usize, f64)],
    ) -> Result<(f64, f64), String> {
        let mut margin = f64::INFINITY;
        let mut check = |what: &dyn Fn() -> String, m: &DMatrix<f64>, scale: f64| -> Result<(), String> {
            margin = margin.min(min_eigen_margin(m, scale).ok_or_else(what)?);
            Ok(())
        };
        for (j, pj) in p.iter().enumerate() {
            check(&|| format!("P_{j} is not positive definite"), pj, pj.norm())?;
        }
        let mut achieved: f64 = 0.0;
        for (j, at) in constraints {
            let pj = &p[*j];
            let q = pj * (gamma * gamma) - at.transpose() * pj * at;
            let scale = pj.norm() * (gamma * gamma + at.norm_squared());
            check(
                &|| format!("decrease at point {j} (t = {:.4} s)", self.points.times[*j]),
                &q,
                scale,
            )?;
            achieved = achieved.max(p_norm(pj, at).ok_or_else(|| format!("P_{j} is not factorable"))?);
        }
        for &(j, mu) in switches {
            let mj = self.points.transition(j);
            let pm = mj.transpose() * &p[j] * &mj;
            let scale = p[j + 1].norm() + pm.norm() * mu;
            check(&|| format!("switching {j} → {}", j + 1), &(&pm * mu - &p[j + 1]), scale)?;
        }
        if achieved.is_nan() || achieved >= gamma {
            return Err(format!("achieved contraction {achieved} ≥ γ = {gamma}"));
        }
        Ok((margin, achieved))
    }

    /// c = min over cells and the integration steps of their periods of f_n² / (g̃ᵀ P_j⁻¹ g̃),
    /// g̃ = T_j⁻ᵀ ∂f_n/∂z: inside V ≤ c the linearised force stays positive between the samples
    /// too.
    fn region_level(&self, p: &[DMatrix<f64>]) -> f64 {
        let wn = self.fine.walls.len();
        let Some(pinv) = p.iter().map(|pj| pj.clone().try_inverse()).collect::<Option<Vec<_>>>() else {
            return 0.0;
        };
        let mut c = f64::INFINITY;
        for (f, &tf) in self.fine.times.iter().enumerate() {
            for j in self.points.owners(tf) {
                let tinv_t = self.points.t_inv[j].transpose();
                for l in 0..wn {
                    let (forces, grads) = &self.fine.force[f * wn + l];
                    let d = grads.len() / forces.len();
                    for (fnv, g) in forces.iter().zip(grads.chunks_exact(d)) {
                        let gt = &tinv_t * nalgebra::DVector::from_column_slice(g);
                        let den = (gt.transpose() * &pinv[j] * &gt)[(0, 0)];
                        if den > 0.0 {
                            c = c.min(fnv * fnv / den);
                        }
                    }
                }
            }
        }
        c
    }
}

/// The program and the map from its variables to the P_j.
struct Program {
    p: CscMatrix<f64>,
    q: Vec<f64>,
    a: CscMatrix<f64>,
    b: Vec<f64>,
    cones: Vec<clarabel::solver::SupportedConeT<f64>>,
    d: usize,
    points: usize,
}

impl Program {
    fn solve(&self, opts: &LyapunovOptions) -> Result<conic::RawSolve, String> {
        conic::solve(
            &ConicProgram {
                p: &self.p,
                q: &self.q,
                a: &self.a,
                b: &self.b,
                cones: &self.cones,
            },
            &ClarabelSettings {
                max_iter: opts.solver_max_iter,
                time_limit_s: f64::INFINITY,
                tolerance: opts.solver_tolerance,
                max_step_fraction: 0.99,
                verbose: false,
            },
        )
    }

    fn matrices(&self, x: &[f64]) -> Vec<DMatrix<f64>> {
        let pos = svec_positions(self.d);
        let nv = pos.len();
        (0..self.points)
            .map(|j| {
                let mut m = DMatrix::zeros(self.d, self.d);
                for (v, &(r, c)) in pos.iter().enumerate() {
                    let val = x[j * nv + v] / svec_weight(r, c);
                    m[(r, c)] = val;
                    m[(c, r)] = val;
                }
                m
            })
            .collect()
    }
}

/// svec rows of Σ_terms coef · (Xᵀ P X or P) + constant · I − t I (when `t_var`), P given by its
/// svec variables starting at the term's base index.
fn affine(
    pos: &[(usize, usize)],
    terms: &[(usize, Option<&DMatrix<f64>>, f64)],
    constant: f64,
    t_var: Option<usize>,
) -> Vec<Row> {
    pos.iter()
        .map(|&(r, s)| {
            let w = svec_weight(r, s);
            let mut row = Row {
                terms: Vec::new(),
                constant: if r == s { constant } else { 0.0 },
            };
            for &(base, x, coef) in terms {
                match x {
                    None => row.terms.push((base + pos_index(r, s), coef)),
                    Some(x) => {
                        // (Xᵀ P X)_{rs} = Σ_{a,b} X_ar P_ab X_bs; P_ab = x_v / w_ab.
                        for (v, &(a, b)) in pos.iter().enumerate() {
                            let c = if a == b {
                                x[(a, r)] * x[(a, s)]
                            } else {
                                (x[(a, r)] * x[(b, s)] + x[(b, r)] * x[(a, s)]) / SQRT_2
                            };
                            if c != 0.0 {
                                row.terms.push((base + v, w * coef * c));
                            }
                        }
                    }
                }
            }
            if let (Some(tv), true) = (t_var, r == s) {
                row.terms.push((tv, -1.0));
            }
            row
        })
        .collect()
}

/// Index of (r, s), r ≤ s, in the svec order.
fn pos_index(r: usize, s: usize) -> usize {
    s * (s + 1) / 2 + r
}

/// λ_min(m)/scale after a Cholesky of m − allowance·I succeeds, the allowance covering the
/// rounding of forming m (64 d ε · scale); `None` when it does not.
fn min_eigen_margin(m: &DMatrix<f64>, scale: f64) -> Option<f64> {
    let d = m.nrows();
    let allowance = 64.0 * d as f64 * f64::EPSILON * scale;
    let sym = (m + m.transpose()) * 0.5;
    let shifted = &sym - DMatrix::identity(d, d) * allowance;
    shifted.cholesky()?;
    let ev = sym.symmetric_eigenvalues();
    Some(ev.min() / scale)
}

/// ‖X‖_P = λ_max(L⁻¹ XᵀPX L⁻ᵀ)^{1/2}, P = L Lᵀ.
fn p_norm(p: &DMatrix<f64>, x: &DMatrix<f64>) -> Option<f64> {
    let l = p.clone().cholesky()?.l();
    let linv = l.try_inverse()?;
    let m = &linv * x.transpose() * p * x * linv.transpose();
    let m = (&m + m.transpose()) * 0.5;
    Some(m.symmetric_eigenvalues().max().max(0.0).sqrt())
}

fn condition(p: &DMatrix<f64>) -> f64 {
    let ev = p.symmetric_eigenvalues();
    ev.max() / ev.min()
}

/// C_j at each frozen configuration: [J; L Nᵀ] with N transported along the path when the task has
/// fewer rows than joints, (JᵀJ)^{1/2} when more, J when square.
fn configuration_coordinates(setup: &SimSetup, qs: &[[f64; MAX_JOINTS]]) -> Result<Vec<DMatrix<f64>>, String> {
    let n = setup.chain().dof();
    let task = setup.task();
    let m = task.dim();
    let mut jac = Jacobian::default();
    let mut prev_null: Option<DMatrix<f64>> = None;
    let mut out = Vec::with_capacity(qs.len());
    for q in qs {
        jacobian(setup.chain(), &q[..n], &mut jac);
        let mut jm = DMatrix::zeros(m, n);
        for i in 0..n {
            let c = match m {
                2 => task.column::<2>(&jac.lin[i], &jac.ang[i]).as_slice().to_vec(),
                3 => task.column::<3>(&jac.lin[i], &jac.ang[i]).as_slice().to_vec(),
                _ => task.column::<6>(&jac.lin[i], &jac.ang[i]).as_slice().to_vec(),
            };
            for r in 0..m {
                jm[(r, i)] = c[r];
            }
        }
        let c = if m == n {
            jm
        } else if m > n {
            let jtj = jm.transpose() * &jm;
            let e = jtj.symmetric_eigen();
            if e.eigenvalues.min() <= 0.0 {
                return Err("the task Jacobian loses rank on the path".into());
            }
            let s = e.eigenvalues.map(f64::sqrt);
            &e.eigenvectors * DMatrix::from_diagonal(&s) * e.eigenvectors.transpose()
        } else {
            let nb = null_basis(&jm, prev_null.as_ref()).ok_or("the task Jacobian loses rank on the path")?;
            let l = (jm.norm_squared() / m as f64).sqrt();
            let mut c = DMatrix::zeros(n, n);
            c.view_mut((0, 0), (m, n)).copy_from(&jm);
            c.view_mut((m, 0), (n - m, n)).copy_from(&(nb.transpose() * l));
            prev_null = Some(nb);
            c
        };
        if c.clone().try_inverse().is_none() {
            return Err("the task Jacobian loses rank on the path".into());
        }
        out.push(c);
    }
    Ok(out)
}

/// An orthonormal basis of null(J) (n × (n − m)): the previous point's basis projected and
/// orthonormalised (continuity along the path), or from the SVD at the first point.
fn null_basis(j: &DMatrix<f64>, prev: Option<&DMatrix<f64>>) -> Option<DMatrix<f64>> {
    let (m, n) = j.shape();
    let svd = j.clone().svd(false, true);
    let vt = svd.v_t?;
    let smax = svd.singular_values.max();
    if svd.singular_values.min() <= 1e-12 * smax {
        return None;
    }
    // Rows m.. of Vᵀ (full SVD) are not returned by a thin SVD: complete via the projector.
    let proj = DMatrix::identity(n, n) - vt.transpose() * &vt;
    let start = match prev {
        Some(p) => &proj * p,
        None => {
            // Columns of the projector with the largest norms span the null space.
            let e = proj.clone().symmetric_eigen();
            let mut idx: Vec<usize> = (0..n).collect();
            idx.sort_by(|&a, &b| e.eigenvalues[b].total_cmp(&e.eigenvalues[a]));
            DMatrix::from_fn(n, n - m, |r, c| e.eigenvectors[(r, idx[c])])
        }
    };
    let qr = start.qr();
    let mut q = qr.q();
    // Keep orientation: the QR's sign convention may flip columns.
    let r = qr.r();
    for c in 0..q.ncols() {
        if r[(c, c)] < 0.0 {
            q.column_mut(c).neg_mut();
        }
    }
    Some(q)
}

/// Osborne balancing with powers of 2: D with D C D⁻¹ of balanced off-diagonal row and column
/// norms. A state that only drives (zero off-diagonal row) or is only driven (zero column), as
/// the filter states of a cascade are, gets its nonzero side scaled to norm ≈ 1 instead.
fn balance(c: &DMatrix<f64>) -> Vec<f64> {
    let d = c.nrows();
    let mut m = c.clone();
    let mut s = vec![1.0; d];
    let pow2 = |x: f64| 2f64.powi(x.log2().round() as i32);
    for _ in 0..50 {
        let mut changed = false;
        for i in 0..d {
            let col: f64 = (0..d).filter(|&k| k != i).map(|k| m[(k, i)].abs()).sum();
            let row: f64 = (0..d).filter(|&k| k != i).map(|k| m[(i, k)].abs()).sum();
            // D_ii = g scales row i by g and column i by 1/g.
            let g = match (col > 0.0, row > 0.0) {
                (true, true) => pow2((col / row).sqrt()),
                (true, false) => pow2(col),
                (false, true) => pow2(1.0 / row),
                (false, false) => 1.0,
            };
            if g != 1.0 && !((0.5..=2.0).contains(&g) && col > 0.0 && row > 0.0) {
                changed = true;
                s[i] *= g;
                for k in 0..d {
                    m[(i, k)] *= g;
                    m[(k, i)] /= g;
                }
            }
        }
        if !changed {
            break;
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::monodromy::tests::{with_umn_setup, with_umn_wall};
    use crate::sim::path_map::walls_of;

    /// Cells at instants 0, 1, 2, … (one stiffness) and Lyapunov points at the even ones, in
    /// identity coordinates, cells of 10 periods.
    fn synthetic(a: Vec<DMatrix<f64>>) -> (Points, Cells) {
        let m = a.len();
        let d = a[0].nrows();
        let rho: Vec<f64> = a
            .iter()
            .map(|x| spectral_radius_of(x.transpose().as_slice(), d).unwrap().0)
            .collect();
        let cells = Cells {
            times: (0..m).map(|f| f as f64).collect(),
            ks: vec![1.0],
            mus: vec![0.0],
            walls: walls_of(&[1.0], &[0.0]),
            force: vec![(vec![1.0], vec![1.0; d]); m],
            q: vec![[0.0; MAX_JOINTS]; m],
            a,
            max_rho: rho.iter().copied().fold(0.0, f64::max),
            rho,
        };
        let times: Vec<f64> = (0..m).step_by(2).map(|f| f as f64).collect();
        let p = times.len();
        let points = Points {
            cells: times
                .iter()
                .map(|&t| [(t - 1.0).max(0.0), (t + 1.0).min((m - 1) as f64)])
                .collect(),
            times,
            interval: vec![0; p],
            cell_periods: vec![10; p],
            t: vec![DMatrix::identity(d, d); p],
            t_inv: vec![DMatrix::identity(d, d); p],
        };
        (points, cells)
    }

    /// A slowly rotating, strongly non-normal contraction: the program finds P_j and the
    /// independent check accepts them; the same maps scaled past ρ = 1 are refused.
    #[test]
    fn synthetic_rotation() {
        let rot = |th: f64, r: f64| {
            DMatrix::from_row_slice(
                2,
                2,
                &[r * th.cos(), -r * th.sin() * 5.0, r * th.sin() / 5.0, r * th.cos()],
            )
        };
        let maps: Vec<DMatrix<f64>> = (0..5).map(|f| rot(0.3 + 0.02 * f as f64, 0.9)).collect();
        let (points, cells) = synthetic(maps.clone());
        let lv = Level {
            points,
            fine: &cells,
            check: &cells,
        };
        let s = lv.solve(&LyapunovOptions::default(), 0.0, 0).unwrap();
        assert!(s.achieved_contraction < s.gamma && s.gamma < 1.0);
        assert!(
            s.switching_factors
                .iter()
                .zip(&s.cell_periods)
                .all(|(mu, &n)| s.gamma.powi(2 * n as i32) * mu < 1.0)
        );
        for (j, p) in s.p.iter().enumerate() {
            for f in (2 * j).saturating_sub(1)..=(2 * j + 1).min(4) {
                assert!(p_norm(p, &maps[f]).unwrap() < s.gamma, "point {j}, map {f}");
            }
        }
        let (points, cells) = synthetic(maps.iter().map(|a| a * 1.2).collect());
        let lv = Level {
            points,
            fine: &cells,
            check: &cells,
        };
        assert!(matches!(
            lv.solve(&LyapunovOptions::default(), 0.0, 0),
            Err(NotCertified::FrozenUnstable { .. })
        ));
    }

    /// The region's level c = min f_n² / (gᵀ P_j⁻¹ g) against Cauchy–Schwarz: a deviation δz
    /// that changes the linearised force by δf = g·δz has V(δz)/c ≥ (δf / f_n)², with equality
    /// along P_j⁻¹ g at the point attaining the minimum; and the ratio scales as |δz|².
    #[test]
    fn region_ratio_is_the_force_bound() {
        let maps: Vec<DMatrix<f64>> = (0..5)
            .map(|f| DMatrix::from_row_slice(2, 2, &[0.8, 0.3 + 0.05 * f as f64, -0.2, 0.7]))
            .collect();
        let (points, cells) = synthetic(maps);
        let lv = Level {
            points,
            fine: &cells,
            check: &cells,
        };
        let s = lv.solve(&LyapunovOptions::default(), 0.0, 0).unwrap();
        let g = nalgebra::DVector::from_element(2, 1.0);
        let mut tightest = f64::INFINITY;
        for (j, p) in s.p.iter().enumerate() {
            let dz = p.clone().try_inverse().unwrap() * &g;
            let df = g.dot(&dz);
            let r = s.region_ratio(s.grid.freeze_times_s[j], dz.as_slice()).unwrap();
            assert!(r >= df * df * (1.0 - 1e-9), "point {j}: {r} < {}", df * df);
            tightest = tightest.min(r / (df * df));
            let r2 = s
                .region_ratio(s.grid.freeze_times_s[j], (&dz * 2.0).as_slice())
                .unwrap();
            assert!((r2 - 4.0 * r).abs() <= 1e-9 * r2);
        }
        assert!(
            (tightest - 1.0).abs() < 1e-9,
            "equality at the minimising point: {tightest}"
        );
    }

    /// The level bounds the force at every integration step, not only at the sample: the P_j do
    /// not depend on the forces, so a step inside the period whose force is 0.3 of the sample's
    /// with the same gradient divides c by 0.3⁻² exactly; a step with a larger force changes
    /// nothing.
    #[test]
    fn region_level_bounds_the_force_between_samples() {
        let maps: Vec<DMatrix<f64>> = (0..5)
            .map(|f| DMatrix::from_row_slice(2, 2, &[0.8, 0.3 + 0.05 * f as f64, -0.2, 0.7]))
            .collect();
        let level_with = |forces: Vec<f64>| {
            let (points, mut cells) = synthetic(maps.clone());
            let g: Vec<f64> = forces.iter().flat_map(|_| [1.0, 1.0]).collect();
            for f in &mut cells.force {
                *f = (forces.clone(), g.clone());
            }
            let lv = Level {
                points,
                fine: &cells,
                check: &cells,
            };
            lv.solve(&LyapunovOptions::default(), 0.0, 0).unwrap().region_level
        };
        let sample_only = level_with(vec![1.0]);
        let dip = level_with(vec![1.0, 0.6, 0.3, 0.8]);
        let above = level_with(vec![1.0, 2.0]);
        assert!(sample_only > 0.0 && sample_only.is_finite());
        assert!((dip / sample_only - 0.09).abs() < 1e-12, "{dip} / {sample_only}");
        assert_eq!(above, sample_only);
    }

    /// UMN at H0 = 0: certified (γ < 1, every P_j verified, contraction below γ); at
    /// H0 = 0.0015, where the frozen map is unstable, refused for that reason.
    #[test]
    fn umn_is_certified_at_zero_and_refused_where_frozen_unstable() {
        with_umn_setup(|setup| {
            let (k, mu) = (
                setup.environment().stiffness_n_per_m,
                setup.environment().friction_coefficient,
            );
            let an = SampledAnalysis::new(
                setup,
                &[k],
                &[mu],
                &LyapunovOptions::default(),
                &MonodromyOptions::default(),
            )
            .unwrap();
            let s = an.certify(0.0).unwrap();
            assert!(s.gamma < 1.0 && s.achieved_contraction < s.gamma && s.verified_margin > 0.0);
            assert_eq!(s.p.len(), s.grid.freeze_times_s.len());
            assert!(
                s.switching_factors
                    .iter()
                    .zip(&s.cell_periods)
                    .all(|(mu, &n)| s.gamma.powi(2 * n as i32) * mu < 1.0)
            );
            assert!(matches!(an.certify(0.0015), Err(NotCertified::FrozenUnstable { .. })));
        });
    }

    /// Over a friction range the certificate's P_j contract the maps of a μ on none of its
    /// grids (0.395 between the nodes 0.38 and 0.42 and the midpoints 0.39, 0.40, 0.41),
    /// computed on a set-up built with that wall, at every point's instant: V decreases there
    /// too (‖Ã‖_{P_j} < 1). At the grid's own walls the contraction stays below γ.
    #[test]
    fn a_friction_range_certificate_contracts_an_off_grid_friction() {
        with_umn_setup(|setup| {
            let k = setup.environment().stiffness_n_per_m;
            let mono = MonodromyOptions::default();
            let an = SampledAnalysis::new(setup, &[k], &[0.38, 0.42], &LyapunovOptions::default(), &mono).unwrap();
            assert_eq!(an.grid().friction_coefficients, vec![0.38, 0.42]);
            let h0 = 4e-5;
            let s = an.certify(h0).unwrap();
            assert!(s.grid.friction_coefficients.len() >= 3, "{:?}", s.grid);
            assert!(s.achieved_contraction < s.gamma);
            with_umn_wall(k, 0.395, |other| {
                let grid = PathGrid {
                    freeze_times_s: s.grid.freeze_times_s.clone(),
                    stiffnesses_n_per_m: vec![k],
                    friction_coefficients: vec![0.395],
                };
                let maps = PathAnalysis::new(other, grid, &mono).linearised(h0);
                assert_eq!(maps.len(), s.p.len());
                for (j, c) in maps.iter().enumerate() {
                    let m = c.map.as_ref().unwrap();
                    let d = m.z.len();
                    let a = DMatrix::from_row_slice(d, d, &m.a);
                    let at = &s.coordinates[j] * a * s.coordinates[j].clone().try_inverse().unwrap();
                    let norm = p_norm(&s.p[j], &at).unwrap();
                    assert!(norm < 1.0, "point {j}: ‖Ã‖_P = {norm}");
                }
            });
        });
    }
}
