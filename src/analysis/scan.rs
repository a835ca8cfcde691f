//! Metrics over configuration sets (`gaincert scan`): given configurations, a grid or seeded
//! random samples of a joint-space box, and a branch-and-bound lower bound of σmin(S) over a box.

use super::bounds::box_bounds;
use super::metrics::{PointMetrics, SensitivityProblem, evaluate};
use crate::kinematics::Jacobian;
use crate::model::{Chain, MAX_JOINTS};
use rayon::prelude::*;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// A joint-space box: per-joint [lower, upper] (rad or m).
#[derive(Debug, Clone, PartialEq)]
pub struct JointBox {
    /// Lower corner.
    pub lower: Vec<f64>,
    /// Upper corner.
    pub upper: Vec<f64>,
}

impl JointBox {
    /// The box of the chain's joint limits; unlimited revolute joints span [−π, π].
    pub fn from_limits(chain: &Chain) -> Self {
        let (lower, upper) = chain
            .joints
            .iter()
            .map(|j| {
                j.limits
                    .map(|l| (l.lower, l.upper))
                    .unwrap_or((-std::f64::consts::PI, std::f64::consts::PI))
            })
            .unzip();
        Self { lower, upper }
    }
}

/// SplitMix64: a counter-based generator, so sample i depends only on (seed, i) and the output
/// is identical whatever the thread count.
#[inline]
pub fn splitmix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = x;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A SplitMix64 stream from a keyed start: the random draws of the trajectory and corpus
/// generators (each keys its start by what identifies the draw, so a draw never depends on the
/// thread count or on how many are asked for).
#[derive(Debug, Clone)]
pub struct SplitMixStream(u64);

impl SplitMixStream {
    /// The stream whose state starts at `key`.
    pub fn new(key: u64) -> Self {
        Self(key)
    }
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let r = splitmix64(self.0);
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        r
    }
    /// Uniform in [a, b).
    pub fn uniform(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * ((self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64))
    }
    /// Log-uniform in [a, b) (a, b > 0).
    pub fn log_uniform(&mut self, [a, b]: [f64; 2]) -> f64 {
        self.uniform(a.ln(), b.ln()).exp()
    }
    /// True with probability p.
    pub fn chance(&mut self, p: f64) -> bool {
        self.uniform(0.0, 1.0) < p
    }
}

/// Uniform number in [0, 1) for stream (seed, index, joint).
#[inline]
fn uniform(seed: u64, index: u64, joint: usize) -> f64 {
    let h = splitmix64(seed ^ splitmix64(index.wrapping_mul(MAX_JOINTS as u64 + 1).wrapping_add(joint as u64)));
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Configuration i of a grid with `per_joint` points per joint (row-major, last joint fastest).
pub fn grid_config(b: &JointBox, per_joint: usize, mut i: u64, q: &mut [f64]) {
    for k in (0..q.len()).rev() {
        let idx = (i % per_joint as u64) as f64;
        i /= per_joint as u64;
        let f = if per_joint > 1 {
            idx / (per_joint - 1) as f64
        } else {
            0.5
        };
        q[k] = b.lower[k] + f * (b.upper[k] - b.lower[k]);
    }
}

/// Configuration i of a seeded uniform random sample of the box.
pub fn random_config(b: &JointBox, seed: u64, i: u64, q: &mut [f64]) {
    for (k, qk) in q.iter_mut().enumerate() {
        *qk = b.lower[k] + uniform(seed, i, k) * (b.upper[k] - b.lower[k]);
    }
}

/// One evaluated configuration of a scan: the joint values (first `dof` entries) and metrics.
pub type ScanRow = ([f64; MAX_JOINTS], PointMetrics);

/// Evaluates `count` configurations produced by `make_q(i, q)` in parallel, calling `sink` with
/// the first index and the rows of each chunk in index order (bounded memory, deterministic).
pub fn scan_indexed<G, S, E>(
    chain: &Chain,
    prob: &SensitivityProblem,
    count: u64,
    make_q: G,
    mut sink: S,
) -> Result<(), E>
where
    G: Fn(u64, &mut [f64]) + Sync,
    S: FnMut(u64, &[ScanRow]) -> Result<(), E>,
{
    const CHUNK: u64 = 1 << 16;
    let n = chain.dof();
    crate::with_task_dim!(prob.task, M => {
        let proj = prob.projector::<M>();
        let mut start = 0;
        while start < count {
            let end = (start + CHUNK).min(count);
            let rows: Vec<ScanRow> = (start..end)
                .into_par_iter()
                .map_init(Jacobian::default, |jac, i| {
                    let mut q = [0.0; MAX_JOINTS];
                    make_q(i, &mut q[..n]);
                    let m = evaluate::<M>(chain, prob, &proj, &q[..n], jac);
                    (q, m)
                })
                .collect();
            sink(start, &rows)?;
            start = end;
        }
        Ok(())
    })
}

/// Summary statistics of a scan.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ScanSummary {
    /// Configurations evaluated.
    pub count: u64,
    /// Smallest σmin(S) (m/N) and the configuration.
    pub min_sigma_min_s: f64,
    /// Where the smallest σmin(S) was found.
    pub argmin_q: Vec<f64>,
    /// Largest σmax(S) (m/N).
    pub max_sigma_max_s: f64,
    /// Smallest σmin(J) (m/rad).
    pub min_sigma_min_j: f64,
    /// Smallest manipulability.
    pub min_manipulability: f64,
}

impl ScanSummary {
    /// An empty summary.
    pub fn new() -> Self {
        Self {
            count: 0,
            min_sigma_min_s: f64::INFINITY,
            argmin_q: Vec::new(),
            max_sigma_max_s: 0.0,
            min_sigma_min_j: f64::INFINITY,
            min_manipulability: f64::INFINITY,
        }
    }

    /// Adds one row (in index order, so ties keep the first).
    pub fn add(&mut self, q: &[f64], m: &PointMetrics) {
        self.count += 1;
        if m.sigma_min_s < self.min_sigma_min_s {
            self.min_sigma_min_s = m.sigma_min_s;
            self.argmin_q = q.to_vec();
        }
        self.max_sigma_max_s = self.max_sigma_max_s.max(m.sigma_max_s);
        self.min_sigma_min_j = self.min_sigma_min_j.min(m.sigma_min_j);
        self.min_manipulability = self.min_manipulability.min(m.manipulability);
    }
}

impl Default for ScanSummary {
    fn default() -> Self {
        Self::new()
    }
}

/// Result of the branch-and-bound search.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BoxBound {
    /// Certified lower bound of σmin(S) over the whole box (m/N), ≥ 0.
    pub lower_bound: f64,
    /// Best (smallest) σmin(S) sampled (m/N): at a box centre or at the vertex where the box's
    /// second-order model is smallest; an upper bound of the infimum.
    pub best_sample: f64,
    /// Where the best sample is.
    pub best_q: Vec<f64>,
    /// Boxes evaluated.
    pub boxes: usize,
    /// Whether (best − bound) ≤ tolerance·best was reached within the budget.
    pub converged: bool,
}

#[derive(Debug, Clone)]
struct Cell {
    lb: f64,
    /// The smaller σmin(S) of the box's centre and of the vertex the second-order model points
    /// to, and where.
    sample_value: f64,
    sample_q: [f64; MAX_JOINTS],
    lo: [f64; MAX_JOINTS],
    hi: [f64; MAX_JOINTS],
    id: u64,
    /// The joint with the largest c_k h_k, split next.
    split: usize,
}

impl PartialEq for Cell {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Cell {}
impl PartialOrd for Cell {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Cell {
    // Max-heap on −lb: the lowest bound first; ties by creation id for determinism.
    fn cmp(&self, o: &Self) -> Ordering {
        o.lb.total_cmp(&self.lb).then(o.id.cmp(&self.id))
    }
}

/// Branch and bound for a guaranteed lower bound of σmin(S) over a joint box.
///
/// A box with centre θ_c and half-widths h_k satisfies σmin(S(θ)) ≥ σmin(S(θ_c)) − Σ_k c_k h_k
/// (Weyl, [`super::bounds`]), with c_k valid over that box
/// ([`super::bounds::lipschitz_over_box`]), so the constants shrink with the boxes; each box keeps
/// the larger of that bound and the second-order one
/// ([`super::bounds::sigma_min_s_second_order`]), whose gap shrinks with the square of the box;
/// both come from one [`box_bounds`] call. Best first: the lowest-bound boxes are split in halves
/// along the joint where the active bound loses most, a batch at a time, evaluated in parallel.
/// The result says through `converged` whether the gap closed within the budget.
pub fn branch_and_bound(
    chain: &Chain,
    prob: &SensitivityProblem,
    bx: &JointBox,
    tolerance: f64,
    max_boxes: usize,
) -> BoxBound {
    let n = chain.dof();
    crate::with_task_dim!(prob.task, M => {
        let proj = prob.projector::<M>();
        let eval = |lo: &[f64; MAX_JOINTS], hi: &[f64; MAX_JOINTS], id: u64, jac: &mut Jacobian| {
            let mut c = [0.0; MAX_JOINTS];
            let mut h = [0.0; MAX_JOINTS];
            for k in 0..n {
                c[k] = 0.5 * (lo[k] + hi[k]);
                h[k] = 0.5 * (hi[k] - lo[k]);
            }
            let m = evaluate::<M>(chain, prob, &proj, &c[..n], jac);
            let (lip, second) = box_bounds(chain, &prob.task, &prob.compliance, jac, &h[..n]);
            let rad: f64 = (0..n).map(|k| lip.s[k] * h[k]).sum();
            let eps = 64.0 * f64::EPSILON * m.sigma_max_s;
            let first = m.sigma_min_s - rad - eps;
            // Split where the active bound loses most: c_k h_k (first order) or the remainder's share.
            let (lb, split) = if second.lower_bound > first {
                (second.lower_bound, second.split)
            } else {
                (first, (0..n).max_by(|&a, &b| (lip.s[a] * h[a]).total_cmp(&(lip.s[b] * h[b]))).unwrap_or(0))
            };
            // The box's minimum is near the vertex where the affine model is smallest: sample it too.
            let mut v = c;
            for k in 0..n {
                v[k] += second.vertex[k] * h[k];
            }
            let at_vertex = evaluate::<M>(chain, prob, &proj, &v[..n], jac).sigma_min_s;
            let (value, at) = if at_vertex < m.sigma_min_s { (at_vertex, v) } else { (m.sigma_min_s, c) };
            Cell { lb, sample_value: value, sample_q: at, lo: *lo, hi: *hi, id, split }
        };
        let mut lo0 = [0.0; MAX_JOINTS];
        let mut hi0 = [0.0; MAX_JOINTS];
        lo0[..n].copy_from_slice(&bx.lower);
        hi0[..n].copy_from_slice(&bx.upper);
        let root = eval(&lo0, &hi0, 0, &mut Jacobian::default());
        let mut best = (root.sample_value, root);
        let mut heap = BinaryHeap::new();
        heap.push(best.1.clone());
        let mut next_id = 1u64;
        let mut boxes = 1usize;
        const BATCH: usize = 256;
        loop {
            let lb = heap.peek().map(|c| c.lb).unwrap_or(best.0);
            if best.0 - lb <= tolerance * best.0.abs() || best.0 <= 0.0 {
                return BoxBound { lower_bound: lb.max(0.0), best_sample: best.0, best_q: best.1.sample_q[..n].to_vec(), boxes, converged: true };
            }
            if boxes + 2 * BATCH > max_boxes {
                return BoxBound { lower_bound: lb.max(0.0), best_sample: best.0, best_q: best.1.sample_q[..n].to_vec(), boxes, converged: false };
            }
            let mut jobs = Vec::with_capacity(2 * BATCH);
            for _ in 0..BATCH {
                let Some(c) = heap.pop() else { break };
                if c.lb >= best.0 * (1.0 - tolerance) {
                    heap.push(c);
                    break;
                }
                let k = c.split;
                let mid = 0.5 * (c.lo[k] + c.hi[k]);
                let (mut hi_a, mut lo_b) = (c.hi, c.lo);
                hi_a[k] = mid;
                lo_b[k] = mid;
                jobs.push((c.lo, hi_a, next_id));
                jobs.push((lo_b, c.hi, next_id + 1));
                next_id += 2;
            }
            if jobs.is_empty() {
                continue;
            }
            let cells: Vec<Cell> = jobs.par_iter().map_init(Jacobian::default, |jac, (lo, hi, id)| eval(lo, hi, *id, jac)).collect();
            boxes += cells.len();
            for c in cells {
                if c.sample_value < best.0 {
                    best = (c.sample_value, c.clone());
                }
                heap.push(c);
            }
        }
    })
}
