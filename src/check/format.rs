//! Output formats of a [`CheckReport`]: a human summary, JSON, JUnit XML (one testcase per check
//! per trajectory) and GitHub Actions workflow commands (`::error file=…,line=…::…` at the gain
//! entry's line). All output is deterministic: no times, no host names, fixed ordering.

use super::gainfile::Severity;
use super::{CheckReport, CheckResult, SCHEMA};
use crate::input::InputError;
use std::fmt::Write;

/// Output format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// Short summary: pass/fail per check with numbers and units.
    Human,
    /// The full report (schema `gaincert.check.v1`, usable as a later `--baseline`).
    Json,
    /// JUnit XML: one testsuite, one testcase per check per trajectory.
    Junit,
    /// GitHub Actions workflow commands: `::error` at the gain entry's line for failures.
    Github,
}

/// Renders a report.
pub fn render(r: &CheckReport, f: Format) -> String {
    match f {
        Format::Human => human(r),
        Format::Json => json(r),
        Format::Junit => junit(r),
        Format::Github => github(r),
    }
}

/// Renders bad input in a machine format, for stdout (the message also goes to stderr); `None`
/// for the human format.
pub fn render_input_error(e: &InputError, f: Format) -> Option<String> {
    let file = e.file.display().to_string();
    match f {
        Format::Human => None,
        Format::Json => {
            let v = serde_json::json!({
                "schema": SCHEMA,
                "tool_version": env!("CARGO_PKG_VERSION"),
                "passed": false,
                "error": {
                    "file": file,
                    "field": e.field,
                    "line": e.line_col.map(|p| p.0),
                    "column": e.line_col.map(|p| p.1),
                    "message": e.message,
                    "text": e.to_string(),
                }
            });
            Some(serde_json::to_string_pretty(&v).unwrap_or_default() + "\n")
        }
        Format::Junit => {
            let mut s = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
            s.push_str("<testsuite name=\"gaincert check\" tests=\"1\" failures=\"0\" errors=\"1\">\n");
            let _ = writeln!(s, "  <testcase name=\"input\" classname=\"gaincert.check\">");
            let _ = writeln!(
                s,
                "    <error message=\"{}\" type=\"bad_input\">{}</error>",
                xml_escape(&e.to_string()),
                xml_escape(&e.to_string())
            );
            s.push_str("  </testcase>\n</testsuite>\n");
            Some(s)
        }
        Format::Github => {
            let mut props = format!("file={}", gh_property(&file));
            if let Some((l, c)) = e.line_col {
                let _ = write!(props, ",line={l},col={c}");
            }
            Some(format!(
                "::error {props},title={}::{}\n",
                gh_property("gaincert: bad input"),
                gh_data(&e.to_string())
            ))
        }
    }
}

fn status(c: &CheckResult) -> &'static str {
    if c.passed { "PASS" } else { "FAIL" }
}

fn summary(r: &CheckReport) -> String {
    if r.passed {
        format!("PASS: {} of {} checks passed", r.checks, r.checks)
    } else {
        format!("FAIL: {} of {} checks failed", r.failures, r.checks)
    }
}

fn unit_kp(r: &CheckReport, joint: &str) -> (&'static str, &'static str) {
    match r.gains.kinds.get(joint) {
        Some(crate::model::JointKind::Prismatic) => ("N/m", "N·s/m"),
        _ => ("N·m/rad", "N·m·s/rad"),
    }
}

/// The human summary.
pub fn human(r: &CheckReport) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "gaincert check: study `{}` ({})", r.study, r.study_file);
    let what = match &r.gains.format {
        super::GainFormat::GaincertJson => "gaincert JSON".to_owned(),
        super::GainFormat::Ros2Control { controller } => format!("ros2_control, controller `{controller}`"),
    };
    let _ = writeln!(s, "gains: {} ({what})", r.gains.file);
    for (j, kp) in &r.gains.kp {
        let (u, v) = unit_kp(r, j);
        let kv = r.gains.kv.get(j).copied().unwrap_or(f64::NAN);
        let _ = writeln!(s, "  {j}: Kp = {kp} {u}, Kv = {kv} {v}");
    }
    let st = &r.settings;
    let bound = if st.bound == "structured" {
        "structured bound"
    } else {
        "eq. (19)"
    };
    let _ = write!(
        s,
        "H0 = {} m/N, margin {}, {bound}, singular margin ≥ {} rad",
        st.h0_m_per_n, st.margin_relative, st.min_singular_margin_rad
    );
    if let (Some(b), Some(p)) = (&st.baseline, st.max_regression_percent) {
        let _ = write!(s, ", baseline {b} (allowed fall {p} %)");
    }
    s.push('\n');
    for n in &r.notes {
        let kind = match n.severity {
            Severity::Notice => "note",
            Severity::Warning => "warning",
        };
        let at = n.pos.map(|p| format!(":{}:{}", p.line, p.column)).unwrap_or_default();
        let _ = writeln!(s, "{kind}: {}{at}: {}", n.file, n.message);
    }
    let width = r
        .trajectories
        .iter()
        .flat_map(|t| &t.checks)
        .map(|c| c.id.len())
        .max()
        .unwrap_or(0);
    for t in &r.trajectories {
        let _ = writeln!(s, "\ntrajectory `{}`:", t.name);
        for c in &t.checks {
            let at = c
                .pos
                .map(|p| format!(" ({}:{}:{})", r.gains.file, p.line, p.column))
                .unwrap_or_default();
            let _ = writeln!(s, "  {}  {:<width$}  {}{at}", status(c), c.id, c.message);
        }
    }
    let _ = writeln!(s, "\n{}", summary(r));
    s
}

/// The JSON report.
pub fn json(r: &CheckReport) -> String {
    // Serialising plain data to a String cannot fail.
    serde_json::to_string_pretty(r).unwrap_or_default() + "\n"
}

/// Escapes text for XML 1.0 attribute values and character data. Characters XML 1.0 cannot hold
/// (C0 controls other than tab, newline, carriage return) become U+FFFD.
pub fn xml_escape(text: &str) -> String {
    let mut s = String::with_capacity(text.len());
    for ch in text.chars() {
        match ch {
            '&' => s.push_str("&amp;"),
            '<' => s.push_str("&lt;"),
            '>' => s.push_str("&gt;"),
            '"' => s.push_str("&quot;"),
            '\'' => s.push_str("&apos;"),
            '\n' => s.push_str("&#10;"),
            '\r' => s.push_str("&#13;"),
            '\t' => s.push_str("&#9;"),
            c if (c as u32) < 0x20 || c == '\u{FFFE}' || c == '\u{FFFF}' => s.push('\u{FFFD}'),
            c => s.push(c),
        }
    }
    s
}

/// JUnit XML.
pub fn junit(r: &CheckReport) -> String {
    let mut s = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        s,
        "<testsuite name=\"{}\" tests=\"{}\" failures=\"{}\" errors=\"0\">",
        xml_escape(&format!("gaincert check {}", r.study)),
        r.checks,
        r.failures
    );
    s.push_str("  <properties>\n");
    let st = &r.settings;
    let mut props: Vec<(&str, String)> = vec![
        ("study_file", r.study_file.clone()),
        ("gains_file", r.gains.file.clone()),
        ("gains_sha256", r.gains.sha256.clone()),
        ("h0_m_per_n", st.h0_m_per_n.to_string()),
        ("margin_relative", st.margin_relative.to_string()),
        ("bound", st.bound.to_owned()),
        ("min_singular_margin_rad", st.min_singular_margin_rad.to_string()),
    ];
    if let (Some(b), Some(p)) = (&st.baseline, st.max_regression_percent) {
        props.push(("baseline", b.clone()));
        props.push(("max_regression_percent", p.to_string()));
    }
    for (k, v) in props {
        let _ = writeln!(s, "    <property name=\"{k}\" value=\"{}\"/>", xml_escape(&v));
    }
    s.push_str("  </properties>\n");
    for t in &r.trajectories {
        let classname = xml_escape(&format!("gaincert.check.{}.{}", r.study, t.name));
        for c in &t.checks {
            if c.passed {
                let _ = writeln!(s, "  <testcase name=\"{}\" classname=\"{classname}\"/>", c.id);
            } else {
                let at = c
                    .pos
                    .map(|p| format!("{}:{}:{}: ", r.gains.file, p.line, p.column))
                    .unwrap_or_default();
                let _ = writeln!(s, "  <testcase name=\"{}\" classname=\"{classname}\">", c.id);
                let _ = writeln!(
                    s,
                    "    <failure message=\"{}\" type=\"{}\">{}</failure>",
                    xml_escape(&c.message),
                    c.id,
                    xml_escape(&format!("{at}{}", c.message))
                );
                s.push_str("  </testcase>\n");
            }
        }
    }
    let mut out = String::new();
    for n in &r.notes {
        let at = n.pos.map(|p| format!(":{}:{}", p.line, p.column)).unwrap_or_default();
        let _ = writeln!(out, "{}{at}: {}", n.file, n.message);
    }
    let _ = write!(out, "{}", summary(r));
    let _ = writeln!(s, "  <system-out>{}</system-out>", xml_escape(&out));
    s.push_str("</testsuite>\n");
    s
}

/// Escapes the message of a workflow command.
pub fn gh_data(text: &str) -> String {
    text.replace('%', "%25").replace('\r', "%0D").replace('\n', "%0A")
}

/// Escapes a property value of a workflow command.
pub fn gh_property(text: &str) -> String {
    gh_data(text).replace(':', "%3A").replace(',', "%2C")
}

/// GitHub Actions workflow commands.
pub fn github(r: &CheckReport) -> String {
    let mut s = String::new();
    let gains = gh_property(&r.gains.file);
    for n in &r.notes {
        match n.severity {
            // Ignored `i: 0`-style keys are in every ros2_control file: log lines, not annotations.
            Severity::Notice => {
                let at = n.pos.map(|p| format!(":{}:{}", p.line, p.column)).unwrap_or_default();
                let _ = writeln!(s, "gaincert: note: {}{at}: {}", n.file, n.message);
            }
            Severity::Warning => {
                let at = n
                    .pos
                    .map(|p| format!(",line={},col={}", p.line, p.column))
                    .unwrap_or_default();
                let _ = writeln!(
                    s,
                    "::warning file={}{at},title=gaincert::{}",
                    gh_property(&n.file),
                    gh_data(&n.message)
                );
            }
        }
    }
    for t in &r.trajectories {
        for c in &t.checks {
            if c.passed {
                let _ = writeln!(s, "gaincert: PASS {}/{}: {}", t.name, c.id, c.message);
            } else {
                let title = gh_property(&format!("gaincert check failed: {} ({})", c.id, t.name));
                let (file, at) = match c.pos {
                    Some(p) => (gains.clone(), format!(",line={},col={}", p.line, p.column)),
                    // Not about one gain entry (the singular margin depends on robot and path).
                    None if c.id == super::SINGULAR_MARGIN || c.id == super::BASELINE_SINGULAR_MARGIN => {
                        (gh_property(&r.study_file), String::new())
                    }
                    None => (gains.clone(), String::new()),
                };
                let _ = writeln!(s, "::error file={file}{at},title={title}::{}", gh_data(&c.message));
            }
        }
    }
    let _ = writeln!(s, "gaincert: {}", summary(r));
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xml_escape_covers_markup_and_controls() {
        assert_eq!(
            xml_escape("a<b>&\"c'\n\u{1}"),
            "a&lt;b&gt;&amp;&quot;c&apos;&#10;\u{FFFD}"
        );
    }

    #[test]
    fn workflow_command_escapes() {
        assert_eq!(gh_data("50% a\nb"), "50%25 a%0Ab");
        assert_eq!(gh_property("a:b,c"), "a%3Ab%2Cc");
    }
}
