//! The certificate report (`index.html`, `report.md`, `certificate.json` and the figures):
//! [`write_report`] builds one [`Document`] from a [`ReportInput`] and renders it twice, as
//! self-contained HTML ([`super::html`]) and as Markdown ([`super::markdown`]).
//!
//! Every number the report quotes from the certificate is taken from the certificate's JSON
//! serialisation (the same bytes as `certificate.json`) by JSON pointer and carried as an
//! [`Inline::Cert`], so the HTML can state, per number, where it comes from
//! (`data-cert="/h0/max_certified"`) and its exact value (`data-value`, the JSON text).

use super::plots::{
    self, Band, BandRow, ForcePanel, ForcePlot, Level, MapPlot, MarginPlot, PathPlot, Plot, SigmaPlot, StabilityPlot,
    Trace, WallLine, colour,
};
use super::workspace::{MapKind, WorkspaceMap, workspace_map};
use crate::analysis::certificate::Certificate;
use crate::analysis::certify::{PathCertificate, Sample};
use crate::analysis::metrics::evaluate;
use crate::kinematics::Jacobian;
use crate::output::atomic_write;
use crate::sim::monodromy::StabilityBoundary;
use crate::sim::{Environment, SimRun, Verdict, force_reduction};
use crate::spec::Study;
use rayon::prelude::*;
use serde_json::Value;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Cells along each axis of the workspace map (figure 5).
pub const MAP_CELLS: usize = 220;

/// Everything the report shows. The lead fills it; `validation` and `paper` are optional.
#[derive(Debug, Clone, Copy)]
pub struct ReportInput<'a> {
    /// The study (robot, gains, task, trajectory, compensator, input hashes).
    pub study: &'a Study,
    /// The certificate of the study's main trajectory (written as `certificate.json`).
    pub certificate: &'a Certificate,
    /// The path certificate it was built from (samples and segment bounds).
    pub path: &'a PathCertificate,
    /// Closed-loop validation, when it was run.
    pub validation: Option<&'a ValidationData>,
    /// Published figures to compare with (table 7), e.g. [`PaperComparison::kazerouni_kim_umn`].
    pub paper: Option<&'a PaperComparison>,
    /// The command that regenerates this report (shown in the report).
    pub command: Option<&'a str>,
}

/// Closed-loop validation data for the figures: the runs' time series and what the certificate's
/// `validation` section (if any) does not hold. Verdicts, force reductions and the boundary are
/// quoted from the certificate when it carries a `validation` section.
#[derive(Debug, Clone, Default)]
pub struct ValidationData {
    /// Simulation runs, one per H0 (any order).
    pub runs: Vec<SimRun>,
    /// A path certificate along the actual (simulated) path; when absent, the report evaluates
    /// σ(S) at the simulated configurations of the run of the proposed H0 (or the first run).
    pub actual_path: Option<PathCertificate>,
    /// The stability boundary in H0 (simulation and spectral brackets); when absent, the
    /// certificate's `validation.boundary` is used.
    pub boundary: Option<StabilityBoundary>,
    /// Spectral radius of the monodromy matrix at several H0.
    pub spectral_radius: Vec<SpectralPoint>,
    /// Free-text notes shown with the validation (model options, caveats).
    pub notes: Vec<String>,
}

/// ρ(monodromy) at one H0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpectralPoint {
    /// H0 (m/N).
    pub h0_m_per_n: f64,
    /// Spectral radius ρ of the one-period map.
    pub spectral_radius: f64,
}

/// A paper's published figures for the same study (table 7).
#[derive(Debug, Clone, PartialEq)]
pub struct PaperComparison {
    /// Citation.
    pub source: String,
    /// The published band of the singular values of S along the path (m/N).
    pub sigma_band_m_per_n: [f64; 2],
    /// Published relative reductions of the contact force against H0 = 0: (H0 m/N, fraction).
    pub force_reductions: Vec<(f64, f64)>,
    /// Published outcomes: (H0 m/N, verdict).
    pub outcomes: Vec<(f64, Verdict)>,
    /// Why the σ band may differ.
    pub sigma_note: String,
    /// Why the force reductions may differ.
    pub force_note: String,
    /// Why the outcomes may differ.
    pub outcome_note: String,
}

impl PaperComparison {
    /// Kazerouni & Kim, Part II, the UMN direct-drive arm (study `specs/umn`): σ band
    /// 0.00032–0.0021 m/N, force reductions about 20 % (H0 = 0.0003) and 30 % (0.0005) against
    /// H0 = 0, outcomes stable, stable, stable, unstable for H0 = 0, 0.0003, 0.0005, 0.0015.
    pub fn kazerouni_kim_umn() -> Self {
        Self {
            source: "Kazerouni & Kim, Stability of the Robot Compliant Motion Control, Part II (UMN direct-drive arm)"
                .into(),
            sigma_band_m_per_n: [0.00032, 0.0021],
            force_reductions: vec![(0.0003, 0.20), (0.0005, 0.30)],
            outcomes: vec![
                (0.0, Verdict::Stable),
                (0.0003, Verdict::Stable),
                (0.0005, Verdict::Stable),
                (0.0015, Verdict::Unstable),
            ],
            sigma_note: "The paper gives gains, path and wall but no link lengths or masses: specs/umn/robot.json \
                         chooses them, calibrated to this band, so agreement here is by construction, not a prediction."
                .into(),
            force_note: "robot.json's geometry was also calibrated to the paper's static force reductions; gaincert \
                         reports the mean normal force over the H0 = 0 run's steady sliding window, the paper's \
                         figures are read from its force plots (\"about\")."
                .into(),
            outcome_note: "The paper's outcomes are experiments (Figs. 5–8); gaincert gives the eq. (19) certificate, \
                           which is sufficient only, and the verdict of its simulated model."
                .into(),
        }
    }
}

/// The files a report consists of.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportFiles {
    /// The self-contained HTML report.
    pub index_html: PathBuf,
    /// The Markdown report (figures referenced beside it).
    pub report_md: PathBuf,
    /// The certificate.
    pub certificate_json: PathBuf,
    /// Figure files: (SVG, PNG) per figure, in figure order.
    pub figures: Vec<(PathBuf, PathBuf)>,
}

/// Why a report could not be written.
#[derive(Debug, Error)]
pub enum ReportError {
    /// A file could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A figure could not be drawn.
    #[error("figure {figure}: {message}")]
    Plot {
        /// Figure number.
        figure: usize,
        /// What failed.
        message: String,
    },
    /// The inputs do not belong together (e.g. a certificate of another study).
    #[error("report inputs: {0}")]
    Inputs(String),
    /// The certificate could not be serialised.
    #[error("certificate JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// Bad input: the study cannot be simulated as written (the message names file and field).
    #[error(transparent)]
    Input(#[from] crate::spec::InputError),
}

// ---------------------------------------------------------------------------------------------
// The document model shared by the HTML and Markdown renderers.

/// Emphasis of a badge, a callout or a number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tone {
    /// Certified, stable.
    Good,
    /// Not certified, unstable.
    Bad,
    /// Attention (not run, inconclusive).
    Warn,
    /// Plain.
    Neutral,
}

/// A value quoted from the certificate.
#[derive(Debug, Clone, PartialEq)]
pub struct CertRef {
    /// JSON pointer into the certificate (`/h0/max_certified`).
    pub pointer: String,
    /// The value's JSON text, exactly as in `certificate.json`.
    pub json: String,
    /// How it is shown.
    pub text: String,
    /// Format tag: `sci3` (3 decimals of scientific mantissa), `fix<d>`, `pct<d>` (percent with
    /// d decimals), `int`, `bool`, `str`, `hash` (a digest string).
    pub format: String,
    /// Emphasis (booleans that are a good or a bad sign).
    pub tone: Option<Tone>,
}

/// Inline content.
#[derive(Debug, Clone, PartialEq)]
pub enum Inline {
    /// Plain text.
    Text(String),
    /// Bold text.
    Strong(String),
    /// Code / file names.
    Code(String),
    /// A number from the certificate.
    Cert(CertRef),
    /// A coloured label.
    Badge(Tone, String),
    /// A link within the document or to a file beside it.
    Link(String, String),
}

/// Block content.
#[derive(Debug, Clone, PartialEq)]
pub enum Block {
    /// A section heading (level 2 or 3) with an anchor id.
    Heading(u8, String, String),
    /// A paragraph.
    Para(Vec<Inline>),
    /// A highlighted box.
    Callout(Tone, Vec<Vec<Inline>>),
    /// A two-column key/value table.
    Facts(Vec<(String, Vec<Inline>)>),
    /// A table: id, header, rows.
    Table(String, Vec<String>, Vec<Vec<Vec<Inline>>>),
    /// A figure (index into [`Document::figures`]).
    Figure(usize),
    /// A bulleted list.
    List(Vec<Vec<Inline>>),
    /// A command line.
    Code(String),
}

/// A figure of the document.
#[derive(Debug, Clone)]
pub struct FigureDoc {
    /// Number (1–6).
    pub number: usize,
    /// Anchor id (`fig-1`).
    pub id: String,
    /// File stem of the SVG/PNG beside `report.md`.
    pub stem: String,
    /// Title.
    pub title: String,
    /// Caption.
    pub caption: Vec<Inline>,
    /// SVG document.
    pub svg: String,
    /// PNG bytes.
    pub png: Vec<u8>,
}

/// The report as a document.
#[derive(Debug, Clone)]
pub struct Document {
    /// Title.
    pub title: String,
    /// Line under the title.
    pub subtitle: Vec<Inline>,
    /// Content.
    pub blocks: Vec<Block>,
    /// Figures.
    pub figures: Vec<FigureDoc>,
}

/// Inline shorthands.
fn t(s: impl Into<String>) -> Inline {
    Inline::Text(s.into())
}
fn b(s: impl Into<String>) -> Inline {
    Inline::Strong(s.into())
}
fn code(s: impl Into<String>) -> Inline {
    Inline::Code(s.into())
}

/// The certificate as JSON, for quoting.
struct Quote {
    v: Value,
}

impl Quote {
    fn get(&self, ptr: &str) -> &Value {
        self.v.pointer(ptr).unwrap_or(&Value::Null)
    }
    fn f(&self, ptr: &str) -> f64 {
        self.get(ptr).as_f64().unwrap_or(f64::NAN)
    }
    fn bool(&self, ptr: &str) -> bool {
        self.get(ptr).as_bool().unwrap_or(false)
    }
    fn cert(&self, ptr: &str, format: &str, text: String) -> Inline {
        Inline::Cert(CertRef {
            pointer: ptr.into(),
            json: self.get(ptr).to_string(),
            text,
            format: format.into(),
            tone: None,
        })
    }
    /// Scientific notation, 4 significant digits (exact zero as `0`).
    fn sci(&self, ptr: &str) -> Inline {
        let v = self.f(ptr);
        self.cert(ptr, "sci3", if v == 0.0 { "0".into() } else { format!("{v:.3e}") })
    }
    /// Fixed decimals.
    fn fix(&self, ptr: &str, d: usize) -> Inline {
        let v = self.f(ptr);
        self.cert(ptr, &format!("fix{d}"), format!("{v:.d$}"))
    }
    /// Percent.
    fn pct(&self, ptr: &str, d: usize) -> Inline {
        let v = self.f(ptr) * 100.0;
        self.cert(ptr, &format!("pct{d}"), format!("{v:.d$} %"))
    }
    /// An integer.
    fn int(&self, ptr: &str) -> Inline {
        let v = self.get(ptr).as_u64().unwrap_or(0);
        self.cert(ptr, "int", v.to_string())
    }
    /// A digest (shown in a monospace font).
    fn hash(&self, ptr: &str) -> Inline {
        let v = self.get(ptr).as_str().unwrap_or("").to_string();
        self.cert(ptr, "hash", v)
    }
    /// A string.
    fn str(&self, ptr: &str) -> Inline {
        let v = self.get(ptr).as_str().unwrap_or("").to_string();
        self.cert(ptr, "str", v)
    }
    /// A simulation verdict (`stable`, `unstable`, `inconclusive`), toned.
    fn verdict(&self, ptr: &str) -> Inline {
        let v = self.get(ptr).as_str().unwrap_or("").to_string();
        let tone = match v.as_str() {
            "stable" => Tone::Good,
            "unstable" => Tone::Bad,
            _ => Tone::Warn,
        };
        Inline::Cert(CertRef {
            pointer: ptr.into(),
            json: self.get(ptr).to_string(),
            text: v,
            format: "str".into(),
            tone: Some(tone),
        })
    }
    /// A boolean shown as one of two words; `true` is good news unless the pointer is a
    /// warning flag (`near_singular`).
    fn yes_no(&self, ptr: &str, yes: &str, no: &str) -> Inline {
        let v = self.bool(ptr);
        let good = if ptr.ends_with("near_singular") { !v } else { v };
        let bad = if ptr.ends_with("converged") {
            Tone::Warn
        } else {
            Tone::Bad
        };
        Inline::Cert(CertRef {
            pointer: ptr.into(),
            json: self.get(ptr).to_string(),
            text: if v { yes } else { no }.to_string(),
            format: "bool".into(),
            tone: Some(if good { Tone::Good } else { bad }),
        })
    }
}

/// Compact H0 text: the value as written in the study (shortest round-trip form), or 4
/// significant digits for computed values such as the largest certified H0.
fn h0_text(h: f64) -> String {
    let s = format!("{h}");
    if s.len() <= 8 { s } else { format!("{h:.3e}") }
}

fn same_h0(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1e-300)
}

/// Index of the certificate's validation run at `h0`.
fn cert_run(cert: &Certificate, h0: f64) -> Option<usize> {
    cert.validation
        .as_ref()?
        .runs
        .iter()
        .position(|r| same_h0(r.h0_m_per_n, h0))
}

fn verdict_word(v: Verdict) -> &'static str {
    match v {
        Verdict::Stable => "stable",
        Verdict::Unstable => "unstable",
        Verdict::Inconclusive => "inconclusive",
    }
}

fn verdict_tone(v: Verdict) -> Tone {
    match v {
        Verdict::Stable => Tone::Good,
        Verdict::Unstable => Tone::Bad,
        Verdict::Inconclusive => Tone::Warn,
    }
}

fn verdict_rgb(v: Verdict) -> plotters::style::RGBColor {
    match v {
        Verdict::Stable => colour::GOOD,
        Verdict::Unstable => colour::BAD,
        Verdict::Inconclusive => colour::AMBER,
    }
}

fn reason_text(r: crate::sim::VerdictReason) -> &'static str {
    use crate::sim::VerdictReason as R;
    match r {
        R::SteadyContact => "steady contact",
        R::DecayingOscillation => "decaying oscillation",
        R::ContactLoss => "contact loss",
        R::GrowingOscillation => "growing oscillation",
        R::Divergent => "divergent",
        R::NoContact => "no contact",
        R::NoSteadyWindow => "no steady window",
    }
}

/// The run with H0 equal to `h0` (to 1e-12 relative).
fn run_at(v: Option<&ValidationData>, h0: f64) -> Option<&SimRun> {
    v?.runs.iter().find(|r| same_h0(r.h0_m_per_n, h0))
}

/// σ(S) at the simulated configurations of a run (parallel, order kept).
pub fn actual_path_samples(study: &Study, run: &SimRun) -> Vec<Sample> {
    let chain = &study.chain;
    let prob = study.problem();
    let n = run.series.dof;
    if n != chain.dof() {
        return Vec::new();
    }
    crate::with_task_dim!(prob.task, M => {
        let proj = prob.projector::<M>();
        (0..run.series.len())
            .into_par_iter()
            .map_init(Jacobian::default, |jac, k| Sample {
                t_s: run.series.t_s[k],
                m: evaluate::<M>(chain, &prob, &proj, run.series.q_at(k), jac),
            })
            .collect()
    })
}

/// The study's contact environment: from the runs, else from the study's `environment` section.
fn environment(input: &ReportInput) -> Option<Environment> {
    input
        .validation
        .and_then(|v| v.runs.first())
        .map(|r| r.environment)
        .or(input.study.environment)
}

/// Plot axes for tip paths: (horizontal, vertical) world axes.
fn path_axes(input: &ReportInput, env: Option<&Environment>) -> (usize, usize) {
    if input.study.task == crate::kinematics::TaskSpace::PlanarXy {
        // Horizontal: the axis along which the path extends most.
        let ext = extents(input.path);
        return if ext[1] > ext[0] { (1, 0) } else { (0, 1) };
    }
    let ext = extents(input.path);
    let mut order = [0usize, 1, 2];
    order.sort_by(|a, b| ext[*b].total_cmp(&ext[*a]));
    let h = order[0];
    let v = match env {
        Some(e) => {
            let n = [e.normal_world.x, e.normal_world.y, e.normal_world.z];
            (0..3)
                .filter(|&k| k != h)
                .max_by(|a, b| n[*a].abs().total_cmp(&n[*b].abs()))
                .unwrap_or(order[1])
        }
        None => order[1],
    };
    (h, v)
}

fn extents(pc: &PathCertificate) -> [f64; 3] {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for s in &pc.samples {
        for k in 0..3 {
            lo[k] = lo[k].min(s.m.world_tip_m[k]);
            hi[k] = hi[k].max(s.m.world_tip_m[k]);
        }
    }
    [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]]
}

const AXIS: [&str; 3] = ["x", "y", "z"];

/// The wall as a line in the plot plane spanned by world axes h, v (the third coordinate at the
/// path's mean): the tip is inside where n·p < n·p0 + contact radius.
fn wall_line(env: &Environment, h: usize, v: usize, pc: &PathCertificate) -> Option<WallLine> {
    let n = [env.normal_world.x, env.normal_world.y, env.normal_world.z];
    let p0 = [env.point_world_m.x, env.point_world_m.y, env.point_world_m.z];
    let o = 3 - h - v;
    let mean_o = pc.samples.iter().map(|s| s.m.world_tip_m[o]).sum::<f64>() / pc.samples.len().max(1) as f64;
    let a = (n[h], n[v]);
    if a.0.hypot(a.1) < 1e-9 {
        return None;
    }
    let c = n[0] * p0[0] + n[1] * p0[1] + n[2] * p0[2] + env.contact_radius_m - n[o] * mean_o;
    let label = if n[o].abs() < 1e-12 && (a.0.abs() < 1e-12 || a.1.abs() < 1e-12) {
        let (k, s) = if a.0.abs() > a.1.abs() { (h, a.0) } else { (v, a.1) };
        format!("wall surface ({} = {} m)", AXIS[k], c / s)
    } else {
        "wall surface".to_string()
    };
    Some(WallLine { a, c, label })
}

/// Index of the requested H0 in the study's list (proposed first), for its colour.
/// Colour index of an H0: its position in the study's list (proposed first), then the other
/// simulated H0 values in increasing order.
fn h0_index(cert: &Certificate, val: Option<&ValidationData>, h0: f64) -> usize {
    if let Some(i) = cert.h0.requested.iter().position(|r| same_h0(r.h0_m_per_n, h0)) {
        return i;
    }
    let mut extra: Vec<f64> = val
        .map(|v| v.runs.iter().map(|r| r.h0_m_per_n).collect())
        .unwrap_or_default();
    extra.retain(|h| !cert.h0.requested.iter().any(|r| same_h0(r.h0_m_per_n, *h)));
    extra.sort_by(f64::total_cmp);
    cert.h0.requested.len() + extra.iter().position(|h| same_h0(*h, h0)).unwrap_or(0)
}

fn fig_err(figure: usize) -> impl Fn(String) -> ReportError {
    move |message| ReportError::Plot { figure, message }
}

/// Builds the document (figures rendered; `tmp_dir` receives temporary PNG files).
pub fn build_document(input: &ReportInput, tmp_dir: &Path) -> Result<Document, ReportError> {
    let study = input.study;
    let cert = input.certificate;
    if cert.study != study.name {
        return Err(ReportError::Inputs(format!(
            "the certificate is of study {:?}, the study is {:?}",
            cert.study, study.name
        )));
    }
    if input.path.samples.is_empty() || input.path.segments.len() + 1 != input.path.samples.len() {
        return Err(ReportError::Inputs(
            "the path certificate has no samples or its segments do not join them".into(),
        ));
    }
    let q = Quote {
        v: serde_json::to_value(cert)?,
    };
    // Validation data without runs or a boundary carries only notes (why it was not run).
    let val = input.validation.filter(|v| !v.runs.is_empty() || v.boundary.is_some());
    let proposed = cert.h0.proposed;
    let env = environment(input);
    let mut blocks = Vec::new();
    let mut figures = Vec::new();

    // --- Verdict -------------------------------------------------------------------------
    blocks.push(Block::Heading(2, "verdict".into(), "Verdict".into()));
    let pass = cert.verdict.proposed_certified;
    let mut headline = vec![vec![q.str("/verdict/message")]];
    headline.push(vec![
        t("Largest certified H0: "),
        q.sci("/h0/max_certified"),
        t(" m/N by eq. (19), "),
        q.sci("/h0/max_certified_structured"),
        t(" m/N by the structured bound. Guaranteed distance to a singularity ≥ "),
        q.sci("/singularity/margin_rad"),
        t(" rad."),
    ]);
    headline.push(validation_headline(input));
    // A certified H0 that simulated unstable makes the verdict box red too: the certificate
    // holds for the continuous-time model, but the validation contradicts it.
    let counterexample = counterexample_h0(cert, val);
    let tone = if pass && counterexample.is_empty() {
        Tone::Good
    } else {
        Tone::Bad
    };
    blocks.push(Block::Callout(tone, headline));
    let comp_dirs: Vec<String> = cert
        .structured
        .directions
        .iter()
        .map(|d| format!("[{}]", d.iter().map(|x| format!("{x}")).collect::<Vec<_>>().join(", ")))
        .collect();
    let mut facts = vec![
        (
            "Proposed compensator gain".to_string(),
            vec![
                t("H0 = "),
                q.sci("/h0/proposed"),
                t(" m/N: eq. (19) "),
                q.yes_no("/h0/requested/0/certified", "certified", "NOT certified"),
                t(", structured bound "),
                q.yes_no("/h0/requested/0/certified_structured", "certified", "NOT certified"),
            ],
        ),
        (
            "Largest certified H0, eq. (19)".to_string(),
            vec![
                q.sci("/h0/max_certified"),
                t(
                    " m/N: the certified lower bound of inf σmin(S) over the whole trajectory; every H0 below it is certified",
                ),
            ],
        ),
        (
            "Largest certified H0, structured bound".to_string(),
            vec![
                q.sci("/h0/max_certified_structured"),
                t(format!(
                    " m/N: H0·sup‖S⁻¹N‖ < 1 for a compensator acting only along N = {} (task coordinates; gaincert's extension, sup ‖S⁻¹N‖ ≤ ",
                    comp_dirs.join(", ")
                )),
                q.sci("/structured/sup_gain_n_per_m_upper_bound"),
                t(" N/m)"),
            ],
        ),
        (
            "σ(S) along the trajectory".to_string(),
            vec![
                t("inf σmin(S) = "),
                q.sci("/sensitivity/inf_sigma_min_s"),
                t(" m/N at the samples (t = "),
                q.fix("/sensitivity/argmin/t", 4),
                t(" s), certified ≥ "),
                q.sci("/sensitivity/inf_sigma_min_s_lower_bound"),
                t(" m/N (gap "),
                q.pct("/sensitivity/gap_relative", 3),
                t("); sup σmax(S) = "),
                q.sci("/sensitivity/sup_sigma_max_s"),
                t(" m/N, certified ≤ "),
                q.sci("/sensitivity/sup_sigma_max_s_upper_bound"),
                t(" m/N"),
            ],
        ),
        (
            "Guaranteed joint-space radius".to_string(),
            vec![
                q.sci("/h0/requested/0/radius_rad"),
                t(
                    " rad (ℓ∞): every configuration this close to the trajectory still satisfies eq. (19) for the proposed H0",
                ),
            ],
        ),
        (
            "Singular margins".to_string(),
            vec![
                t("min σmin(J) = "),
                q.sci("/singularity/min_sigma_min_j"),
                t(" m/rad at t = "),
                q.fix("/singularity/min_sigma_min_j_at/t", 4),
                t(" s (certified ≥ "),
                q.sci("/singularity/min_sigma_min_j_lower_bound"),
                t("); min manipulability "),
                q.sci("/singularity/min_manipulability"),
                t("; guaranteed distance to a singular configuration ≥ "),
                q.sci("/singularity/margin_rad"),
                t(" rad: "),
                q.yes_no(
                    "/singularity/near_singular",
                    "NEAR SINGULAR (below the flag threshold)",
                    "above the flag threshold",
                ),
                t(" of "),
                q.sci("/singularity/threshold_rad"),
                t(" rad"),
            ],
        ),
    ];
    facts.push(("Validation".to_string(), validation_summary(input, &q)));
    blocks.push(Block::Facts(facts));

    // Requested H0 table.
    let mut header: Vec<String> = [
        "H0 (m/N)",
        "role",
        "eq. (19)",
        "margin (m/N)",
        "structured",
        "margin (m/N)",
        "radius (rad)",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let has_sim = val.is_some() || cert.validation.is_some();
    if has_sim {
        header.push("simulation".into());
    }
    let rho_at = |h: f64| val.and_then(|v| v.spectral_radius.iter().find(|p| same_h0(p.h0_m_per_n, h)));
    let any_rho = cert.h0.requested.iter().any(|r| rho_at(r.h0_m_per_n).is_some());
    if any_rho {
        header.push("ρ (monodromy)".into());
    }
    let mut rows = Vec::new();
    for (i, r) in cert.h0.requested.iter().enumerate() {
        let p = |f: &str| format!("/h0/requested/{i}/{f}");
        let mut row = vec![
            vec![q.sci(&p("h0_m_per_n"))],
            vec![q.str(&p("role"))],
            vec![q.yes_no(&p("certified"), "certified", "not certified")],
            vec![q.sci(&p("margin_m_per_n"))],
            vec![q.yes_no(&p("certified_structured"), "certified", "not certified")],
            vec![q.sci(&p("margin_structured_m_per_n"))],
            vec![q.sci(&p("radius_rad"))],
        ];
        if has_sim {
            row.push(sim_cell(&q, cert, val, r.h0_m_per_n).unwrap_or_else(|| vec![t("not simulated")]));
        }
        if any_rho {
            row.push(match rho_at(r.h0_m_per_n) {
                Some(s) => vec![t(format!("{:.4}", s.spectral_radius))],
                None => vec![t("—")],
            });
        }
        rows.push(row);
    }
    blocks.push(Block::Table("requested".into(), header, rows));

    // --- Inputs --------------------------------------------------------------------------
    blocks.push(Block::Heading(2, "inputs".into(), "Inputs".into()));
    blocks.push(Block::Para(vec![
        t("Every file read, in reading order, with its SHA-256. Combined digest (SHA-256 of the lines "),
        code("sha256  path"),
        t("): "),
        q.hash("/inputs_sha256"),
        t("."),
    ]));
    let rows = (0..cert.inputs.len())
        .map(|i| {
            vec![
                vec![q.str(&format!("/inputs/{i}/path"))],
                vec![q.hash(&format!("/inputs/{i}/sha256"))],
            ]
        })
        .collect();
    blocks.push(Block::Table(
        "inputs-table".into(),
        vec!["file".into(), "SHA-256".into()],
        rows,
    ));
    let traj = &cert.trajectory;
    let mut tr = vec![
        t("Robot "),
        q.str("/robot/name"),
        t(format!(
            " ({} joints: {}), base ",
            cert.robot.joints.len(),
            cert.robot.joints.join(", ")
        )),
        q.str("/robot/base_link"),
        t(", tip "),
        q.str("/robot/tip_link"),
        t("; task space "),
        q.str("/task_space"),
        t("; trajectory "),
        q.str("/trajectory/scheme"),
        t(" over ["),
        q.fix("/trajectory/t_start_s", 4),
        t(", "),
        q.fix("/trajectory/t_end_s", 4),
        t("] s"),
    ];
    if traj.cartesian_length_m.is_some() {
        tr.extend([
            t(", tip path length "),
            q.fix("/trajectory/cartesian_length_m", 4),
            t(" m (largest spline deviation from the primitive "),
            q.sci("/trajectory/cartesian_max_tip_deviation_m"),
            t(" m)"),
        ]);
    }
    let gains: Vec<String> = study
        .chain
        .joints
        .iter()
        .zip(study.gains.kp_nm_per_rad.iter().zip(&study.gains.kv_nm_s_per_rad))
        .map(|(j, (kp, kv))| format!("{}: Kp = {kp}, Kv = {kv}", j.name))
        .collect();
    tr.push(t(format!(
        ". Gains (N·m/rad, N·m·s/rad): {}. Compensator H(s) = H0/(τ_h s + 1), τ_h = {} s.",
        gains.join("; "),
        study.compensator.tau_h_s
    )));
    blocks.push(Block::Para(tr));

    // --- Evidence ------------------------------------------------------------------------
    blocks.push(Block::Heading(2, "evidence".into(), "Evidence".into()));

    // Figure 1.
    let (ah, av) = path_axes(input, env.as_ref());
    let pick = |p: &[f64]| (p[ah], p[av]);
    let commanded: Vec<(f64, f64)> = input.path.samples.iter().map(|s| pick(&s.m.world_tip_m)).collect();
    let mut actual = Vec::new();
    if let Some(v) = val {
        let mut runs: Vec<&SimRun> = v.runs.iter().collect();
        runs.sort_by(|a, b| a.h0_m_per_n.total_cmp(&b.h0_m_per_n));
        for r in runs {
            let pts = r.series.tip_world_m.chunks_exact(3).map(pick).collect::<Vec<_>>();
            actual.push(Trace {
                label: format!("actual, H0 = {} m/N", h0_text(r.h0_m_per_n)),
                colour: colour::h0(h0_index(cert, val, r.h0_m_per_n)),
                points: pts,
            });
        }
    }
    let wall = env.as_ref().and_then(|e| wall_line(e, ah, av, input.path));
    let fig1 = PathPlot {
        h_label: format!("world {} (m)", AXIS[ah]),
        v_label: format!("world {} (m)", AXIS[av]),
        commanded,
        actual,
        wall,
        note: val
            .is_none()
            .then(|| "validation not run: commanded path only".to_string()),
    };
    let mut cap1 = vec![t(format!(
        "The tip's commanded path in the world {}{} plane",
        AXIS[ah], AXIS[av]
    ))];
    match (&env, val) {
        (Some(e), _) => cap1.push(t(format!(
            ", the wall (k_e = {} N/m, μ = {}; shaded: inside the wall, where the commanded path penetrates it and the contact force builds up)",
            e.stiffness_n_per_m, e.friction_coefficient
        ))),
        (None, _) => cap1.push(t(" (the study gives no contact environment: no wall drawn)")),
    }
    cap1.push(t(if val.is_some() {
        ", and the actual simulated paths, one per H0 (the paper's Fig. 3). Axes are not to the same scale."
    } else {
        ". Validation not run: no actual path. Axes are not to the same scale."
    }));
    figures.push(figure(1, "path", "End-point path and the wall", cap1, &fig1, tmp_dir)?);
    blocks.push(Block::Heading(
        3,
        "fig-1".into(),
        "1. End-point path and the wall".into(),
    ));
    blocks.push(Block::Figure(0));

    // Figure 2.
    let commanded: Vec<(f64, f64, f64)> = input
        .path
        .samples
        .iter()
        .map(|s| (s.t_s, s.m.sigma_min_s, s.m.sigma_max_s))
        .collect();
    let actual_run = val.and_then(|v| run_at(val, proposed).or(v.runs.first()));
    let actual_samples: Option<(String, Vec<Sample>)> = match (val.and_then(|v| v.actual_path.as_ref()), actual_run) {
        (Some(pc), r) => Some((
            r.map(|r| format!("H0 = {} m/N", h0_text(r.h0_m_per_n)))
                .unwrap_or_else(|| "simulated".into()),
            pc.samples.clone(),
        )),
        (None, Some(r)) => Some((
            format!("H0 = {} m/N", h0_text(r.h0_m_per_n)),
            actual_path_samples(study, r),
        )),
        (None, None) => None,
    };
    let levels: Vec<Level> = cert
        .h0
        .requested
        .iter()
        .enumerate()
        .map(|(i, r)| Level {
            value: r.h0_m_per_n,
            label: format!("H0 = {} m/N ({})", h0_text(r.h0_m_per_n), r.role),
            colour: colour::h0(i),
            strong: i == 0,
        })
        .collect();
    let (imin, smin) = input.path.argmin_sigma_min_s();
    let fig2 = SigmaPlot {
        commanded,
        actual: actual_samples.as_ref().filter(|(_, s)| !s.is_empty()).map(|(l, s)| {
            (
                l.clone(),
                s.iter().map(|s| (s.t_s, s.m.sigma_min_s, s.m.sigma_max_s)).collect(),
            )
        }),
        lower_bound: cert.sensitivity.inf_sigma_min_s_lower_bound,
        upper_bound: cert.sensitivity.sup_sigma_max_s_upper_bound,
        argmin: (input.path.samples[imin].t_s, smin),
        levels,
    };
    let mut cap2 = vec![
        t(
            "The singular values of the Cartesian sensitivity S = J Kp⁻¹ Jᵀ (eq. 14) along the commanded path (the paper's Fig. 4), with the H0 levels: eq. (19) certifies an H0 when the σmin(S) curve stays above its level everywhere. Certified bounds over the whole trajectory: inf σmin(S) ≥ ",
        ),
        q.sci("/sensitivity/inf_sigma_min_s_lower_bound"),
        t(" m/N, sup σmax(S) ≤ "),
        q.sci("/sensitivity/sup_sigma_max_s_upper_bound"),
        t(" m/N. "),
    ];
    cap2.push(t(match &actual_samples {
        Some((l, _)) => format!(
            "The cyan curves are σ(S) at the simulated configurations of the run with {l}: the contact deflects the arm from the commanded path."
        ),
        None => "Validation not run: no actual path.".into(),
    }));
    figures.push(figure(2, "sigma", "σ(S) along the path", cap2, &fig2, tmp_dir)?);
    blocks.push(Block::Heading(
        3,
        "fig-2".into(),
        "2. σmin(S) and σmax(S) along the path".into(),
    ));
    blocks.push(Block::Figure(1));

    // Figure 3.
    blocks.push(Block::Heading(
        3,
        "fig-3".into(),
        "3. Normal contact force for each H0".into(),
    ));
    match val.filter(|v| !v.runs.is_empty()) {
        Some(v) => {
            let mut runs: Vec<&SimRun> = v.runs.iter().collect();
            runs.sort_by(|a, b| a.h0_m_per_n.total_cmp(&b.h0_m_per_n));
            let panels = runs
                .iter()
                .map(|r| {
                    let m = r.metrics();
                    let mean = m.mean_steady_normal_force_n.map(|f| format!(", mean {f:.1} N")).unwrap_or_default();
                    ForcePanel {
                        title: format!(
                            "H0 = {} m/N: {} ({}{})",
                            h0_text(r.h0_m_per_n),
                            verdict_word(r.verdict()).to_uppercase(),
                            reason_text(r.report.reason),
                            mean
                        ),
                        title_colour: verdict_rgb(r.verdict()),
                        colour: colour::h0(h0_index(cert, val, r.h0_m_per_n)),
                        points: r.series.t_s.iter().copied().zip(r.series.normal_force_n.iter().copied()).collect(),
                        steady_s: m.steady_window_s,
                        mean_n: m.mean_steady_normal_force_n,
                    }
                })
                .collect();
            let fig3 = ForcePlot { panels };
            let o = &runs[0].options;
            let mut cap3 = vec![t(format!(
                "Normal contact force f_n at the controller samples (T = {} s, RK4 step {} s), one panel per H0, with the automatic verdict (the paper's Figs. 5–8). ",
                o.controller_period_s, o.integration_step_s
            ))];
            for r in &runs {
                cap3.push(b(format!("H0 = {}: ", h0_text(r.h0_m_per_n))));
                cap3.push(t(format!("{}. ", r.report.explanation)));
            }
            figures.push(figure(3, "force", "Normal contact force for each H0", cap3, &fig3, tmp_dir)?);
            blocks.push(Block::Figure(figures.len() - 1));
        }
        None => blocks.push(Block::Callout(
            Tone::Warn,
            vec![vec![
                b("Validation not run. "),
                t("No closed-loop simulation was supplied to this report, so there is no contact-force record. The certificate does not depend on simulation."),
            ]],
        )),
    }

    // Figure 4.
    let fig4 = stability_plot(cert, val);
    let mut cap4 = vec![
        t("What is known about stability as a function of H0. Eq. (19) certifies every H0 below "),
        q.sci("/h0/max_certified"),
        t(" m/N and the structured bound every H0 below "),
        q.sci("/h0/max_certified_structured"),
        t(" m/N; both are sufficient conditions, so beyond them nothing is concluded (grey). "),
    ];
    match boundary(cert, val) {
        Some((bd, from_cert)) => {
            let p = |f: &str| from_cert.then(|| format!("/validation/boundary/{f}"));
            cap4.extend(bracket_inlines(
                &q,
                "Simulation",
                &bd.simulation,
                p("simulation").as_deref(),
            ));
            let spectral = format!(
                "The spectral radius of the one-period map, linearised at a frozen sliding state (t* = {:.3} s),",
                bd.freeze_time_s
            );
            cap4.extend(bracket_inlines(&q, &spectral, &bd.spectral, p("spectral").as_deref()));
            if let Some(c) = bd.conservatism_simulation {
                cap4.push(t("Ratio certified H0 / simulated boundary: "));
                cap4.push(match p("conservatism_simulation") {
                    Some(ptr) => q.fix(&ptr, 3),
                    None => t(format!("{c:.3}")),
                });
                cap4.push(t(if c > 1.0 {
                    " (above 1: in this model the certificate claims more than the sampled loop delivers). "
                } else {
                    " (below 1: the certificate is conservative by this factor). "
                }));
            }
        }
        None if has_sim => cap4.push(t("No stability boundary search was supplied. ")),
        None => cap4.push(t("Validation not run: no simulated boundary or spectral radius. ")),
    }
    if val.is_some_and(|v| !v.spectral_radius.is_empty()) {
        cap4.push(t(
            "Lower panel: spectral radius ρ of the monodromy matrix of the sampled loop; ρ < 1 is local asymptotic stability.",
        ));
    }
    figures.push(figure(4, "stability", "Stability in H0", cap4, &fig4, tmp_dir)?);
    blocks.push(Block::Heading(
        3,
        "fig-4".into(),
        "4. The stability picture in H0".into(),
    ));
    blocks.push(Block::Figure(figures.len() - 1));

    // Figure 5.
    let map = workspace_map(study, input.path, MAP_CELLS);
    let map_wall = match (&map.kind, env.as_ref()) {
        (MapKind::PlanarDisc { .. }, Some(e)) => wall_line(e, 0, 1, input.path),
        _ => None,
    };
    let fig5 = MapPlot::new(&map, proposed, map_wall);
    let cap5 = map_caption(&map, proposed);
    figures.push(figure(
        5,
        "workspace",
        "Workspace map of σmin(S)",
        cap5,
        &fig5,
        tmp_dir,
    )?);
    blocks.push(Block::Heading(3, "fig-5".into(), "5. Workspace map of σmin(S)".into()));
    blocks.push(Block::Figure(figures.len() - 1));

    // Figure 6.
    let l_inf = input.path.lipschitz.s_inf_norm();
    let pc = input.path;
    let fig6 = MarginPlot {
        h0: proposed,
        margin: pc.samples.iter().map(|s| (s.t_s, s.m.sigma_min_s - proposed)).collect(),
        segments: pc
            .segments
            .iter()
            .zip(pc.samples.windows(2))
            .map(|(g, w)| (w[0].t_s, w[1].t_s, g.lb_sigma_min_s - proposed))
            .collect(),
        radius: pc
            .samples
            .iter()
            .map(|s| {
                (
                    s.t_s,
                    if l_inf > 0.0 {
                        (s.m.sigma_min_s - proposed).max(0.0) / l_inf
                    } else {
                        0.0
                    },
                )
            })
            .collect(),
        certified_radius: cert.h0.requested.first().map_or(0.0, |r| r.radius_rad),
    };
    let cap6 = vec![
        t(format!(
            "Top: the margin σmin(S(t)) − H0 for the proposed H0 = {} m/N at the {} samples of the adaptive refinement, and the certified lower bound on each segment between samples (Weyl's inequality with the Lipschitz constants of σmin(S), Σ_k c_k = {:.4e} m/N per rad); the smallest segment bound is the certified margin ",
            h0_text(proposed),
            pc.samples.len(),
            l_inf
        )),
        q.sci("/h0/requested/0/margin_m_per_n"),
        t(
            " m/N. Bottom: the local joint-space radius max(0, σmin(S(t)) − H0)/Σ_k c_k (ℓ∞, rad) within which eq. (19) still holds around the configuration at t, and the guaranteed radius around the whole trajectory, ",
        ),
        q.sci("/h0/requested/0/radius_rad"),
        t(" rad."),
    ];
    figures.push(figure(
        6,
        "margin",
        "Certificate margin and joint-space radius",
        cap6,
        &fig6,
        tmp_dir,
    )?);
    blocks.push(Block::Heading(
        3,
        "fig-6".into(),
        "6. Certificate margin and joint-space radius along the trajectory".into(),
    ));
    blocks.push(Block::Figure(figures.len() - 1));

    // Table 7.
    blocks.push(Block::Heading(
        3,
        "table-7".into(),
        "7. The paper's figures beside gaincert's".into(),
    ));
    match input.paper {
        Some(p) => blocks.extend(paper_table(p, cert, &q, val)),
        None => blocks.push(Block::Para(vec![t(
            "No published figures are on record for this study: nothing to compare.",
        )])),
    }

    // --- Method --------------------------------------------------------------------------
    blocks.push(Block::Heading(2, "method".into(), "Method and reproduction".into()));
    // JSON pointer tokens escape `~` and `/` (RFC 6901).
    let mut lip = Vec::new();
    for (i, k) in cert.refinement.lipschitz_sigma_s.keys().enumerate() {
        if i > 0 {
            lip.push(t(", "));
        }
        lip.push(t(format!("{k}: ")));
        lip.push(q.sci(&format!(
            "/refinement/lipschitz_sigma_s/{}",
            k.replace('~', "~0").replace('/', "~1")
        )));
    }
    blocks.push(Block::List(vec![
        vec![t("S(θ) = J Kp⁻¹ Jᵀ (eq. 14) with J the task Jacobian; its singular values are its eigenvalues. V = S⁻¹ = J⁻ᵀ Kp J⁻¹ (eq. 18; the paper's eqs. 16–17 print Jᵀ Kp J⁻¹, which is not the inverse of S). sup σmax(V) = "), q.sci("/v/sup_sigma_max_v"), t(" N/m.")],
        vec![t("Small-gain condition (eq. 19): the compensator Δx = H f with ‖H‖∞ = H0 keeps the contact loop stable if H0 < inf σmin(S) over the trajectory. The infimum is bounded from below over the continuous trajectory, not only at samples: between samples the joints move at most v_k Δt (rigorous velocity bounds of the joint spline) and σmin(S) changes at most Σ c_k |Δθ_k| (Weyl's inequality).")],
        vec![
            t("Refinement: "),
            q.int("/refinement/samples"),
            t(" samples in "),
            q.int("/refinement/rounds"),
            t(" rounds, tolerance "),
            q.sci("/refinement/tolerance"),
            t(" (relative gap), "),
            q.yes_no("/refinement/converged", "converged", "NOT converged within the sample budget (the bound holds, its tightness is not reached)"),
            t(". Lipschitz constants c_k of σmin(S) (m/N per rad): "),
        ]
        .into_iter()
        .chain(lip)
        .chain([t(".")])
        .collect(),
        vec![t("Structured bound (gaincert): a compensator acting only along the directions N sees the loop gain H0·‖S⁻¹N‖, so H0·sup‖S⁻¹N‖ < 1 suffices; it certifies at least as much as eq. (19).")],
        vec![t("Figure 5 is evaluated point-wise on a grid: it shows where σmin(S) is small, it is not a certificate between grid points.")],
        vec![
            t("Produced by gaincert "),
            q.str("/tool_version"),
            t(" (certificate schema "),
            q.str("/schema"),
            t("). The files beside this report: "),
            Inline::Link("certificate.json".into(), "certificate.json".into()),
            t(", "),
            Inline::Link("report.md".into(), "report.md".into()),
            t(", and each figure as SVG and PNG."),
        ],
    ]));
    if let Some(cmd) = input.command {
        blocks.push(Block::Para(vec![t("Regenerate this report with:")]));
        blocks.push(Block::Code(cmd.to_string()));
    }

    let title = format!("Gain certificate: {}", cert.study);
    let subtitle = vec![
        t("robot "),
        code(cert.robot.name.clone()),
        t(format!(
            " · task {} · {} · gaincert {}",
            cert.task_space,
            match (pass, counterexample.is_empty()) {
                (true, true) => "proposed H0 certified",
                (true, false) => "proposed H0 certified, but a certified H0 simulated UNSTABLE",
                (false, _) => "proposed H0 NOT certified",
            },
            cert.tool_version
        )),
    ];
    Ok(Document {
        title,
        subtitle,
        blocks,
        figures,
    })
}

/// The simulation verdict at `h0`: quoted from the certificate's validation section when it has
/// the run, else from the supplied runs.
fn sim_cell(q: &Quote, cert: &Certificate, val: Option<&ValidationData>, h0: f64) -> Option<Vec<Inline>> {
    if let Some(i) = cert_run(cert, h0) {
        return Some(vec![q.verdict(&format!("/validation/runs/{i}/verdict"))]);
    }
    let r = run_at(val, h0)?;
    Some(vec![Inline::Badge(
        verdict_tone(r.verdict()),
        verdict_word(r.verdict()).into(),
    )])
}

/// The boundary: supplied, else the certificate's.
fn boundary<'a>(cert: &'a Certificate, val: Option<&'a ValidationData>) -> Option<(&'a StabilityBoundary, bool)> {
    val.and_then(|v| v.boundary.as_ref()).map(|b| (b, false)).or_else(|| {
        cert.validation
            .as_ref()
            .and_then(|v| v.boundary.as_ref())
            .map(|b| (b, true))
    })
}

/// A bracket as text, with numbers quoted from the certificate when it is the certificate's.
fn bracket_inlines(q: &Quote, what: &str, b: &crate::sim::monodromy::Bracket, ptr: Option<&str>) -> Vec<Inline> {
    let num = |field: &str, v: f64| match ptr {
        Some(p) => q.sci(&format!("{p}/{field}")),
        None => t(format!("{v:.3e}")),
    };
    match (b.stable_h0_m_per_n, b.unstable_h0_m_per_n) {
        (Some(s), Some(u)) => vec![
            t(format!("{what} puts the boundary between ")),
            num("stable_h0_m_per_n", s),
            t(" and "),
            num("unstable_h0_m_per_n", u),
            t(" m/N. "),
        ],
        (None, Some(_)) => vec![t(format!("{what} finds H0 = 0 already unstable. "))],
        (Some(s), None) => vec![
            t(format!("{what} finds no instability up to ")),
            num("stable_h0_m_per_n", s),
            t(" m/N. "),
        ],
        (None, None) => vec![t(format!("{what} gives no bracket. "))],
    }
}

fn figure<P: Plot>(
    number: usize,
    name: &str,
    title: &str,
    caption: Vec<Inline>,
    plot: &P,
    tmp_dir: &Path,
) -> Result<FigureDoc, ReportError> {
    let stem = format!("fig{number}-{name}");
    let r = plots::render(plot, tmp_dir, &stem).map_err(fig_err(number))?;
    Ok(FigureDoc {
        number,
        id: format!("fig-{number}"),
        stem,
        title: title.to_string(),
        caption,
        svg: r.svg,
        png: r.png,
    })
}

/// One line on validation for the verdict box.
fn validation_headline(input: &ReportInput) -> Vec<Inline> {
    let cert = input.certificate;
    let runs = sim_verdicts(cert, input.validation);
    if runs.is_empty() {
        return vec![
            Inline::Badge(Tone::Warn, "Validation not run".into()),
            t(": the verdict rests on the certificate alone."),
        ];
    }
    let proposed = runs.iter().find(|r| same_h0(r.0, cert.h0.proposed)).map(|r| r.1);
    let bad: Vec<String> = counterexample_h0(cert, input.validation)
        .into_iter()
        .map(h0_text)
        .collect();
    let mut out = vec![t("Validation: ")];
    match proposed {
        Some(v) => {
            out.push(t("the simulated closed loop at the proposed H0 is "));
            out.push(Inline::Badge(verdict_tone(v), verdict_word(v).into()));
            out.push(t(". "));
        }
        None => out.push(t("the proposed H0 was not simulated. ")),
    }
    if bad.is_empty() {
        out.push(t("No certified H0 simulated unstable."));
    } else {
        out.push(Inline::Badge(Tone::Bad, "counterexample".into()));
        out.push(t(format!(
            ": the certified H0 = {} m/N simulated unstable: eq. (19) is derived in continuous time and does not cover this sampled-data model; see figure 4.",
            bad.join(", ")
        )));
    }
    out
}

/// Certified H0 values (below the largest certified one) that simulated unstable.
fn counterexample_h0(cert: &Certificate, val: Option<&ValidationData>) -> Vec<f64> {
    sim_verdicts(cert, val)
        .into_iter()
        .filter(|r| r.0 < cert.h0.max_certified && r.1 == Verdict::Unstable)
        .map(|r| r.0)
        .collect()
}

/// Simulated verdicts: (H0, verdict, index in the certificate's validation runs), from the
/// certificate's section and the supplied runs, in increasing H0.
fn sim_verdicts(cert: &Certificate, val: Option<&ValidationData>) -> Vec<(f64, Verdict, Option<usize>)> {
    let mut out: Vec<(f64, Verdict, Option<usize>)> = cert
        .validation
        .iter()
        .flat_map(|v| {
            v.runs
                .iter()
                .enumerate()
                .map(|(i, r)| (r.h0_m_per_n, r.verdict, Some(i)))
        })
        .collect();
    for r in val.map(|v| v.runs.as_slice()).unwrap_or_default() {
        if !out.iter().any(|o| same_h0(o.0, r.h0_m_per_n)) {
            out.push((r.h0_m_per_n, r.verdict(), None));
        }
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

/// The validation line of the verdict.
fn validation_summary(input: &ReportInput, q: &Quote) -> Vec<Inline> {
    let cert = input.certificate;
    let val = input.validation;
    let runs = sim_verdicts(cert, val);
    let bd = boundary(cert, val);
    if runs.is_empty() && bd.is_none() {
        let mut out = vec![Inline::Badge(Tone::Warn, "not run".into())];
        match val.filter(|v| !v.notes.is_empty()) {
            Some(v) => out.extend(v.notes.iter().map(|n| t(format!(" {n}")))),
            None => out.push(t(": no closed-loop simulation was supplied to this report.")),
        }
        out.push(t(
            " Figures 1 and 2 show the commanded path only; there is no force record, and figure 4 shows the certified bounds only.",
        ));
        return out;
    }
    let mut out = Vec::new();
    let env = environment(input);
    out.push(t(format!(
        "{} simulated run(s){}: ",
        runs.len(),
        env.map(|e| format!(
            " against a wall of k_e = {} N/m, μ = {}",
            e.stiffness_n_per_m, e.friction_coefficient
        ))
        .unwrap_or_default()
    )));
    for (i, &(h, v, ci)) in runs.iter().enumerate() {
        if i > 0 {
            out.push(t(", "));
        }
        out.push(t(format!("H0 = {} ", h0_text(h))));
        out.push(match ci {
            Some(k) => q.verdict(&format!("/validation/runs/{k}/verdict")),
            None => Inline::Badge(verdict_tone(v), verdict_word(v).into()),
        });
    }
    out.push(t(". "));
    if let Some(&(_, v, _)) = runs.iter().find(|r| same_h0(r.0, cert.h0.proposed)) {
        let agree = match (cert.verdict.proposed_certified, v) {
            (true, Verdict::Stable) => "the simulation agrees with the certificate",
            (true, Verdict::Unstable) => {
                "the simulation CONTRADICTS the certificate (a counterexample: check the model options and the integration step)"
            }
            (false, Verdict::Stable) => {
                "stable in simulation although not certified: eq. (19) is sufficient, not necessary"
            }
            (false, Verdict::Unstable) => "unstable in simulation, as the missing certificate allows",
            (_, Verdict::Inconclusive) => "the simulation is inconclusive",
        };
        out.push(t(format!("For the proposed H0 {agree}. ")));
    }
    if cert.validation.is_some() {
        out.push(q.yes_no(
            "/validation/consistent",
            "every certified H0 simulated stable",
            "a certified H0 simulated UNSTABLE",
        ));
        out.push(t(". "));
    }
    if let Some((b, from_cert)) = bd {
        let p = |f: &str| from_cert.then(|| format!("/validation/boundary/{f}"));
        out.extend(bracket_inlines(
            q,
            "Simulation",
            &b.simulation,
            p("simulation").as_deref(),
        ));
        out.extend(bracket_inlines(
            q,
            "The spectral radius",
            &b.spectral,
            p("spectral").as_deref(),
        ));
    }
    for n in val.map(|v| v.notes.as_slice()).unwrap_or_default() {
        out.push(t(format!("{n} ")));
    }
    out
}

fn stability_plot(cert: &Certificate, val: Option<&ValidationData>) -> StabilityPlot {
    let eq19 = cert.h0.max_certified;
    let st = cert.h0.max_certified_structured;
    let mut x_max = cert
        .h0
        .requested
        .iter()
        .map(|r| r.h0_m_per_n)
        .chain([eq19, st])
        .fold(0.0, f64::max);
    let mut rows = vec![
        BandRow {
            label: "eq. (19): H0 < inf σmin(S)".into(),
            bands: vec![(0.0, eq19, Band::Good), (eq19, f64::INFINITY, Band::Unknown)],
            points: vec![],
            mark: Some((eq19, format!("{eq19:.3e}"))),
        },
        BandRow {
            label: "structured: H0·sup‖S⁻¹N‖ < 1".into(),
            bands: vec![(0.0, st, Band::Good), (st, f64::INFINITY, Band::Unknown)],
            points: vec![],
            mark: Some((st, format!("{st:.3e}"))),
        },
    ];
    let bracket_bands = |b: &crate::sim::monodromy::Bracket| -> Vec<(f64, f64, Band)> {
        match (b.stable_h0_m_per_n, b.unstable_h0_m_per_n) {
            (Some(s), Some(u)) => vec![
                (0.0, s, Band::Good),
                (s, u, Band::Bracket),
                (u, f64::INFINITY, Band::Bad),
            ],
            (None, Some(u)) => vec![(u, f64::INFINITY, Band::Bad)],
            (Some(s), None) => vec![(0.0, s, Band::Good), (s, f64::INFINITY, Band::Unknown)],
            (None, None) => vec![],
        }
    };
    let verdicts = sim_verdicts(cert, val);
    let bd = boundary(cert, val).map(|b| b.0);
    if !verdicts.is_empty() || bd.is_some() {
        rows.push(BandRow {
            label: "simulation verdicts".into(),
            bands: bd.map(|b| bracket_bands(&b.simulation)).unwrap_or_default(),
            points: verdicts
                .iter()
                .map(|&(h, v, _)| {
                    (
                        h,
                        match v {
                            Verdict::Stable => Some(true),
                            Verdict::Unstable => Some(false),
                            Verdict::Inconclusive => None,
                        },
                    )
                })
                .collect(),
            mark: bd
                .and_then(|b| b.simulation.estimate_m_per_n())
                .map(|e| (e, format!("boundary ≈ {e:.3e}"))),
        });
        for &(h, _, _) in &verdicts {
            x_max = x_max.max(h);
        }
    }
    if let Some(b) = bd {
        rows.push(BandRow {
            label: "linearised: ρ(monodromy) < 1".into(),
            bands: bracket_bands(&b.spectral),
            points: vec![],
            mark: b
                .spectral
                .estimate_m_per_n()
                .map(|e| (e, format!("boundary ≈ {e:.3e}"))),
        });
        for x in [
            b.simulation.stable_h0_m_per_n,
            b.simulation.unstable_h0_m_per_n,
            b.spectral.stable_h0_m_per_n,
            b.spectral.unstable_h0_m_per_n,
        ]
        .into_iter()
        .flatten()
        {
            x_max = x_max.max(x);
        }
    }
    let mut rho: Vec<(f64, f64)> = val
        .map(|v| {
            v.spectral_radius
                .iter()
                .filter(|p| p.spectral_radius.is_finite())
                .map(|p| (p.h0_m_per_n, p.spectral_radius))
                .collect()
        })
        .unwrap_or_default();
    rho.sort_by(|a, b| a.0.total_cmp(&b.0));
    for p in &rho {
        x_max = x_max.max(p.0);
    }
    let x_max = if x_max > 0.0 { x_max * 1.12 } else { 1e-3 };
    StabilityPlot {
        rows,
        requested: cert
            .h0
            .requested
            .iter()
            .enumerate()
            .map(|(i, r)| {
                (
                    r.h0_m_per_n,
                    format!("H0 = {} ({})", h0_text(r.h0_m_per_n), r.role),
                    colour::h0(i),
                )
            })
            .collect(),
        rho,
        x_max,
    }
}

fn map_caption(map: &WorkspaceMap, h0: f64) -> Vec<Inline> {
    let frac = map.uncertified_fraction(h0);
    match &map.kind {
        MapKind::PlanarDisc {
            elbow,
            r_min_m,
            r_max_m,
            ..
        } => vec![t(format!(
            "σmin(S) over the reachable disc ({r_min_m:.3} m < r < {r_max_m:.3} m from joint 1), {n}×{n} grid, closed-form IK on the study's elbow branch ({}), with the commanded trajectory (white) and the wall. Washed out (pale red), bounded by the red contour: σmin(S) ≤ H0 = {} m/N, where eq. (19) cannot certify the proposed gain even at a single configuration ({:.1} % of the reachable cells). σmin(S) vanishes at the outstretched and folded boundaries, where J is singular.",
            elbow.name(),
            h0_text(h0),
            100.0 * frac,
            n = map.nx
        ))],
        MapKind::JointSlice { joints, fixed } => {
            let f: Vec<String> = fixed.iter().map(|(n, v)| format!("{n} = {v:.3}")).collect();
            vec![t(format!(
                "σmin(S) on a slice of joint space through the trajectory's argmin configuration: {} and {} varied (the two joints σmin(S) is most sensitive to there), the others held at {} ({n}×{n} grid). The curve is the commanded trajectory projected on these two joints (the other joints move along it too). Washed out (pale red), bounded by the red contour: σmin(S) ≤ H0 = {} m/N ({:.1} % of the slice).",
                joints[0],
                joints[1],
                if f.is_empty() { "—".to_string() } else { f.join(", ") },
                h0_text(h0),
                100.0 * frac,
                n = map.nx
            ))]
        }
    }
}

fn rel_pct(a: f64, b: f64) -> String {
    format!("{:+.1} %", 100.0 * (a - b) / b)
}

/// Table 7: the paper's figures beside gaincert's.
fn paper_table(p: &PaperComparison, cert: &Certificate, q: &Quote, val: Option<&ValidationData>) -> Vec<Block> {
    let mut rows: Vec<Vec<Vec<Inline>>> = Vec::new();
    let [lo, hi] = p.sigma_band_m_per_n;
    let s = &cert.sensitivity;
    rows.push(vec![
        vec![t("σ(S) band along the path (m/N)")],
        vec![t(format!("{lo} – {hi}"))],
        vec![
            q.sci("/sensitivity/inf_sigma_min_s"),
            t(" – "),
            q.sci("/sensitivity/sup_sigma_max_s"),
            t(" (certified: ≥ "),
            q.sci("/sensitivity/inf_sigma_min_s_lower_bound"),
            t(", ≤ "),
            q.sci("/sensitivity/sup_sigma_max_s_upper_bound"),
            t(")"),
        ],
        vec![t(format!(
            "inf σmin {}, sup σmax {} against the paper.",
            rel_pct(s.inf_sigma_min_s, lo),
            rel_pct(s.sup_sigma_max_s, hi)
        ))],
    ]);
    let baseline = run_at(val, 0.0);
    for &(h0, red) in &p.force_reductions {
        // From the certificate's validation section when it has the value, else from the runs.
        let quoted = cert_run(cert, h0).and_then(|i| {
            let v = cert.validation.as_ref()?.runs[i].force_reduction?;
            Some((v, q.pct(&format!("/validation/runs/{i}/force_reduction"), 1)))
        });
        let ours = quoted.or_else(|| match (baseline, run_at(val, h0)) {
            (Some(b0), Some(r)) => force_reduction(b0, r).map(|x| (x, t(format!("{:.1} %", 100.0 * x)))),
            _ => None,
        });
        let unstable = sim_verdicts(cert, val)
            .iter()
            .any(|r| same_h0(r.0, h0) && r.1 == Verdict::Unstable);
        let (cell, diff) = match ours {
            Some((x, shown)) => (
                vec![shown, t(" (simulated)")],
                format!(
                    "{:+.1} percentage points.{}",
                    100.0 * (x - red),
                    if unstable {
                        " The simulated run is unstable (it loses contact): this is the time average of the force over its impacts, not a steady force."
                    } else {
                        ""
                    }
                ),
            ),
            None => (
                vec![t("not simulated")],
                "Needs simulation runs at H0 = 0 and at this H0 (validation not run or incomplete).".to_string(),
            ),
        };
        rows.push(vec![
            vec![t(format!("contact-force reduction, H0 = {} vs H0 = 0", h0_text(h0)))],
            vec![t(format!("about {:.0} %", 100.0 * red))],
            cell,
            vec![t(diff)],
        ]);
    }
    for &(h0, paper_v) in &p.outcomes {
        let idx = cert.h0.requested.iter().position(|r| same_h0(r.h0_m_per_n, h0));
        let certified = idx
            .map(|i| cert.h0.requested[i].certified)
            .unwrap_or(h0 < cert.h0.max_certified);
        let mut ours = vec![t("eq. (19): ")];
        match idx {
            Some(i) => ours.push(q.yes_no(&format!("/h0/requested/{i}/certified"), "certified", "not certified")),
            None => ours.push(t(if certified { "certified" } else { "not certified" })),
        }
        let sim = sim_verdicts(cert, val).iter().find(|r| same_h0(r.0, h0)).map(|r| r.1);
        ours.push(t("; simulation: "));
        match sim_cell(q, cert, val, h0) {
            Some(cell) => ours.extend(cell),
            None => ours.push(t("not run")),
        }
        let mut diff = Vec::new();
        diff.push(match (certified, paper_v) {
            (true, Verdict::Stable) => "Certificate vs experiment: consistent (certified, stable).".to_string(),
            (true, Verdict::Unstable) => {
                "Certificate vs experiment: CONTRADICTED (certified, yet unstable on the arm).".to_string()
            }
            (false, Verdict::Stable) => {
                "Certificate vs experiment: conservative (not certified, yet stable: eq. 19 is sufficient only)."
                    .to_string()
            }
            (false, Verdict::Unstable) => {
                "Certificate vs experiment: consistent (not certified, unstable).".to_string()
            }
            (_, Verdict::Inconclusive) => "Certificate vs experiment: no published conclusion.".to_string(),
        });
        match sim {
            Some(v) if v == paper_v => diff.push("Simulation vs experiment: agree.".to_string()),
            Some(v) => diff.push(format!(
                "Simulation vs experiment: differ ({} in the model, {} on the arm).",
                verdict_word(v),
                verdict_word(paper_v)
            )),
            None => {}
        }
        rows.push(vec![
            vec![t(format!("outcome at H0 = {} m/N", h0_text(h0)))],
            vec![Inline::Badge(verdict_tone(paper_v), verdict_word(paper_v).into())],
            ours,
            vec![t(diff.join(" "))],
        ]);
    }
    let mut notes = vec![
        vec![b("σ band: "), t(p.sigma_note.clone())],
        vec![b("Force reductions: "), t(p.force_note.clone())],
        vec![b("Outcomes: "), t(p.outcome_note.clone())],
    ];
    let model_vs_paper: Vec<String> = p
        .outcomes
        .iter()
        .filter_map(|&(h0, pv)| {
            let v = sim_verdicts(cert, val).into_iter().find(|r| same_h0(r.0, h0))?.1;
            (v != pv).then(|| {
                format!(
                    "H0 = {} ({} simulated, {} published)",
                    h0_text(h0),
                    verdict_word(v),
                    verdict_word(pv)
                )
            })
        })
        .collect();
    if !model_vs_paper.is_empty() {
        let mut n = vec![
            b("Where the model and the experiment differ: "),
            t(format!(
                "{}. The simulation uses the study's model and the paper's controller as written; nothing is tuned to the published outcomes. ",
                model_vs_paper.join("; ")
            )),
        ];
        if let Some((bd, from_cert)) = boundary(cert, val) {
            let p = |f: &str| from_cert.then(|| format!("/validation/boundary/{f}"));
            n.extend(bracket_inlines(
                q,
                "In the model, simulation",
                &bd.simulation,
                p("simulation").as_deref(),
            ));
            n.extend(bracket_inlines(
                q,
                "The spectral radius",
                &bd.spectral,
                p("spectral").as_deref(),
            ));
        }
        notes.push(n);
    }
    vec![
        Block::Para(vec![t(format!("Source: {}.", p.source))]),
        Block::Table(
            "paper".into(),
            vec![
                "quantity".into(),
                "paper".into(),
                "gaincert".into(),
                "difference".into(),
            ],
            rows,
        ),
        Block::List(notes),
    ]
}

/// Writes the report into `out_dir`: `index.html`, `report.md`, `certificate.json` and the
/// figures (`figN-name.svg`, `figN-name.png`), each atomically.
pub fn write_report(input: &ReportInput, out_dir: &Path) -> Result<ReportFiles, ReportError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ReportError::Io { path, source }
    };
    std::fs::create_dir_all(out_dir).map_err(io(out_dir))?;
    let doc = build_document(input, out_dir)?;
    let json = serde_json::to_string_pretty(input.certificate)? + "\n";
    let mut files = ReportFiles {
        index_html: out_dir.join("index.html"),
        report_md: out_dir.join("report.md"),
        certificate_json: out_dir.join("certificate.json"),
        figures: Vec::new(),
    };
    for f in &doc.figures {
        let svg = out_dir.join(format!("{}.svg", f.stem));
        let png = out_dir.join(format!("{}.png", f.stem));
        let svg_text = format!("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n{}\n", f.svg);
        atomic_write(&svg, svg_text.as_bytes()).map_err(io(&svg))?;
        atomic_write(&png, &f.png).map_err(io(&png))?;
        files.figures.push((svg, png));
    }
    atomic_write(&files.certificate_json, json.as_bytes()).map_err(io(&files.certificate_json))?;
    let md = super::markdown::render(&doc);
    atomic_write(&files.report_md, md.as_bytes()).map_err(io(&files.report_md))?;
    let html = super::html::render(&doc);
    atomic_write(&files.index_html, html.as_bytes()).map_err(io(&files.index_html))?;
    Ok(files)
}
