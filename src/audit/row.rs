//! The audit file: one metadata line, then (CSV) a header and one row per trajectory, each a
//! single physical line.
//!
//! CSV (`.csv`):
//! ```text
//! # {"schema":"gaincert.audit.v1","tool_version":"0.1.0",…}
//! id,verdict,length_m,duration_s,…,error
//! gen-0000000,pass,0.2312,1.87,…,
//! ```
//! JSON Lines (`.jsonl`): the metadata object, then one object per row with the CSV's columns as
//! keys, in the same order. Absent values (bad inputs) are empty cells / `null`.
//!
//! Formatting is deterministic (numbers in Rust's shortest round-trip form), and resume and merge
//! copy the lines they read instead of formatting parsed values again, so resumed and merged
//! files equal an uninterrupted run's byte for byte.

use crate::input::InputError;
use serde::{Deserialize, Serialize};
use std::fmt::Write;
use std::path::Path;

/// Schema name of the audit file's metadata line.
pub const SCHEMA: &str = "gaincert.audit.v2";

/// Column names of the CSV header (and the JSONL keys), in order.
pub const COLUMNS: [&str; 18] = [
    "id",
    "verdict",
    "length_m",
    "duration_s",
    "inf_sigma_min_s_lower_bound_m_per_n",
    "argmin_t_s",
    "max_h0_m_per_n",
    "max_h0_structured_m_per_n",
    "pass_structured",
    "singular_margin_rad",
    "min_sigma_min_j_m_per_rad",
    "samples",
    "converged",
    "contact",
    "sampled_certified",
    "max_h0_sampled_m_per_n",
    "predicted_boundary_m_per_n",
    "error",
];

/// File format, from the extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// `.csv`.
    Csv,
    /// `.jsonl`.
    Jsonl,
}

impl Format {
    /// The format of a path by its extension (`what` names the option in errors).
    pub fn of(what: &str, path: &Path) -> Result<Self, InputError> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("csv") => Ok(Format::Csv),
            Some("jsonl") => Ok(Format::Jsonl),
            _ => Err(InputError::new(
                what,
                None,
                format!(
                    "expected an audit file ending in `.csv` or `.jsonl`, got {}",
                    path.display()
                ),
            )),
        }
    }
}

/// What the audit concluded for one trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AuditVerdict {
    /// The requested H0 is certified by the audit's criterion (eq. (19): H0 < certified
    /// inf σmin(S); sampled: the sampled-data certificate; both: both).
    Pass,
    /// It is not.
    Fail,
    /// The input was bad (see `error`); nothing was certified.
    Error,
}

impl AuditVerdict {
    /// Name in the file.
    pub fn name(&self) -> &'static str {
        match self {
            AuditVerdict::Pass => "pass",
            AuditVerdict::Fail => "fail",
            AuditVerdict::Error => "error",
        }
    }
}

/// One row: the audit of one trajectory (all values SI).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Row {
    /// Input id (file path relative to the folder, manifest id, or `gen-…`); rows sort by it.
    pub id: String,
    /// Verdict for the requested H0.
    pub verdict: AuditVerdict,
    /// Length of the tip path (m): exact for Cartesian primitives, else the polyline through the
    /// certificate's samples.
    pub length_m: Option<f64>,
    /// Duration (s).
    pub duration_s: Option<f64>,
    /// Certified lower bound of inf σmin(S) over the trajectory (m/N).
    pub inf_sigma_min_s_lower_bound_m_per_n: Option<f64>,
    /// Time of the smallest sampled σmin(S) (s).
    pub argmin_t_s: Option<f64>,
    /// Largest certified H0 by eq. (19) (m/N): every H0 below it is certified; equals the bound.
    pub max_h0_m_per_n: Option<f64>,
    /// Largest certified H0 by the structured bound H0 · sup‖S⁻¹N‖ < 1 (m/N).
    pub max_h0_structured_m_per_n: Option<f64>,
    /// Whether the requested H0 is certified by the structured bound.
    pub pass_structured: Option<bool>,
    /// Guaranteed ℓ∞ joint distance from the trajectory to a kinematic singularity (rad):
    /// certified min σmin(J) / Σ_k e_k.
    pub singular_margin_rad: Option<f64>,
    /// Smallest sampled σmin(J) (m/rad).
    pub min_sigma_min_j_m_per_rad: Option<f64>,
    /// Samples the certificate evaluated.
    pub samples: Option<u64>,
    /// Whether the refinement reached the tolerance within the sample budget (the bound holds
    /// either way).
    pub converged: Option<bool>,
    /// Whether the commanded tip enters the wall (criterion `sampled`/`both` only): without
    /// contact there is no contact loop to certify and the sampled gate passes.
    pub contact: Option<bool>,
    /// Whether the requested H0 is certified for the sampled loop (criterion `sampled`/`both`).
    pub sampled_certified: Option<bool>,
    /// Largest sampled-certified H0 (m/N; trajectories with contact; empty when none is).
    pub max_h0_sampled_m_per_n: Option<f64>,
    /// Frozen-time predicted boundary (m/N; a prediction, not a certificate).
    pub predicted_boundary_m_per_n: Option<f64>,
    /// Why the input is bad (empty otherwise).
    pub error: String,
}

impl Row {
    /// A row for a bad input.
    pub fn bad(id: String, error: &str) -> Self {
        Self {
            id,
            verdict: AuditVerdict::Error,
            length_m: None,
            duration_s: None,
            inf_sigma_min_s_lower_bound_m_per_n: None,
            argmin_t_s: None,
            max_h0_m_per_n: None,
            max_h0_structured_m_per_n: None,
            pass_structured: None,
            singular_margin_rad: None,
            min_sigma_min_j_m_per_rad: None,
            samples: None,
            converged: None,
            contact: None,
            sampled_certified: None,
            max_h0_sampled_m_per_n: None,
            predicted_boundary_m_per_n: None,
            error: one_line(error),
        }
    }
}

/// Replaces line breaks and other control characters by spaces: a row is one physical line.
pub fn one_line(s: &str) -> String {
    s.chars().map(|c| if c.is_control() { ' ' } else { c }).collect()
}

/// The audit's identity, the file's first line. Resuming requires the same metadata; merging
/// requires the same metadata apart from the shard fields.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AuditMeta {
    /// Always [`SCHEMA`].
    pub schema: String,
    /// gaincert version that wrote the file.
    pub tool_version: String,
    /// Study name.
    pub study: String,
    /// SHA-256 over the SHA-256 of every file the study read, in reading order (paths excluded,
    /// so the same study at another path or on another machine has the same digest).
    pub study_sha256: String,
    /// `generate`, `trajectories` or `manifest`.
    pub source: String,
    /// Generator seed (`generate` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// Number of inputs of the whole audit (all shards).
    pub inputs: u64,
    /// Digest of the input set: the manifest's bytes, the sorted ids of a folder, or the
    /// generator's parameters.
    pub inputs_sha256: String,
    /// The requested compensator gain H0 (m/N).
    pub h0_m_per_n: f64,
    /// Certificate tolerance.
    pub tolerance: f64,
    /// Initial uniform samples per trajectory.
    pub initial_samples: usize,
    /// Sample budget per trajectory.
    pub max_samples: usize,
    /// The criterion of the verdicts: `eq19`, `sampled` or `both`.
    pub criterion: String,
    /// `K/N` of a sharded run (absent for a whole or merged audit).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<String>,
    /// Inputs of this shard (absent for a whole or merged audit).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard_inputs: Option<u64>,
}

impl AuditMeta {
    /// The metadata of the whole audit this shard belongs to.
    pub fn unsharded(&self) -> Self {
        Self {
            shard: None,
            shard_inputs: None,
            ..self.clone()
        }
    }
}

/// The metadata line of the whole audit from a shard's line, textually (no float is parsed
/// and formatted again): the shard fields are the last two keys, and `,"shard":` cannot occur
/// inside a JSON string (its quote would be escaped).
pub fn unsharded_meta_line(line: &str) -> String {
    let line = line.trim_end_matches('\n');
    match line.rfind(",\"shard\":") {
        Some(i) => format!("{}}}", &line[..i]),
        None => line.to_owned(),
    }
}

/// Numbers in a form that parses back to the same bits: plain decimals for ordinary
/// magnitudes, exponent form otherwise (Rust's `Display` would print 1e-300 with 300 zeros).
fn num(out: &mut String, x: f64) {
    let a = x.abs();
    if x == 0.0 || (1e-5..1e16).contains(&a) || !x.is_finite() {
        let _ = write!(out, "{x}");
    } else {
        let _ = write!(out, "{x:e}");
    }
}

/// The metadata line, with its newline.
pub fn meta_line(format: Format, meta: &AuditMeta) -> String {
    // Serialising plain strings and numbers cannot fail (invariant of serde_json).
    let json = serde_json::to_string(meta).expect("metadata serialises");
    match format {
        Format::Csv => format!("# {json}\n"),
        Format::Jsonl => format!("{json}\n"),
    }
}

/// The CSV header line (none for JSONL).
pub fn header_line(format: Format) -> String {
    match format {
        Format::Csv => COLUMNS.join(",") + "\n",
        Format::Jsonl => String::new(),
    }
}

/// One row as a line, with its newline.
pub fn row_line(format: Format, r: &Row) -> String {
    match format {
        Format::Jsonl => serde_json::to_string(r).expect("rows serialise") + "\n",
        Format::Csv => {
            let mut s = String::with_capacity(160);
            csv_text(&mut s, &r.id);
            s.push(',');
            s.push_str(r.verdict.name());
            for v in [
                r.length_m,
                r.duration_s,
                r.inf_sigma_min_s_lower_bound_m_per_n,
                r.argmin_t_s,
                r.max_h0_m_per_n,
                r.max_h0_structured_m_per_n,
            ] {
                s.push(',');
                if let Some(v) = v {
                    num(&mut s, v);
                }
            }
            s.push(',');
            if let Some(b) = r.pass_structured {
                s.push_str(if b { "true" } else { "false" });
            }
            for v in [r.singular_margin_rad, r.min_sigma_min_j_m_per_rad] {
                s.push(',');
                if let Some(v) = v {
                    num(&mut s, v);
                }
            }
            s.push(',');
            if let Some(n) = r.samples {
                let _ = write!(s, "{n}");
            }
            for b in [r.converged, r.contact, r.sampled_certified] {
                s.push(',');
                if let Some(b) = b {
                    s.push_str(if b { "true" } else { "false" });
                }
            }
            for v in [r.max_h0_sampled_m_per_n, r.predicted_boundary_m_per_n] {
                s.push(',');
                if let Some(v) = v {
                    num(&mut s, v);
                }
            }
            s.push(',');
            csv_text(&mut s, &r.error);
            s.push('\n');
            s
        }
    }
}

/// A CSV cell: quoted (with doubled quotes) when it holds a comma, a quote, or leading or
/// trailing spaces, or when it could be mistaken for the metadata line.
fn csv_text(out: &mut String, s: &str) {
    let quote = s.contains([',', '"']) || s.starts_with([' ', '#']) || s.ends_with(' ');
    if quote {
        out.push('"');
        out.push_str(&s.replace('"', "\"\""));
        out.push('"');
    } else {
        out.push_str(s);
    }
}

/// Splits one CSV line (without its newline) into cells.
fn csv_cells(line: &str) -> Result<Vec<String>, String> {
    let mut cells = Vec::with_capacity(COLUMNS.len());
    let mut cur = String::new();
    let mut chars = line.chars().peekable();
    let mut at_start = true;
    let mut quoted = false;
    while let Some(c) = chars.next() {
        if quoted {
            if c == '"' {
                if chars.peek() == Some(&'"') {
                    chars.next();
                    cur.push('"');
                } else {
                    quoted = false;
                    if !matches!(chars.peek(), None | Some(',')) {
                        return Err("text after a closing quote".into());
                    }
                }
            } else {
                cur.push(c);
            }
        } else if c == ',' {
            cells.push(std::mem::take(&mut cur));
            at_start = true;
            continue;
        } else if c == '"' && at_start {
            quoted = true;
        } else {
            cur.push(c);
        }
        at_start = false;
    }
    if quoted {
        return Err("unterminated quote".into());
    }
    cells.push(cur);
    Ok(cells)
}

/// Parses one row line (without its newline); the error says what is wrong.
pub fn parse_row(format: Format, line: &str) -> Result<Row, String> {
    match format {
        Format::Jsonl => serde_json::from_str(line).map_err(|e| e.to_string()),
        Format::Csv => {
            let c = csv_cells(line)?;
            if c.len() != COLUMNS.len() {
                return Err(format!("{} cells, expected {}", c.len(), COLUMNS.len()));
            }
            let f = |i: usize| -> Result<Option<f64>, String> {
                if c[i].is_empty() {
                    return Ok(None);
                }
                c[i].parse::<f64>()
                    .map(Some)
                    .map_err(|_| format!("`{}`: `{}` is not a number", COLUMNS[i], c[i]))
            };
            let b = |i: usize| -> Result<Option<bool>, String> {
                match c[i].as_str() {
                    "" => Ok(None),
                    "true" => Ok(Some(true)),
                    "false" => Ok(Some(false)),
                    o => Err(format!("`{}`: expected true or false, got `{o}`", COLUMNS[i])),
                }
            };
            let verdict = match c[1].as_str() {
                "pass" => AuditVerdict::Pass,
                "fail" => AuditVerdict::Fail,
                "error" => AuditVerdict::Error,
                o => return Err(format!("`verdict`: expected pass, fail or error, got `{o}`")),
            };
            let samples = if c[11].is_empty() {
                None
            } else {
                Some(
                    c[11]
                        .parse::<u64>()
                        .map_err(|_| format!("`samples`: `{}` is not a count", c[11]))?,
                )
            };
            Ok(Row {
                id: c[0].clone(),
                verdict,
                length_m: f(2)?,
                duration_s: f(3)?,
                inf_sigma_min_s_lower_bound_m_per_n: f(4)?,
                argmin_t_s: f(5)?,
                max_h0_m_per_n: f(6)?,
                max_h0_structured_m_per_n: f(7)?,
                pass_structured: b(8)?,
                singular_margin_rad: f(9)?,
                min_sigma_min_j_m_per_rad: f(10)?,
                samples,
                converged: b(12)?,
                contact: b(13)?,
                sampled_certified: b(14)?,
                max_h0_sampled_m_per_n: f(15)?,
                predicted_boundary_m_per_n: f(16)?,
                error: c[17].clone(),
            })
        }
    }
}

/// Parses the metadata line (without its newline).
pub fn parse_meta(format: Format, line: &str) -> Result<AuditMeta, String> {
    let json = match format {
        Format::Csv => line.strip_prefix("# ").ok_or("expected the metadata line `# {…}`")?,
        Format::Jsonl => line,
    };
    let meta: AuditMeta = serde_json::from_str(json).map_err(|e| format!("metadata: {e}"))?;
    if meta.schema != SCHEMA {
        return Err(format!("metadata: expected schema {SCHEMA:?}, got {:?}", meta.schema));
    }
    Ok(meta)
}

/// A parsed audit file. The lines are kept as read: they are what resume and merge write back,
/// so the output's bytes never depend on a float parser (only on the formatter that wrote them).
#[derive(Debug, Clone, PartialEq)]
pub struct ParsedFile {
    /// Metadata.
    pub meta: AuditMeta,
    /// The metadata line as read (without its newline).
    pub meta_line: String,
    /// Rows in file order, each with its line as read (without the newline).
    pub rows: Vec<(Row, String)>,
    /// Whether a torn or unreadable last line was dropped (an interrupted write).
    pub dropped_torn_line: bool,
}

/// Parses a whole audit file. A last line without its newline, or a last line that does not
/// parse, is the trace of an interrupted append and is dropped; any other bad line is an error.
pub fn parse_file(path: &Path, format: Format, bytes: &[u8]) -> Result<ParsedFile, InputError> {
    let text = String::from_utf8_lossy(bytes);
    let mut lines: Vec<&str> = text.split_inclusive('\n').collect();
    let mut dropped = false;
    if let Some(last) = lines.last()
        && !last.ends_with('\n')
    {
        lines.pop();
        dropped = true;
    }
    let lines: Vec<&str> = lines.iter().map(|l| l.strip_suffix('\n').unwrap_or(l)).collect();
    let Some(first) = lines.first() else {
        return Err(InputError::new(
            path,
            None,
            format!("empty audit file: expected the metadata line `# {{\"schema\": \"{SCHEMA}\", …}}`"),
        )
        .at(1, 1));
    };
    let meta = parse_meta(format, first).map_err(|m| InputError::new(path, None, m).at(1, 1))?;
    let mut start = 1;
    if format == Format::Csv {
        match lines.get(1) {
            Some(h) if *h == COLUMNS.join(",") => start = 2,
            Some(h) => {
                return Err(InputError::new(
                    path,
                    None,
                    format!("expected the header `{}`, got `{h}`", COLUMNS.join(",")),
                )
                .at(2, 1));
            }
            None => start = 2,
        }
    }
    let mut rows = Vec::with_capacity(lines.len().saturating_sub(start));
    for (i, line) in lines.iter().enumerate().skip(start) {
        match parse_row(format, line) {
            Ok(r) => rows.push((r, (*line).to_owned())),
            Err(_) if i + 1 == lines.len() => dropped = true,
            Err(m) => return Err(InputError::new(path, None, format!("malformed row: {m}")).at(i + 1, 1)),
        }
    }
    Ok(ParsedFile {
        meta,
        meta_line: (*first).to_owned(),
        rows,
        dropped_torn_line: dropped,
    })
}

/// The whole file: the metadata line, the header and the row lines (given without newlines,
/// in order).
pub fn file_text<'a>(format: Format, meta_line: &str, lines: impl IntoIterator<Item = &'a str>) -> String {
    let mut s = String::with_capacity(1 << 16);
    s.push_str(meta_line.trim_end_matches('\n'));
    s.push('\n');
    s.push_str(&header_line(format));
    for l in lines {
        s.push_str(l);
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn any_f64() -> impl Strategy<Value = Option<f64>> {
        prop_oneof![
            Just(None),
            Just(Some(0.0)),
            Just(Some(f64::MAX)),
            Just(Some(f64::MIN_POSITIVE)),
            Just(Some(5e-324)),
            (-1e300f64..1e300).prop_map(Some),
            (-1e-3f64..1e-3).prop_map(Some),
            any::<u64>()
                .prop_map(|b| Some(f64::from_bits(b)))
                .prop_filter("finite", |x| x.is_some_and(f64::is_finite)),
        ]
    }

    fn any_row() -> impl Strategy<Value = Row> {
        (
            "[ -~]{0,20}|[a-z,\"# ]{0,8}|.{0,6}",
            prop_oneof![
                Just(AuditVerdict::Pass),
                Just(AuditVerdict::Fail),
                Just(AuditVerdict::Error)
            ],
            proptest::collection::vec(any_f64(), 10),
            proptest::collection::vec(proptest::option::of(any::<bool>()), 4),
            proptest::option::of(any::<u64>()),
            ".{0,30}",
        )
            .prop_map(|(id, verdict, v, b, samples, err)| Row {
                id: one_line(&id),
                verdict,
                length_m: v[0],
                duration_s: v[1],
                inf_sigma_min_s_lower_bound_m_per_n: v[2],
                argmin_t_s: v[3],
                max_h0_m_per_n: v[4],
                max_h0_structured_m_per_n: v[5],
                pass_structured: b[0],
                singular_margin_rad: v[6],
                min_sigma_min_j_m_per_rad: v[7],
                samples,
                converged: b[1],
                contact: b[2],
                sampled_certified: b[3],
                max_h0_sampled_m_per_n: v[8],
                predicted_boundary_m_per_n: v[9],
                error: one_line(&err),
            })
    }

    proptest! {
        /// Rows survive a write and a read unchanged, bit for bit, in both formats, and are
        /// one line each: the basis of byte-identical resumed and merged files.
        #[test]
        fn rows_round_trip(r in any_row()) {
            for format in [Format::Csv, Format::Jsonl] {
                let line = row_line(format, &r);
                prop_assert!(line.ends_with('\n'));
                prop_assert_eq!(line.matches('\n').count(), 1);
                let back = parse_row(format, line.trim_end_matches('\n')).map_err(TestCaseError::fail)?;
                if format == Format::Csv {
                    // Rust's float parser is correctly rounded: exact.
                    prop_assert_eq!(&back, &r);
                    prop_assert_eq!(row_line(format, &back), line);
                } else {
                    // serde_json's default float parser may be 1 ulp off (the files keep the
                    // lines as written, so this never reaches an output).
                    let close = |a: Option<f64>, b: Option<f64>| match (a, b) {
                        (Some(a), Some(b)) => (a - b).abs() <= 2.0 * f64::EPSILON * a.abs().max(f64::MIN_POSITIVE),
                        (a, b) => a == b,
                    };
                    prop_assert_eq!(&back.id, &r.id);
                    prop_assert_eq!(&back.error, &r.error);
                    prop_assert_eq!(
                        (back.verdict, back.pass_structured, back.samples, back.converged, back.contact, back.sampled_certified),
                        (r.verdict, r.pass_structured, r.samples, r.converged, r.contact, r.sampled_certified)
                    );
                    for (a, b) in [
                        (back.length_m, r.length_m),
                        (back.duration_s, r.duration_s),
                        (back.inf_sigma_min_s_lower_bound_m_per_n, r.inf_sigma_min_s_lower_bound_m_per_n),
                        (back.argmin_t_s, r.argmin_t_s),
                        (back.max_h0_m_per_n, r.max_h0_m_per_n),
                        (back.max_h0_structured_m_per_n, r.max_h0_structured_m_per_n),
                        (back.singular_margin_rad, r.singular_margin_rad),
                        (back.min_sigma_min_j_m_per_rad, r.min_sigma_min_j_m_per_rad),
                        (back.max_h0_sampled_m_per_n, r.max_h0_sampled_m_per_n),
                        (back.predicted_boundary_m_per_n, r.predicted_boundary_m_per_n),
                    ] {
                        prop_assert!(close(a, b), "{:?} vs {:?}", a, b);
                    }
                }
            }
        }
    }

    #[test]
    fn csv_cells_follow_rfc4180_quoting() {
        let r = Row::bad("a,\"b\"".into(), "x, y");
        let line = row_line(Format::Csv, &r);
        assert!(line.starts_with("\"a,\"\"b\"\"\",error,"), "{line}");
        assert!(line.ends_with(",\"x, y\"\n"), "{line}");
        // The csv crate (an independent reader) agrees on the cells.
        let mut rd = csv::ReaderBuilder::new()
            .has_headers(false)
            .from_reader(line.as_bytes());
        let rec = rd.records().next().unwrap().unwrap();
        assert_eq!(rec.len(), COLUMNS.len());
        assert_eq!(&rec[0], "a,\"b\"");
        assert_eq!(&rec[COLUMNS.len() - 1], "x, y");
    }

    #[test]
    fn torn_last_line_is_dropped_and_other_damage_is_an_error() {
        let meta = AuditMeta {
            schema: SCHEMA.into(),
            tool_version: "t".into(),
            study: "s".into(),
            study_sha256: "0".into(),
            source: "generate".into(),
            seed: Some(1),
            inputs: 2,
            inputs_sha256: "1".into(),
            h0_m_per_n: 1e-4,
            tolerance: 0.01,
            initial_samples: 10,
            max_samples: 100,
            criterion: "eq19".into(),
            shard: None,
            shard_inputs: None,
        };
        let rows = vec![Row::bad("a".into(), "bad"), Row::bad("b".into(), "worse")];
        for format in [Format::Csv, Format::Jsonl] {
            let lines: Vec<String> = rows.iter().map(|r| row_line(format, r).trim_end().to_owned()).collect();
            let full = file_text(format, &meta_line(format, &meta), lines.iter().map(String::as_str));
            let p = Path::new("f");
            let parsed = parse_file(p, format, full.as_bytes()).unwrap();
            assert_eq!(parsed.meta, meta);
            assert_eq!(parsed.meta_line + "\n", meta_line(format, &meta));
            let got: Vec<Row> = parsed.rows.iter().map(|(r, _)| r.clone()).collect();
            assert_eq!((got, parsed.dropped_torn_line), (rows.clone(), false));
            // Cut anywhere inside the last row: that row is dropped, the first kept.
            let last_start = full.len() - row_line(format, &rows[1]).len();
            for cut in last_start + 1..full.len() {
                let parsed = parse_file(p, format, &full.as_bytes()[..cut]).unwrap();
                assert_eq!(parsed.rows.len(), 1, "cut at {cut}");
                assert_eq!(parsed.rows[0].0, rows[0]);
                assert_eq!(parsed.rows[0].1, lines[0]);
                assert!(parsed.dropped_torn_line);
            }
            // The whole audit's metadata line, from a shard's line.
            let sharded = AuditMeta {
                shard: Some("2/3".into()),
                shard_inputs: Some(7),
                study: "a,\"shard\":b".into(),
                ..meta.clone()
            };
            let whole = AuditMeta {
                shard: None,
                shard_inputs: None,
                ..sharded.clone()
            };
            assert_eq!(
                unsharded_meta_line(&meta_line(format, &sharded)),
                meta_line(format, &whole).trim_end()
            );
            assert_eq!(
                unsharded_meta_line(&meta_line(format, &whole)),
                meta_line(format, &whole).trim_end()
            );
            // Damage in the middle is not an interrupted append.
            let damaged = full
                .replacen(",error,", ",eror,", 1)
                .replacen("\"error\"", "\"eror\"", 1);
            assert!(parse_file(p, format, damaged.as_bytes()).is_err());
        }
    }
}
