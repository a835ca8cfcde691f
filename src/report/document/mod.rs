//! The certificate report (`index.html`, `report.md`, `certificate.json` and the figures):
//! [`write_report`] builds one [`Document`] from a [`ReportInput`] and renders it twice, as
//! self-contained HTML ([`super::html`]) and as Markdown ([`super::markdown`]).
//!
//! Every number the report quotes from the certificate is taken from the certificate's JSON
//! serialisation (the same bytes as `certificate.json`) by JSON pointer and carried as an
//! [`Inline::Cert`], so the HTML can state, per number, where it comes from
//! (`data-cert="/h0/max_certified"`) and its exact value (`data-value`, the JSON text).

mod evidence;
mod inputs;
mod paper;
mod quote;
mod runs;
mod stability;
mod verdict;

pub use evidence::{MAP_CELLS, actual_path_samples};

use crate::analysis::certify::PathCertificate;
use crate::output::atomic_write;
use crate::sim::monodromy::StabilityBoundary;
use crate::sim::{Environment, RunVerdict, SimRun};
use crate::study::Scenario;
use crate::validation::certificate::Certificate;
use quote::At;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Everything the report shows. The lead fills it; `validation` and `paper` are optional.
#[derive(Debug, Clone, Copy)]
pub struct ReportInput<'a> {
    /// The scenario certified (the study's robot, task, trajectory and compensator, the gains
    /// and H0 values judged, the input hashes).
    pub scenario: &'a Scenario<'a>,
    /// The certificate of the study's main trajectory (written as `certificate.json`).
    pub certificate: &'a Certificate,
    /// The path certificate it was built from (samples and segment bounds).
    pub path: &'a PathCertificate,
    /// Closed-loop validation, when it was run.
    pub validation: Option<&'a ValidationData>,
    /// Published figures to compare with (table 7), e.g. [`PaperComparison::from_reference`].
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
    /// The largest ρ of the one-period maps along the commanded contact against the wall
    /// stiffness, one curve per requested H0 (empty without a sampled-data section).
    pub rho_against_stiffness: Vec<StiffnessCurve>,
    /// The stability chart of the study's `sweep` section, when it has one.
    pub sweep: Option<crate::sweep::SweepResult>,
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

/// ρ_max(k_e) at one H0: the largest spectral radius over the sampled-data grid's instants (and
/// friction nodes) at each wall stiffness.
#[derive(Debug, Clone, PartialEq)]
pub struct StiffnessCurve {
    /// H0 (m/N).
    pub h0_m_per_n: f64,
    /// (k_e in N/m, ρ_max), increasing k_e; stiffnesses whose analysis failed are left out.
    pub points: Vec<(f64, f64)>,
}

/// A paper's published figures for the same study (table 7), from the study's `reference`.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperComparison {
    /// Citation.
    pub source: String,
    /// The published band of the singular values of S along the path (m/N), if given.
    pub sigma_band_m_per_n: Option<[f64; 2]>,
    /// Published relative reductions of the contact force against H0 = 0: (H0 m/N, fraction).
    pub force_reductions: Vec<(f64, f64)>,
    /// Published outcomes: (H0 m/N, verdict).
    pub outcomes: Vec<(f64, RunVerdict)>,
    /// Why the σ band may differ.
    pub sigma_note: Option<String>,
    /// Why the force reductions may differ.
    pub force_note: Option<String>,
    /// Why the outcomes may differ.
    pub outcome_note: Option<String>,
}

impl PaperComparison {
    /// The comparison with a study's reference outcomes: its σ band, force reductions and
    /// outcomes, with its notes.
    pub fn from_reference(r: &crate::study::Reference) -> Self {
        Self {
            source: r.source.clone(),
            sigma_band_m_per_n: r.sigma_s_band_m_per_n,
            force_reductions: (r.runs.iter())
                .filter_map(|run| Some((run.h0_m_per_n, run.force_reduction_percent? / 100.0)))
                .collect(),
            outcomes: (r.runs.iter())
                .map(|run| {
                    let v = match run.outcome {
                        crate::study::ReferenceOutcome::Stable => RunVerdict::Stable,
                        crate::study::ReferenceOutcome::Unstable => RunVerdict::Unstable,
                    };
                    (run.h0_m_per_n, v)
                })
                .collect(),
            sigma_note: r.notes.sigma.clone(),
            force_note: r.notes.force.clone(),
            outcome_note: r.notes.outcome.clone(),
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
    Input(#[from] crate::input::InputError),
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

/// What every section builder reads.
struct Ctx<'a> {
    /// The report's inputs.
    input: &'a ReportInput<'a>,
    /// The certificate.
    cert: &'a Certificate,
    /// The certificate, for quoting with [`quote::at!`].
    c: At<'a, Certificate>,
    /// The validation data, when it has runs or a boundary (otherwise it carries only notes on
    /// why validation was not run, read from `input`).
    val: Option<&'a ValidationData>,
    /// The contact environment: from the runs, else from the study's `environment` section.
    env: Option<Environment>,
    /// Receives temporary PNG files.
    tmp_dir: &'a Path,
}

/// Checks that the inputs belong together.
fn check_inputs(input: &ReportInput) -> Result<(), ReportError> {
    let cert = input.certificate;
    if cert.study != input.scenario.study().name {
        return Err(ReportError::Inputs(format!(
            "the certificate is of study {:?}, the study is {:?}",
            cert.study,
            input.scenario.study().name
        )));
    }
    if input.path.samples.is_empty() || input.path.segments.len() + 1 != input.path.samples.len() {
        return Err(ReportError::Inputs(
            "the path certificate has no samples or its segments do not join them".into(),
        ));
    }
    if cert.h0.requested.is_empty() {
        return Err(ReportError::Inputs("the certificate has no requested H0".into()));
    }
    Ok(())
}

/// Builds the document (figures rendered; `tmp_dir` receives temporary PNG files).
pub fn build_document(input: &ReportInput, tmp_dir: &Path) -> Result<Document, ReportError> {
    check_inputs(input)?;
    let cert = input.certificate;
    let cx = Ctx {
        input,
        cert,
        c: At::root(cert),
        val: input.validation.filter(|v| !v.runs.is_empty() || v.boundary.is_some()),
        env: (input.validation.and_then(|v| v.runs.first()))
            .map(|r| r.environment)
            .or(input.scenario.study().environment),
        tmp_dir,
    };
    let mut blocks = verdict::verdict_section(&cx);
    blocks.extend(inputs::inputs_section(&cx));
    let evidence = evidence::evidence_section(&cx)?;
    blocks.extend(evidence.blocks);
    blocks.extend(inputs::method_section(&cx));
    Ok(Document {
        title: format!("Gain certificate: {}", cert.study),
        subtitle: subtitle(&cx),
        blocks,
        figures: evidence.figures,
    })
}

/// The line under the title.
fn subtitle(cx: &Ctx) -> Vec<Inline> {
    let cert = cx.cert;
    let status = match (cert.verdict.proposed_certified, verdict::all_good(cx)) {
        (true, true) => "proposed H0 certified",
        (true, false) => "proposed H0 certified, but a certified H0 simulated UNSTABLE",
        (false, _) => "proposed H0 NOT certified",
    };
    vec![
        t("robot "),
        code(cert.robot.name.clone()),
        t(format!(
            " · task {} · {} · gaincert {}",
            cert.task_space, status, cert.tool_version
        )),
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
