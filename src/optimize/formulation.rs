//! The conic program, built as a pure function of the sample Jacobian columns and the request
//! (no solving here: everything is testable by evaluating b − A·x).
//!
//! The rows and cones are those of [`crate::linalg::conic`] (clarabel's form, svec layout).
//!
//! Scaling: variables are compliances in units of w_ref (the geometric mean of the bound
//! midpoints √(w_lo·w_hi) over the free joints), matrix rows are in units of σ_ref = w_ref ×
//! (mean eigenvalue of J Jᵀ over samples), so that every coefficient is of order one whatever
//! the robot's size and gains. [`Layout`] maps the solver's x back to physical values.

use super::{OptimizeError, Structure};
use crate::kinematics::{Jacobian, TaskSpace, jacobian};
use crate::linalg::conic::{ConicBuilder, ConicProgram, Row, svec_positions, svec_weight};
use crate::model::{Chain, MAX_JOINTS};
use clarabel::algebra::CscMatrix;
use clarabel::solver::SupportedConeT;
use nalgebra::DMatrix;

/// Task Jacobian columns j_{k,i} (m/rad, task coordinates) at every trajectory sample k.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleColumns {
    m: usize,
    n: usize,
    /// Column i of sample k at `(k·n + i)·m ..`.
    data: Vec<f64>,
}

impl SampleColumns {
    /// From raw columns: `data` holds, sample after sample, the n columns of length m.
    /// Requires 1 ≤ m ≤ 6, 1 ≤ n ≤ [`MAX_JOINTS`], at least one sample and finite values.
    pub fn new(m: usize, n: usize, data: Vec<f64>) -> Result<Self, OptimizeError> {
        if !(1..=6).contains(&m) {
            return Err(OptimizeError::WrongLength {
                field: "task dimension (1 to 6)".into(),
                expected: 6,
                got: m,
            });
        }
        if !(1..=MAX_JOINTS).contains(&n) {
            return Err(OptimizeError::WrongLength {
                field: "joints (1 to 16)".into(),
                expected: MAX_JOINTS,
                got: n,
            });
        }
        if data.is_empty() {
            return Err(OptimizeError::NoSamples);
        }
        if !data.len().is_multiple_of(m * n) {
            return Err(OptimizeError::WrongLength {
                field: "sample columns (a multiple of m·n)".into(),
                expected: m * n * (data.len() / (m * n) + 1),
                got: data.len(),
            });
        }
        if let Some(x) = data.iter().find(|x| !x.is_finite()) {
            return Err(OptimizeError::InvalidValue {
                field: "sample columns".into(),
                value: *x,
                expected: "finite values",
            });
        }
        Ok(Self { m, n, data })
    }

    /// Task Jacobian columns at the configurations `qs` (chain order, rad or m).
    pub fn from_configurations(chain: &Chain, task: &TaskSpace, qs: &[Vec<f64>]) -> Result<Self, OptimizeError> {
        let n = chain.dof();
        if qs.is_empty() {
            return Err(OptimizeError::NoSamples);
        }
        let m = task.dim();
        let mut data = Vec::with_capacity(qs.len() * n * m);
        let mut jac = Jacobian::default();
        for (k, q) in qs.iter().enumerate() {
            if q.len() != n {
                return Err(OptimizeError::WrongLength {
                    field: format!("samples_q[{k}]"),
                    expected: n,
                    got: q.len(),
                });
            }
            if let Some((i, x)) = q.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                return Err(OptimizeError::InvalidValue {
                    field: format!("samples_q[{k}][{}]", chain.joint_names().get(i).copied().unwrap_or("?")),
                    value: *x,
                    expected: "a finite joint position",
                });
            }
            jacobian(chain, q, &mut jac);
            crate::with_task_dim!(task, M => {
                for i in 0..n {
                    let c = task.column::<M>(&jac.lin[i], &jac.ang[i]);
                    data.extend(c.iter().copied());
                }
            });
        }
        Self::new(m, n, data)
    }

    /// Task dimension m.
    pub fn task_dim(&self) -> usize {
        self.m
    }

    /// Number of joints n.
    pub fn dof(&self) -> usize {
        self.n
    }

    /// Number of samples K.
    pub fn samples(&self) -> usize {
        self.data.len() / (self.m * self.n)
    }

    /// Column i (m/rad) at sample k.
    #[inline]
    pub fn column(&self, k: usize, i: usize) -> &[f64] {
        let o = (k * self.n + i) * self.m;
        &self.data[o..o + self.m]
    }

    /// The samples `idx` (in that order).
    pub fn subset(&self, idx: &[usize]) -> SampleColumns {
        let block = self.m * self.n;
        let mut data = Vec::with_capacity(idx.len() * block);
        for &k in idx {
            data.extend_from_slice(&self.data[k * block..(k + 1) * block]);
        }
        SampleColumns {
            m: self.m,
            n: self.n,
            data,
        }
    }

    /// S_k(W) = J_k W J_kᵀ (eq. 14; W symmetric n × n) as an m × m matrix.
    pub fn sensitivity(&self, k: usize, w: &DMatrix<f64>) -> DMatrix<f64> {
        let mut s = DMatrix::zeros(self.m, self.m);
        for i in 0..self.n {
            for j in 0..self.n {
                let wij = w[(i, j)];
                if wij == 0.0 {
                    continue;
                }
                let (a, b) = (self.column(k, i), self.column(k, j));
                for r in 0..self.m {
                    for c in 0..self.m {
                        s[(r, c)] += a[r] * wij * b[c];
                    }
                }
            }
        }
        s
    }
}

/// What the program optimises.
#[derive(Debug, Clone, PartialEq)]
pub enum Goal {
    /// min t s.t. c·I ⪯ S_k ⪯ t·I.
    Stiffest,
    /// min Σ_i W_ii / w_i⁰ s.t. S_k ⪰ c·I.
    Nominal,
    /// min Σ_k ‖S_k − C*‖_F s.t. S_k ⪰ c·I, with C* (m × m, m/N).
    Target(DMatrix<f64>),
    /// max c s.t. S_k ⪰ c·I (the largest certifiable σmin within the bounds).
    MaxCertifiable,
}

/// The gain-optimisation problem: everything [`build`] needs besides the sample columns
/// (validated by the caller).
#[derive(Debug, Clone, PartialEq)]
pub struct GainProblem<'a> {
    /// The objective.
    pub goal: Goal,
    /// Diagonal or full W.
    pub structure: Structure,
    /// c = (1 + margin)·H0_req (m/N); unused for [`Goal::MaxCertifiable`].
    pub sigma_req_m_per_n: f64,
    /// Lower compliance bounds 1/Kp_max (rad/(N·m)).
    pub w_lo: &'a [f64],
    /// Upper compliance bounds 1/Kp_min (rad/(N·m)).
    pub w_hi: &'a [f64],
    /// Current compliances (rad/(N·m)).
    pub w0: &'a [f64],
    /// Write 2 × 2 LMIs as second-order cones instead of PSD cones.
    pub lmi2_as_soc: bool,
}

/// How the solver's variables map to physical values.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// Number of joints.
    pub n: usize,
    /// Structure.
    pub structure: Structure,
    /// Variable v is W entry `entries[v]` = (i, j), i ≤ j, in units of `w_ref`.
    pub entries: Vec<(usize, usize)>,
    /// Per joint: its fixed compliance (rad/(N·m)) when it is not a variable.
    pub fixed: Vec<Option<f64>>,
    /// Compliance unit of the variables (rad/(N·m)).
    pub w_ref: f64,
    /// Unit of the matrix rows (m/N).
    pub sigma_ref: f64,
    /// Variable of t (units of σ_ref), stiffest objective.
    pub t_var: Option<usize>,
    /// Variable of c (units of σ_ref), largest-certifiable problem.
    pub c_var: Option<usize>,
    /// First variable and count of the per-sample norms τ_k (units of σ_ref), target objective.
    pub tau_vars: Option<(usize, usize)>,
    /// Physical objective = `objective_scale`·(solver objective) + `objective_offset`.
    pub objective_scale: f64,
    /// See `objective_scale`.
    pub objective_offset: f64,
}

impl Layout {
    /// Number of solver variables.
    pub fn n_vars(&self) -> usize {
        self.entries.len()
            + usize::from(self.t_var.is_some())
            + usize::from(self.c_var.is_some())
            + self.tau_vars.map_or(0, |(_, k)| k)
    }

    /// The physical compliance W (n × n, rad/(N·m)) of the solver's x.
    pub fn compliance(&self, x: &[f64]) -> DMatrix<f64> {
        let mut w = DMatrix::zeros(self.n, self.n);
        for (i, f) in self.fixed.iter().enumerate() {
            if let Some(v) = f {
                w[(i, i)] = *v;
            }
        }
        for (v, &(i, j)) in self.entries.iter().enumerate() {
            w[(i, j)] = self.w_ref * x[v];
            w[(j, i)] = self.w_ref * x[v];
        }
        w
    }

    /// t (m/N) of the stiffest objective.
    pub fn upper_bound(&self, x: &[f64]) -> Option<f64> {
        self.t_var.map(|v| self.sigma_ref * x[v])
    }

    /// The physical objective of a solver objective value.
    pub fn objective(&self, solver_objective: f64) -> f64 {
        self.objective_scale * solver_objective + self.objective_offset
    }

    /// Joints with a fixed compliance.
    pub fn fixed_joints(&self) -> Vec<usize> {
        (0..self.n).filter(|&i| self.fixed[i].is_some()).collect()
    }

    /// The solver's x for a physical W and auxiliary values t, c (m/N) and τ_k (m/N) — the
    /// inverse of [`Layout::compliance`], for evaluating the program at a chosen point.
    pub fn variables(&self, w: &DMatrix<f64>, t_or_c: f64, tau: &[f64]) -> Vec<f64> {
        let mut x = vec![0.0; self.n_vars()];
        for (v, &(i, j)) in self.entries.iter().enumerate() {
            x[v] = w[(i, j)] / self.w_ref;
        }
        if let Some(v) = self.t_var.or(self.c_var) {
            x[v] = t_or_c / self.sigma_ref;
        }
        if let Some((v0, k)) = self.tau_vars {
            for s in 0..k {
                x[v0 + s] = tau[s] / self.sigma_ref;
            }
        }
        x
    }
}

/// The conic program in clarabel's form.
#[derive(Debug, Clone)]
pub struct ConicProblem {
    /// Quadratic cost (zero: every objective is linear).
    pub p: CscMatrix<f64>,
    /// Linear cost.
    pub q: Vec<f64>,
    /// Constraint matrix.
    pub a: CscMatrix<f64>,
    /// Constraint right-hand side.
    pub b: Vec<f64>,
    /// Cones, in row order.
    pub cones: Vec<SupportedConeT<f64>>,
    /// Variable map.
    pub layout: Layout,
}

impl ConicProblem {
    /// The data in the form the solver takes.
    pub fn program(&self) -> ConicProgram<'_> {
        ConicProgram {
            p: &self.p,
            q: &self.q,
            a: &self.a,
            b: &self.b,
            cones: &self.cones,
        }
    }
}

/// Joints that cannot or need not be variables: a zero task column at every sample (the gain
/// does not influence S) keeps w⁰ clamped into the bounds; coinciding bounds fix w.
pub fn fixed_compliances(cols: &SampleColumns, problem: &GainProblem) -> Vec<Option<f64>> {
    let norm = |k: usize, i: usize| cols.column(k, i).iter().map(|x| x.abs()).fold(0.0, f64::max);
    let scale = (0..cols.samples())
        .flat_map(|k| (0..cols.n).map(move |i| (k, i)))
        .map(|(k, i)| norm(k, i))
        .fold(0.0, f64::max);
    (0..cols.n)
        .map(|i| {
            let (lo, hi) = (problem.w_lo[i], problem.w_hi[i]);
            if hi - lo <= 1e-12 * hi {
                Some(hi)
            } else if (0..cols.samples()).all(|k| norm(k, i) <= 1e-9 * scale) {
                Some(problem.w0[i].clamp(lo, hi))
            } else {
                None
            }
        })
        .collect()
}

/// Builds the conic program of `problem` over the samples of `cols`.
pub fn build(cols: &SampleColumns, problem: &GainProblem) -> ConicProblem {
    build_with_fixed(cols, problem, fixed_compliances(cols, problem))
}

/// [`build`] with the fixed joints given (decided on the full sample set when `cols` is a
/// working subset of it).
pub fn build_with_fixed(cols: &SampleColumns, problem: &GainProblem, fixed: Vec<Option<f64>>) -> ConicProblem {
    let free: Vec<usize> = (0..cols.n).filter(|&i| fixed[i].is_none()).collect();
    let entries = variable_entries(problem.structure, &free);
    let (w_ref, sigma_ref) = scales(cols, problem, &free);

    // Extra variables after the W entries.
    let k_samples = cols.samples();
    let mut next = entries.len();
    let mut take = |count: usize| {
        let v = next;
        next += count;
        v
    };
    let t_var = matches!(problem.goal, Goal::Stiffest).then(|| take(1));
    let c_var = matches!(problem.goal, Goal::MaxCertifiable).then(|| take(1));
    let tau_vars = matches!(problem.goal, Goal::Target(_)).then(|| (take(k_samples), k_samples));
    let mut layout = Layout {
        n: cols.n,
        structure: problem.structure,
        entries,
        fixed,
        w_ref,
        sigma_ref,
        t_var,
        c_var,
        tau_vars,
        objective_scale: 1.0,
        objective_offset: 0.0,
    };

    let mut bld = ConicBuilder::default();
    let (m, soc) = (cols.m, problem.lmi2_as_soc);
    let positions = svec_positions(m);
    let c_hat = problem.sigma_req_m_per_n / sigma_ref;
    for k in 0..k_samples {
        let s = sensitivity_rows(cols, k, &layout, &positions);
        bld.lmi(m, &certificate_rows(&s, &positions, layout.c_var, c_hat), soc);
        if let Some(tv) = t_var {
            bld.lmi(m, &upper_bound_rows(&s, &positions, tv), soc);
        }
        if let (Goal::Target(cstar), Some((tau0, _))) = (&problem.goal, tau_vars) {
            push_target_cone(&mut bld, &s, &positions, cstar, tau0 + k, sigma_ref);
        }
    }
    push_gain_bounds(&mut bld, problem, &layout, &free);
    let (q, objective_scale, objective_offset) = objective(problem, &layout, k_samples);
    layout.objective_scale = objective_scale;
    layout.objective_offset = objective_offset;

    let n_vars = layout.n_vars();
    let (a, b, cones) = bld.finish(n_vars);
    ConicProblem {
        p: CscMatrix::zeros((n_vars, n_vars)),
        q,
        a,
        b,
        cones,
        layout,
    }
}

/// The W entries (i, j), i ≤ j, that are variables: the free diagonal, or the free block's
/// upper triangle column by column.
fn variable_entries(structure: Structure, free: &[usize]) -> Vec<(usize, usize)> {
    match structure {
        Structure::Diagonal => free.iter().map(|&i| (i, i)).collect(),
        Structure::Full => {
            let mut e = Vec::new();
            for (q, &j) in free.iter().enumerate() {
                for &i in &free[..=q] {
                    e.push((i, j));
                }
            }
            e
        }
    }
}

/// (w_ref, σ_ref) of the module docs, over the free joints (every joint when none is free).
fn scales(cols: &SampleColumns, problem: &GainProblem, free: &[usize]) -> (f64, f64) {
    let (m, n, k_samples) = (cols.m, cols.n, cols.samples());
    let basis: Vec<usize> = if free.is_empty() {
        (0..n).collect()
    } else {
        free.to_vec()
    };
    let w_ref = (basis
        .iter()
        .map(|&i| 0.5 * (problem.w_lo[i] * problem.w_hi[i]).ln())
        .sum::<f64>()
        / basis.len() as f64)
        .exp();
    let mean_eig = (0..k_samples)
        .map(|k| {
            basis
                .iter()
                .map(|&i| cols.column(k, i).iter().map(|x| x * x).sum::<f64>())
                .sum::<f64>()
        })
        .sum::<f64>()
        / (k_samples * m) as f64;
    let sigma_ref = if mean_eig.is_finite() && mean_eig > 0.0 {
        w_ref * mean_eig
    } else {
        w_ref
    };
    (w_ref, sigma_ref)
}

/// svec(S_k)/σ_ref (eq. 14) as affine rows in x: the variables' entries give the terms, the
/// fixed joints the constant part.
fn sensitivity_rows(cols: &SampleColumns, k: usize, layout: &Layout, positions: &[(usize, usize)]) -> Vec<Row> {
    let (w_ref, sigma_ref) = (layout.w_ref, layout.sigma_ref);
    positions
        .iter()
        .map(|&(r, s)| {
            let bt = svec_weight(r, s);
            let mut row = Row::default();
            for (v, &(i, j)) in layout.entries.iter().enumerate() {
                let (a, b) = (cols.column(k, i), cols.column(k, j));
                let g = if i == j { a[r] * a[s] } else { a[r] * b[s] + b[r] * a[s] };
                row.terms.push((v, bt * g * w_ref / sigma_ref));
            }
            for (i, f) in layout.fixed.iter().enumerate() {
                if let Some(w) = f {
                    let a = cols.column(k, i);
                    row.constant += bt * w * a[r] * a[s] / sigma_ref;
                }
            }
            row
        })
        .collect()
}

/// Certificate (eq. 19 with margin) rows of one sample: S_k/σ_ref − ĉ·I ⪰ 0, or − c·I with c
/// the variable `c_var`.
fn certificate_rows(s: &[Row], positions: &[(usize, usize)], c_var: Option<usize>, c_hat: f64) -> Vec<Row> {
    s.iter()
        .zip(positions)
        .map(|(row, &(r, q))| {
            let mut row = row.clone();
            if r == q {
                match c_var {
                    Some(v) => row.terms.push((v, -1.0)),
                    None => row.constant -= c_hat,
                }
            }
            row
        })
        .collect()
}

/// Stiffest-objective rows of one sample: t·I − S_k/σ_ref ⪰ 0 with t the variable `t_var`.
fn upper_bound_rows(s: &[Row], positions: &[(usize, usize)], t_var: usize) -> Vec<Row> {
    s.iter()
        .zip(positions)
        .map(|(row, &(r, q))| {
            let mut row = row.scaled(-1.0);
            if r == q {
                row.terms.push((t_var, 1.0));
            }
            row
        })
        .collect()
}

/// Target-objective cone of one sample: (τ_k, svec(S_k − C*)/σ_ref) ∈ SOC, i.e.
/// ‖S_k − C*‖_F ≤ σ_ref·τ_k, with τ_k the variable `tau_var`.
fn push_target_cone(
    bld: &mut ConicBuilder,
    s: &[Row],
    positions: &[(usize, usize)],
    cstar: &DMatrix<f64>,
    tau_var: usize,
    sigma_ref: f64,
) {
    bld.push(&Row {
        terms: vec![(tau_var, 1.0)],
        constant: 0.0,
    });
    for (row, &(r, q)) in s.iter().zip(positions) {
        let mut row = row.clone();
        row.constant -= svec_weight(r, q) * cstar[(r, q)] / sigma_ref;
        bld.push(&row);
    }
    bld.cone(SupportedConeT::SecondOrderConeT(1 + positions.len()));
}

/// Gain bounds w_lo ≤ W ≤ w_hi on the variables: per entry for a diagonal W, as two LMIs on
/// the free block for a full one.
fn push_gain_bounds(bld: &mut ConicBuilder, problem: &GainProblem, layout: &Layout, free: &[usize]) {
    let w_ref = layout.w_ref;
    match problem.structure {
        Structure::Diagonal => {
            let mut count = 0;
            for (v, &(i, _)) in layout.entries.iter().enumerate() {
                bld.push(&Row {
                    terms: vec![(v, 1.0)],
                    constant: -problem.w_lo[i] / w_ref,
                });
                bld.push(&Row {
                    terms: vec![(v, -1.0)],
                    constant: problem.w_hi[i] / w_ref,
                });
                count += 2;
            }
            if count > 0 {
                bld.cone(SupportedConeT::NonnegativeConeT(count));
            }
        }
        Structure::Full if !free.is_empty() => {
            // (W − diag(w_lo))/w_ref ⪰ 0 and (diag(w_hi) − W)/w_ref ⪰ 0 on the free block.
            let var_of = |i: usize, j: usize| layout.entries.iter().position(|&e| e == (i.min(j), i.max(j)));
            let pos = svec_positions(free.len());
            for sign in [1.0, -1.0] {
                let rows: Vec<Row> = pos
                    .iter()
                    .map(|&(p, q)| {
                        let (i, j) = (free[p], free[q]);
                        // Every free pair is a variable by construction of `entries`.
                        let v = var_of(i, j).expect("free pair is a variable");
                        let bound = if sign > 0.0 { -problem.w_lo[i] } else { problem.w_hi[i] };
                        Row {
                            terms: vec![(v, sign * svec_weight(p, q))],
                            constant: if p == q { bound / w_ref } else { 0.0 },
                        }
                    })
                    .collect();
                bld.lmi(free.len(), &rows, problem.lmi2_as_soc);
            }
        }
        Structure::Full => {}
    }
}

/// The linear cost q and the map back to the physical objective (scale, offset).
fn objective(problem: &GainProblem, layout: &Layout, k_samples: usize) -> (Vec<f64>, f64, f64) {
    let (w_ref, sigma_ref) = (layout.w_ref, layout.sigma_ref);
    let mut q = vec![0.0; layout.n_vars()];
    let (objective_scale, objective_offset) = match &problem.goal {
        Goal::Stiffest => {
            q[layout.t_var.unwrap_or(0)] = 1.0;
            (sigma_ref, 0.0)
        }
        Goal::Nominal => {
            for (v, &(i, j)) in layout.entries.iter().enumerate() {
                if i == j {
                    q[v] = w_ref / problem.w0[i];
                }
            }
            (
                1.0,
                layout
                    .fixed
                    .iter()
                    .zip(problem.w0)
                    .filter_map(|(f, w0)| f.map(|w| w / w0))
                    .sum(),
            )
        }
        Goal::Target(_) => {
            if let Some((tau0, k)) = layout.tau_vars {
                q[tau0..tau0 + k].iter_mut().for_each(|x| *x = 1.0 / k as f64);
            }
            (sigma_ref * k_samples as f64, 0.0)
        }
        Goal::MaxCertifiable => {
            q[layout.c_var.unwrap_or(0)] = -1.0;
            (-sigma_ref, 0.0)
        }
    };
    (q, objective_scale, objective_offset)
}
