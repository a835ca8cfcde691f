//! From a study to a written report: certify, validate with the closed-loop simulation when the
//! study describes its contact environment, sample the spectral radius of the sampled loop in
//! H0, and write [`super::document::write_report`]'s files. `gaincert report` and
//! `certify --report` call [`generate_report`] / [`report_certificate`]; the CLI only parses
//! arguments.
//!
//! Everything here is deterministic: the simulations, the monodromy analyses and the figures
//! depend only on the inputs (parallel work is collected in input order), and nothing records
//! the time or the machine, so regenerating a committed report gives the same bytes.

use super::document::{
    PaperComparison, ReportError, ReportFiles, ReportInput, SpectralPoint, StiffnessCurve, ValidationData,
};
use crate::analysis::certify::PathCertificate;
use crate::settings;
use crate::sim::monodromy::{MonodromyOptions, monodromy};
use crate::sim::path_map::{PathAnalysis, PathGrid};
use crate::sim::{SimRun, SimSetup, simulate};
use crate::study::Scenario;
use crate::sweep::{SampledPolicy, SweepRequest};
use crate::validation::certificate::{Certificate, certify_scenario};
use crate::validation::closed_loop::{sim_setup, validate};
use crate::validation::sampled::{Criterion, apply_criterion};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::path::Path;
use std::time::Duration;

/// Whether the report runs the closed-loop validation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ValidationMode {
    /// Validate when the study has both `environment` and `simulation` sections; say "not run"
    /// (and why) when it has neither; a study with only one of them is bad input.
    #[default]
    IfConfigured,
    /// Never simulate; the report says validation was not run.
    Skip,
}

/// Options of [`generate_report`].
#[derive(Debug, Clone, Default)]
pub struct ReportOptions {
    /// Validation.
    pub validation: ValidationMode,
    /// Published figures for table 7.
    pub paper: Option<PaperComparison>,
    /// The command line that regenerates the report (shown in it).
    pub command: Option<String>,
    /// Show a progress bar on stderr (the caller decides: a terminal and `CI` unset).
    pub progress: bool,
    /// Number of evenly spaced H0 values at which the spectral radius is sampled for figure 4
    /// (besides the requested H0 and points around the boundary); 0 means the default, 12.
    pub spectral_grid_points: usize,
    /// The certificate's criterion ([`generate_report`] only); `None`: the study's default
    /// ([`Criterion::default_for`]: the sampled-data certificate for a study with `environment`
    /// and `simulation`).
    pub criterion: Option<Criterion>,
}

/// What [`generate_report`] did.
#[derive(Debug, Clone)]
pub struct GeneratedReport {
    /// The files written.
    pub files: ReportFiles,
    /// The certificate written as `certificate.json` (with its `validation` section when the
    /// simulation ran).
    pub certificate: Certificate,
    /// Whether the closed-loop validation ran.
    pub validated: bool,
    /// Why it did not, when it did not.
    pub validation_skipped: Option<String>,
}

/// A bar of `steps` steps on stderr, or a hidden one.
fn bar(progress: bool, steps: u64) -> ProgressBar {
    if !progress {
        return ProgressBar::hidden();
    }
    let b = ProgressBar::new(steps);
    if let Ok(style) = ProgressStyle::with_template("{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} {msg}") {
        b.set_style(style);
    }
    b.enable_steady_tick(Duration::from_millis(120));
    b
}

/// Certifies a study and writes its report into `out_dir`.
pub fn generate_report(
    scenario: &Scenario,
    opts: &ReportOptions,
    out_dir: &Path,
) -> Result<GeneratedReport, ReportError> {
    let pb = bar(opts.progress, 1);
    pb.set_message("certifying the trajectory (and the sampled loop)");
    let (pc, mut cert) = certify_scenario(scenario);
    let criterion = opts.criterion.unwrap_or_else(|| Criterion::default_for(scenario));
    apply_criterion(&mut cert, scenario, criterion)?;
    pb.finish_and_clear();
    report_certificate(scenario, &pc, cert, None, opts, out_dir)
}

/// H0 values at which the spectral radius is sampled: an even grid over [0, x_hi], the
/// requested H0 and points around the spectral boundary estimate, sorted, without duplicates.
fn spectral_grid(cert: &Certificate, boundary: Option<f64>, grid_points: usize) -> Vec<f64> {
    let n = if grid_points == 0 { 12 } else { grid_points };
    let requested: Vec<f64> = cert.h0.requested.iter().map(|r| r.h0_m_per_n).collect();
    let x_hi = requested
        .iter()
        .copied()
        .chain(boundary.map(|b| 1.5 * b))
        .chain([cert.h0.max_certified, cert.h0.max_certified_structured])
        .filter(|x| x.is_finite())
        .fold(0.0, f64::max);
    let mut hs: Vec<f64> = (0..=n).map(|i| x_hi * i as f64 / n as f64).collect();
    hs.extend(requested);
    if let Some(b) = boundary.filter(|b| *b > 0.0) {
        hs.extend([0.25, 0.5, 0.75, 0.9, 1.1, 1.25, 1.5].iter().map(|f| f * b));
    }
    hs.retain(|h| h.is_finite() && *h >= 0.0);
    hs.sort_by(f64::total_cmp);
    hs.dedup_by(|a, b| (*a - *b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-300));
    hs
}

/// ρ(monodromy) at `hs`, at the freeze instant `freeze_time_s` (in parallel, in order);
/// returns the points and notes for the values that failed.
fn spectral_radii(
    setup: &SimSetup,
    hs: &[f64],
    freeze_time_s: Option<f64>,
    pb: &ProgressBar,
) -> (Vec<SpectralPoint>, Vec<String>) {
    let opts = MonodromyOptions {
        freeze_time_s,
        ..MonodromyOptions::default()
    };
    let results: Vec<_> = hs
        .par_iter()
        .map(|&h| {
            let r = monodromy(setup, h, &opts);
            pb.inc(1);
            (h, r)
        })
        .collect();
    let mut points = Vec::new();
    let mut failed = Vec::new();
    for (h, r) in results {
        match r {
            Ok(m) if m.spectral_radius.is_finite() => points.push(SpectralPoint {
                h0_m_per_n: h,
                spectral_radius: m.spectral_radius,
            }),
            Ok(_) => failed.push(format!("{h:.4e} m/N (non-finite)")),
            Err(e) => failed.push(format!("{h:.4e} m/N ({e})")),
        }
    }
    let notes = if failed.is_empty() {
        Vec::new()
    } else {
        vec![format!(
            "The spectral radius could not be computed at H0 = {}.",
            failed.join(", ")
        )]
    };
    (points, notes)
}

/// ρ_max against k_e for each requested H0: the sampled-data grid's instants and friction nodes
/// at [`settings::REPORT_STIFFNESS_NODES`] geometric stiffnesses spanning the certificate's range
/// widened [`settings::REPORT_STIFFNESS_SPAN`]-fold each way; returns the curves and a note for
/// the H0 values that could not be analysed.
fn rho_against_stiffness(setup: &SimSetup, cert: &Certificate) -> (Vec<StiffnessCurve>, Vec<String>) {
    let Some((sd, grid)) = cert.sampled.as_ref().and_then(|sd| Some((sd, sd.grid.as_ref()?))) else {
        return (Vec::new(), Vec::new());
    };
    let [lo, hi] = sd.stiffness_range_n_per_m;
    let (k0, k1) = (
        lo / settings::REPORT_STIFFNESS_SPAN,
        hi * settings::REPORT_STIFFNESS_SPAN,
    );
    let n = settings::REPORT_STIFFNESS_NODES;
    let ks: Vec<f64> = (0..n).map(|i| k0 * (k1 / k0).powf(i as f64 / (n - 1) as f64)).collect();
    let sweep = PathGrid {
        freeze_times_s: grid.freeze_times_s.clone(),
        stiffnesses_n_per_m: ks.clone(),
        friction_coefficients: grid.friction_coefficients.clone(),
    };
    let analysis = PathAnalysis::new(setup, sweep, &MonodromyOptions::default());
    let mut curves = Vec::new();
    let mut failed = Vec::new();
    for r in &cert.h0.requested {
        match analysis.radii(r.h0_m_per_n) {
            Ok(radii) => {
                let points = ks
                    .iter()
                    .filter_map(|&k| {
                        let at_k = radii.cells.iter().filter(|c| c.stiffness_n_per_m == k);
                        // A failed cell leaves its stiffness out rather than drawing ρ = ∞.
                        at_k.map(|c| c.spectral_radius.filter(|r| r.is_finite()))
                            .try_fold(0.0, |m: f64, r| r.map(|r| m.max(r)))
                            .map(|m| (k, m))
                    })
                    .collect();
                curves.push(StiffnessCurve {
                    h0_m_per_n: r.h0_m_per_n,
                    points,
                });
            }
            Err(e) => failed.push(format!("{:.4e} m/N ({e})", r.h0_m_per_n)),
        }
    }
    let notes = if failed.is_empty() {
        Vec::new()
    } else {
        vec![format!(
            "ρ against the wall stiffness could not be computed at H0 = {}.",
            failed.join(", ")
        )]
    };
    (curves, notes)
}

/// A note on the simulation settings of a run.
fn settings_note(run: &SimRun) -> String {
    let o = &run.options;
    let e = &run.environment;
    let g = o.gravity_world_m_per_s2;
    let lowpass = o
        .sensor_lowpass_hz
        .map(|f| format!("{f} Hz sensor low-pass"))
        .unwrap_or_else(|| "no sensor filter".into());
    format!(
        "Simulated with the study's settings: controller period T = {} s (zero-order hold), RK4 step {} s, {lowpass}, computation delay {} s, gravity [{}, {}, {}] m/s², wall k_e = {} N/m, damping {} N·s/m, μ = {}.",
        o.controller_period_s,
        o.integration_step_s,
        o.torque_delay_s,
        g[0],
        g[1],
        g[2],
        e.stiffness_n_per_m,
        e.damping_n_s_per_m,
        e.friction_coefficient
    )
}

/// Writes the report of an existing certificate (e.g. from `certify`): runs the validation
/// when `opts` ask for it and the certificate has no `validation` section yet. When it has one,
/// `runs` are the simulations that section summarises (as [`validate`] returned them, for the
/// time series of figures 1–3); without them they are simulated again (deterministic, so the
/// same runs).
pub fn report_certificate(
    scenario: &Scenario,
    pc: &PathCertificate,
    mut cert: Certificate,
    runs: Option<Vec<SimRun>>,
    opts: &ReportOptions,
    out_dir: &Path,
) -> Result<GeneratedReport, ReportError> {
    let mut skipped = None;
    let want = match opts.validation {
        ValidationMode::Skip => {
            skipped = Some("validation was turned off for this report (--no-validate)".to_string());
            false
        }
        ValidationMode::IfConfigured => match (
            scenario.study().environment.is_some(),
            scenario.study().simulation.is_some(),
        ) {
            (false, false) => {
                skipped = Some(
                    "the study has no `environment` and `simulation` sections, so there is no contact model to simulate"
                        .to_string(),
                );
                false
            }
            _ => true,
        },
    };
    let mut data = None;
    if want {
        let setup = sim_setup(scenario)?;
        let pb = bar(opts.progress, 2 + 20);
        pb.set_message("closed-loop simulations and the stability boundary");
        let runs = match (&cert.validation, runs) {
            (Some(v), Some(runs)) if runs.len() == v.runs.len() => runs,
            (Some(v), _) => {
                let hs: Vec<f64> = v.runs.iter().map(|r| r.h0_m_per_n).collect();
                hs.par_iter().map(|&h| simulate(&setup, h)).collect()
            }
            (None, _) => {
                let (v, runs) = validate(scenario, &cert)?;
                cert.validation = Some(v);
                runs
            }
        };
        pb.inc(2);
        let bd = cert.validation.as_ref().and_then(|v| v.boundary.as_ref());
        let grid = spectral_grid(
            &cert,
            bd.and_then(|b| b.spectral.estimate_m_per_n()),
            opts.spectral_grid_points,
        );
        pb.set_length(2 + grid.len() as u64);
        pb.set_message("spectral radius of the sampled loop in H0");
        let (spectral_radius, mut notes) = spectral_radii(&setup, &grid, bd.map(|b| b.freeze_time_s), &pb);
        pb.set_message("spectral radius along the path against the wall stiffness");
        let (rho_against_stiffness, stiffness_notes) = rho_against_stiffness(&setup, &cert);
        notes.extend(stiffness_notes);
        pb.set_message("the stability chart of the study's sweep");
        let sweep = (scenario.study().sweep.as_ref())
            .map(|grid| {
                let request = SweepRequest {
                    grid: grid.clone(),
                    sampled: SampledPolicy::Auto,
                    freeze_time_s: None,
                    progress: false,
                };
                crate::sweep::run(scenario, &request)
            })
            .transpose()?;
        pb.finish_and_clear();
        if let Some(r) = runs.first() {
            notes.insert(0, settings_note(r));
        }
        if let Some(e) = cert.validation.as_ref().and_then(|v| v.boundary_error.as_ref()) {
            notes.push(format!("The stability boundary could not be computed: {e}."));
        }
        data = Some(ValidationData {
            runs,
            actual_path: None,
            boundary: None,
            spectral_radius,
            rho_against_stiffness,
            sweep,
            notes,
        });
    } else if let Some(why) = &skipped {
        data = Some(ValidationData {
            notes: vec![format!("Validation was not run: {why}.")],
            ..Default::default()
        });
    }
    let pb = bar(opts.progress, 1);
    pb.set_message("drawing the figures and writing the report");
    let input = ReportInput {
        scenario,
        certificate: &cert,
        path: pc,
        validation: data.as_ref(),
        paper: opts.paper.as_ref(),
        command: opts.command.as_deref(),
    };
    let files = super::document::write_report(&input, out_dir)?;
    pb.finish_and_clear();
    Ok(GeneratedReport {
        files,
        validated: cert.validation.is_some(),
        certificate: cert,
        validation_skipped: skipped,
    })
}
