//! The linearised one-period map along the whole commanded contact: the spectral radius of the
//! sampled loop at a grid of freeze instants covering the steady part of every commanded-contact
//! interval (see [`steady_contact_intervals_s`]) and at a grid of wall stiffness values, and the **predicted** boundary in H0 where its maximum reaches 1.
//!
//! Each grid cell is the frozen sliding analysis of [`super::monodromy`] (command frozen at the
//! cell's instant, wall surface sliding at the commanded contact velocity, fixed point by Newton,
//! A = ∂Φ/∂z by central differences) on a wall of the cell's stiffness. The fixed points at
//! H0 = 0 are found once per cell and shared by every H0.
//!
//! ρ_max(H0) = max over the cells of ρ(A). The predicted boundary is the largest H0 with
//! ρ_max < 1, bracketed by doubling and bisection. It is a prediction, not a certificate:
//! frozen-time eigenvalues alone prove nothing for a time-varying loop. A cell whose analysis
//! fails (no fixed point in contact, Newton not converging) is reported with its reason and
//! counts as ρ = ∞, so that a failure can only lower the prediction.

use super::monodromy::{
    BoundaryOptions, Bracket, FrozenBase, Linearised, MonodromyOptions, bisect, frozen_base, linearise,
    spectral_radius_of, steady_contact_intervals_s,
};
use super::{Environment, SimError, SimSetup};
use crate::input::checks::{non_negative, positive};
use rayon::prelude::*;
use serde::Serialize;

/// Where the one-period map is linearised: freeze instants (s, controller samples) × wall
/// stiffness values (N/m) × friction coefficients.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PathGrid {
    /// Freeze instants t* (s), each a controller sample inside a steady commanded-contact interval.
    pub freeze_times_s: Vec<f64>,
    /// Wall stiffness values k_e (N/m), each > 0.
    pub stiffnesses_n_per_m: Vec<f64>,
    /// Friction coefficients μ, each ≥ 0.
    pub friction_coefficients: Vec<f64>,
}

/// One wall of a grid: its stiffness and friction coefficient.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Wall {
    /// k_e (N/m).
    pub stiffness_n_per_m: f64,
    /// μ.
    pub friction_coefficient: f64,
}

impl Wall {
    /// `env` with this wall's stiffness and friction.
    pub fn apply(&self, env: &Environment) -> Environment {
        Environment {
            stiffness_n_per_m: self.stiffness_n_per_m,
            friction_coefficient: self.friction_coefficient,
            ..*env
        }
    }
}

impl PathGrid {
    /// `points` freeze instants spread over the steady part of every commanded-contact interval
    /// of `setup` ([`steady_contact_intervals_s`]; in proportion to the intervals' lengths, at
    /// least one per interval, both ends of each interval included when it gets two or more),
    /// on controller samples, with the wall stiffness values `stiffnesses_n_per_m` and friction
    /// coefficients `friction_coefficients`.
    pub fn along_contact(
        setup: &SimSetup,
        points: usize,
        stiffnesses_n_per_m: &[f64],
        friction_coefficients: &[f64],
    ) -> Result<Self, SimError> {
        for &k in stiffnesses_n_per_m {
            positive("stiffness_n_per_m", k).map_err(SimError::in_object("environment"))?;
        }
        for &m in friction_coefficients {
            non_negative("friction_coefficient", m).map_err(SimError::in_object("environment"))?;
        }
        if stiffnesses_n_per_m.is_empty() || friction_coefficients.is_empty() {
            return Err(SimError::Monodromy("no wall stiffness or friction to analyse".into()));
        }
        let intervals = steady_contact_intervals_s(setup);
        if intervals.is_empty() {
            return Err(SimError::Monodromy(
                "the commanded path never penetrates the wall".into(),
            ));
        }
        let period = setup.options().controller_period_s;
        let t0 = setup.commanded().t_start_s();
        // Samples per interval: a commanded-contact interval [a, b] holds (b − a)/T + 1 samples.
        let samples: Vec<usize> = intervals
            .iter()
            .map(|[a, b]| ((b - a) / period).round() as usize + 1)
            .collect();
        let total: usize = samples.iter().sum();
        let points = points.max(intervals.len());
        let mut times = Vec::new();
        for (&[a, _], &m) in intervals.iter().zip(&samples) {
            let share = ((points * m) as f64 / total as f64).round() as usize;
            let k = share.clamp(1, m);
            let first = ((a - t0) / period).round() as usize;
            for i in 0..k {
                let offset = if k == 1 { (m - 1) / 2 } else { (i * (m - 1)) / (k - 1) };
                times.push((t0 + (first + offset) as f64 * period).min(setup.commanded().t_end_s()));
            }
        }
        times.dedup();
        Ok(Self {
            freeze_times_s: times,
            stiffnesses_n_per_m: stiffnesses_n_per_m.to_vec(),
            friction_coefficients: friction_coefficients.to_vec(),
        })
    }

    /// The walls of each instant: stiffness outer, friction inner.
    pub fn walls(&self) -> Vec<Wall> {
        walls_of(&self.stiffnesses_n_per_m, &self.friction_coefficients)
    }

    /// Number of cells (freeze instants × stiffness values × friction coefficients).
    pub fn len(&self) -> usize {
        self.freeze_times_s.len() * self.stiffnesses_n_per_m.len() * self.friction_coefficients.len()
    }

    /// True when the grid has no cell.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The walls of stiffnesses `ks` × frictions `mus`, stiffness outer, friction inner: the order of
/// a grid's cells at each instant.
pub(super) fn walls_of(ks: &[f64], mus: &[f64]) -> Vec<Wall> {
    (ks.iter())
        .flat_map(|&k| {
            mus.iter().map(move |&m| Wall {
                stiffness_n_per_m: k,
                friction_coefficient: m,
            })
        })
        .collect()
}

/// ρ(A) at one grid cell for one H0.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PathCell {
    /// The freeze instant t* (s).
    pub freeze_time_s: f64,
    /// The wall stiffness k_e (N/m).
    pub stiffness_n_per_m: f64,
    /// The friction coefficient μ.
    pub friction_coefficient: f64,
    /// ρ(A); `None` when the cell's analysis failed (see `failure`).
    pub spectral_radius: Option<f64>,
    /// Normal contact force at the cell's fixed point (N).
    pub normal_force_n: Option<f64>,
    /// Why the cell's analysis failed.
    pub failure: Option<String>,
}

/// One cell's linearised map for one H0.
pub(super) struct CellMap {
    pub freeze_time_s: f64,
    pub wall: Wall,
    /// θ_d(t*), when the cell's fixed point was found.
    pub q_frozen: Option<[f64; crate::model::MAX_JOINTS]>,
    pub map: Result<Linearised, String>,
}

/// ρ along the path for one H0.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PathRadii {
    /// H0 (m/N).
    pub h0_m_per_n: f64,
    /// Every cell, freeze instants outermost, in the grid's order.
    pub cells: Vec<PathCell>,
    /// max over the cells of ρ; ∞ when a cell failed.
    pub max_spectral_radius: f64,
    /// Index in `cells` of the cell that sets the maximum (the first failed cell, if any).
    pub worst_cell: usize,
}

/// The frozen-time predicted boundary in H0.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PredictedBoundary {
    /// The grid it was computed on.
    pub grid: PathGrid,
    /// Bracket [ρ_max < 1, ρ_max ≥ 1] of the boundary.
    pub bracket: Bracket,
    /// ρ along the path at the bracket's stable end.
    pub at_stable: Option<PathRadii>,
    /// ρ along the path at the bracket's unstable end.
    pub at_unstable: Option<PathRadii>,
}

/// The H0 = 0 fixed points of every grid cell, ready for any H0.
pub struct PathAnalysis<'s, 'a> {
    setup: &'s SimSetup<'a>,
    grid: PathGrid,
    opts: MonodromyOptions,
    /// Per cell, in the grid's order: (t*, wall, fixed point or why it was not found).
    bases: Vec<(f64, Wall, Result<FrozenBase, String>)>,
}

impl<'s, 'a> PathAnalysis<'s, 'a> {
    /// Finds the frozen fixed point at H0 = 0 of every cell of `grid` (in parallel; the result
    /// does not depend on the thread count). `opts.freeze_time_s` is ignored: the grid gives
    /// the instants.
    pub fn new(setup: &'s SimSetup<'a>, grid: PathGrid, opts: &MonodromyOptions) -> Self {
        let walls = grid.walls();
        let cells: Vec<(f64, Wall)> = (grid.freeze_times_s.iter())
            .flat_map(|&t| walls.iter().map(move |&w| (t, w)))
            .collect();
        let bases = cells
            .par_iter()
            .map(|&(t, w)| {
                let env = w.apply(setup.environment());
                let mo = MonodromyOptions {
                    freeze_time_s: Some(t),
                    ..*opts
                };
                (t, w, frozen_base(setup, &env, &mo).map_err(|e| e.to_string()))
            })
            .collect();
        Self {
            setup,
            grid,
            opts: *opts,
            bases,
        }
    }

    /// The grid.
    pub fn grid(&self) -> &PathGrid {
        &self.grid
    }

    /// The linearised map at every cell for `h0_m_per_n`, in the grid's order (cells in
    /// parallel), each with its freeze instant, wall and frozen command, or why it failed.
    pub(super) fn linearised(&self, h0_m_per_n: f64) -> Vec<CellMap> {
        self.bases
            .par_iter()
            .map(|(t, w, base)| CellMap {
                freeze_time_s: *t,
                wall: *w,
                q_frozen: base.as_ref().ok().map(|b| b.q_frozen),
                map: base
                    .as_ref()
                    .map_err(String::clone)
                    .and_then(|b| linearise(self.setup, b, h0_m_per_n, &self.opts).map_err(|e| e.to_string())),
            })
            .collect()
    }

    /// ρ(A) at every cell for `h0_m_per_n` (cells in parallel).
    pub fn radii(&self, h0_m_per_n: f64) -> Result<PathRadii, SimError> {
        SimError::check_h0(h0_m_per_n)?;
        let cells: Vec<PathCell> = self
            .linearised(h0_m_per_n)
            .into_par_iter()
            .map(|c| {
                let r = c.map.and_then(|m| {
                    let d = m.z.len();
                    spectral_radius_of(&m.a, d)
                        .map(|(rho, _)| (rho, m.normal_force_n()))
                        .map_err(|e| e.to_string())
                });
                PathCell {
                    freeze_time_s: c.freeze_time_s,
                    stiffness_n_per_m: c.wall.stiffness_n_per_m,
                    friction_coefficient: c.wall.friction_coefficient,
                    spectral_radius: r.as_ref().ok().map(|m| m.0),
                    normal_force_n: r.as_ref().ok().map(|m| m.1),
                    failure: r.err(),
                }
            })
            .collect();
        let (mut worst, mut max) = (0, f64::NEG_INFINITY);
        for (i, c) in cells.iter().enumerate() {
            let rho = c.spectral_radius.unwrap_or(f64::INFINITY);
            if rho > max {
                (worst, max) = (i, rho);
            }
        }
        Ok(PathRadii {
            h0_m_per_n,
            cells,
            max_spectral_radius: max,
            worst_cell: worst,
        })
    }

    /// The predicted boundary: the bracket of the largest H0 with ρ_max < 1, by doubling from
    /// `opts.initial_upper_m_per_n` and bisecting to `opts.relative_tolerance`
    /// (`opts.freeze_points` and `opts.monodromy` are not used: the grid and this analysis's
    /// options are).
    pub fn predicted_boundary(&self, opts: &BoundaryOptions) -> Result<PredictedBoundary, SimError> {
        if !(opts.initial_upper_m_per_n.is_finite() && opts.initial_upper_m_per_n > 0.0) {
            return Err(SimError::InvalidH0(opts.initial_upper_m_per_n));
        }
        // The bracket's ends are the bisection's latest stable and unstable probes: keep their
        // radii rather than evaluate the whole grid again.
        let (mut last_stable, mut last_unstable) = (None::<PathRadii>, None::<PathRadii>);
        let bracket = bisect(opts.initial_upper_m_per_n, opts, |h0| {
            let r = self.radii(h0)?;
            let unstable = r.max_spectral_radius >= 1.0;
            *if unstable { &mut last_unstable } else { &mut last_stable } = Some(r);
            Ok(unstable)
        })?;
        let at = |h: Option<f64>, last: Option<PathRadii>| match (h, last) {
            (Some(h), Some(r)) if r.h0_m_per_n == h => Ok(Some(r)),
            (h, _) => h.map(|h| self.radii(h)).transpose(),
        };
        Ok(PredictedBoundary {
            grid: self.grid.clone(),
            at_stable: at(bracket.stable_h0_m_per_n, last_stable)?,
            at_unstable: at(bracket.unstable_h0_m_per_n, last_unstable)?,
            bracket,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::monodromy::{
        commanded_contact_intervals_s, monodromy,
        tests::{with_umn_setup, with_umn_wall},
    };

    /// The study's own friction coefficient, as a one-node friction axis.
    fn nominal_mu(setup: &SimSetup) -> [f64; 1] {
        [setup.environment().friction_coefficient]
    }

    /// A friction axis: each cell is the single-point analysis of a set-up whose wall has that
    /// cell's μ (built independently, not through [`Wall::apply`]), and the cells are ordered
    /// stiffness outer, friction inner.
    #[test]
    fn friction_cells_are_the_analysis_of_a_wall_with_that_friction() {
        with_umn_setup(|setup| {
            let opts = MonodromyOptions::default();
            let t = crate::sim::monodromy::default_freeze_time_s(setup).unwrap();
            let (ks, mus) = (vec![6e4, 8e4], vec![0.0, 0.4, 0.8]);
            let grid = PathGrid {
                freeze_times_s: vec![t],
                stiffnesses_n_per_m: ks.clone(),
                friction_coefficients: mus.clone(),
            };
            let r = PathAnalysis::new(setup, grid, &opts).radii(2e-4).unwrap();
            assert_eq!(r.cells.len(), 6);
            let frozen = MonodromyOptions {
                freeze_time_s: Some(t),
                ..opts
            };
            for (i, c) in r.cells.iter().enumerate() {
                let (k, mu) = (ks[i / 3], mus[i % 3]);
                assert_eq!((c.stiffness_n_per_m, c.friction_coefficient), (k, mu));
                let mut single = None;
                with_umn_wall(k, mu, |other| single = Some(monodromy(other, 2e-4, &frozen).unwrap()));
                let single = single.unwrap();
                assert_eq!(
                    c.spectral_radius.unwrap().to_bits(),
                    single.spectral_radius.to_bits(),
                    "{k} {mu}"
                );
            }
            // Friction couples the normal and tangential motion: the radii differ with μ.
            let rho = |i: usize| r.cells[i].spectral_radius.unwrap();
            assert!(rho(3) != rho(5), "{} {}", rho(3), rho(5));
        });
    }

    /// The grid's instants are controller samples inside a commanded-contact interval at which
    /// the commanded penetration is at least the steady fraction of its largest (recomputed here
    /// from the command and the kinematics), every steady interval gets one, and both ends of
    /// the (single) steady interval are in the grid.
    #[test]
    fn grid_instants_lie_in_the_steady_commanded_contact() {
        with_umn_setup(|setup| {
            let grid = PathGrid::along_contact(setup, 12, &[80_000.0], &nominal_mu(setup)).unwrap();
            let contact = commanded_contact_intervals_s(setup);
            let steady = steady_contact_intervals_s(setup);
            assert_eq!((contact.len(), steady.len()), (1, 1));
            assert!(
                steady[0][0] > contact[0][0] && steady[0][1] < contact[0][1],
                "{steady:?} in {contact:?}"
            );
            assert!(grid.freeze_times_s.len() >= 12, "{grid:?}");
            let pen = |t: f64| {
                let (mut q, mut qd, mut qdd) = ([0.0; 2], [0.0; 2], [0.0; 2]);
                setup.commanded().eval(t, &mut q, &mut qd, &mut qdd);
                let mut fr = crate::sim::dynamics::Frames::new();
                setup.model().update_frames(&q, &mut fr);
                setup.environment().penetration_m(&fr.tip_m())
            };
            let period = setup.options().controller_period_s;
            let [a, b] = contact[0];
            let max = (0..=((b - a) / period).round() as usize)
                .map(|k| pen(a + k as f64 * period))
                .fold(0.0, f64::max);
            let level = setup.options().verdict.steady_penetration_fraction * max;
            for &t in &grid.freeze_times_s {
                let k = t / period;
                assert!((k - k.round()).abs() < 1e-9, "{t} is not a sample");
                assert!(pen(t) >= level, "{t}: penetration {} below {level}", pen(t));
            }
            // One sample outside the steady interval is below the level.
            assert!(pen(steady[0][0] - period) < level && pen(steady[0][1] + period) < level);
            assert!((grid.freeze_times_s[0] - steady[0][0]).abs() < 1e-12);
            assert!((grid.freeze_times_s.last().unwrap() - steady[0][1]).abs() < 1e-12);
        });
    }

    /// One cell at the study's stiffness gives exactly the single-point analysis, and the
    /// maximum is attained by the cell it names.
    #[test]
    fn one_cell_is_the_single_point_analysis_and_the_maximum_is_a_cell() {
        with_umn_setup(|setup| {
            let opts = MonodromyOptions::default();
            let t = crate::sim::monodromy::default_freeze_time_s(setup).unwrap();
            let k = setup.environment().stiffness_n_per_m;
            let one = PathAnalysis::new(
                setup,
                PathGrid {
                    freeze_times_s: vec![t],
                    stiffnesses_n_per_m: vec![k],
                    friction_coefficients: nominal_mu(setup).to_vec(),
                },
                &opts,
            );
            let single = monodromy(
                setup,
                0.0003,
                &MonodromyOptions {
                    freeze_time_s: Some(t),
                    ..opts
                },
            )
            .unwrap();
            let r = one.radii(0.0003).unwrap();
            assert_eq!(r.max_spectral_radius.to_bits(), single.spectral_radius.to_bits());

            let grid = PathGrid::along_contact(setup, 6, &[40_000.0, 80_000.0, 160_000.0], &nominal_mu(setup)).unwrap();
            let many = PathAnalysis::new(setup, grid, &opts).radii(0.0003).unwrap();
            let rhos: Vec<f64> = many.cells.iter().map(|c| c.spectral_radius.unwrap()).collect();
            assert!(rhos.iter().all(|r| *r <= many.max_spectral_radius));
            assert_eq!(rhos[many.worst_cell], many.max_spectral_radius);
            assert!(many.max_spectral_radius >= single.spectral_radius);
        });
    }

    /// The result does not depend on the number of threads.
    #[test]
    fn radii_are_bit_identical_for_any_thread_count() {
        with_umn_setup(|setup| {
            let grid = PathGrid::along_contact(setup, 4, &[50_000.0, 120_000.0], &nominal_mu(setup)).unwrap();
            let run = |threads| {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                pool.install(|| {
                    let r = PathAnalysis::new(setup, grid.clone(), &MonodromyOptions::default())
                        .radii(0.0002)
                        .unwrap();
                    r.cells
                        .iter()
                        .map(|c| c.spectral_radius.map(f64::to_bits))
                        .collect::<Vec<_>>()
                })
            };
            assert_eq!(run(1), run(3));
        });
    }

    /// The predicted boundary is what it says: ρ_max < 1 at its stable end, ≥ 1 at its unstable
    /// end, and on a one-point grid it is the spectral bracket `stability_boundary` finds at that
    /// instant (the same bisection over the same ρ).
    #[test]
    fn predicted_boundary_brackets_rho_max_one() {
        with_umn_setup(|setup| {
            let mut bopts = BoundaryOptions::with_upper(2e-4);
            bopts.relative_tolerance = 1e-2;
            let grid = PathGrid::along_contact(setup, 5, &[60_000.0, 100_000.0], &nominal_mu(setup)).unwrap();
            let p = PathAnalysis::new(setup, grid, &bopts.monodromy)
                .predicted_boundary(&bopts)
                .unwrap();
            assert!(p.at_stable.as_ref().unwrap().max_spectral_radius < 1.0);
            assert!(p.at_unstable.as_ref().unwrap().max_spectral_radius >= 1.0);
            let (lo, hi) = (
                p.bracket.stable_h0_m_per_n.unwrap(),
                p.bracket.unstable_h0_m_per_n.unwrap(),
            );
            assert!(hi - lo <= 1e-2 * hi);
            println!(
                "UMN predicted boundary over {} cells: H0 in [{lo:.4e}, {hi:.4e}] m/N",
                p.grid.len()
            );

            let t = crate::sim::monodromy::default_freeze_time_s(setup).unwrap();
            let one = PathGrid {
                freeze_times_s: vec![t],
                stiffnesses_n_per_m: vec![setup.environment().stiffness_n_per_m],
                friction_coefficients: nominal_mu(setup).to_vec(),
            };
            bopts.monodromy.freeze_time_s = Some(t);
            let p1 = PathAnalysis::new(setup, one, &bopts.monodromy)
                .predicted_boundary(&bopts)
                .unwrap();
            let sb = crate::sim::monodromy::stability_boundary(setup, 1e-4, &bopts).unwrap();
            // stability_boundary counts ρ > 1 as unstable, the prediction ρ ≥ 1: equal unless a
            // probe lands on ρ = 1 exactly.
            assert_eq!(p1.bracket.stable_h0_m_per_n, sb.spectral.stable_h0_m_per_n);
            assert_eq!(p1.bracket.unstable_h0_m_per_n, sb.spectral.unstable_h0_m_per_n);
        });
    }

    #[test]
    fn bad_grids_are_refused() {
        with_umn_setup(|setup| {
            for k in [0.0, -1.0, f64::NAN, f64::INFINITY] {
                assert!(
                    PathGrid::along_contact(setup, 4, &[k], &nominal_mu(setup)).is_err(),
                    "{k}"
                );
            }
            assert!(PathGrid::along_contact(setup, 4, &[], &nominal_mu(setup)).is_err());
            for m in [-0.1, f64::NAN, f64::INFINITY] {
                assert!(PathGrid::along_contact(setup, 4, &[8e4], &[m]).is_err(), "{m}");
            }
            assert!(PathGrid::along_contact(setup, 4, &[8e4], &[]).is_err());
            let a = PathAnalysis::new(
                setup,
                PathGrid::along_contact(setup, 2, &[8e4], &nominal_mu(setup)).unwrap(),
                &Default::default(),
            );
            assert!(a.radii(f64::NAN).is_err());
            assert!(a.radii(-1e-4).is_err());
        });
    }
}
