//! sweep.csv, sweep.json and the summary printed on stdout.

use super::grid::Param;
use super::{Cell, SweepResult, contour};
use crate::output::{self, CsvTable, OutputError};
use std::path::{Path, PathBuf};

/// The `snake_case` name serde gives a value (a verdict or reason).
fn name<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|j| j.as_str().map(str::to_owned))
        .unwrap_or_default()
}

/// sweep.csv: one row per cell, y outer and x inner; empty fields where a value is missing.
pub fn csv(result: &SweepResult) -> CsvTable {
    let mut t = CsvTable::with_capacity(result.cells.len() * 120);
    t.cells(Param::ALL.map(Param::column))
        .cells([
            "verdict",
            "reason",
            "spectral_radius",
            "eq19_certified",
            "sampled_certified",
        ])
        .end_row();
    for c in &result.cells {
        for p in Param::ALL {
            t.number(c.point.get(p));
        }
        t.cell(&name(&c.verdict)).cell(&name(&c.reason));
        match c.spectral_radius {
            Some(r) => t.number(r),
            None => t.cell(""),
        };
        t.cell(if c.eq19_certified { "true" } else { "false" });
        t.cell(c.sampled_certified.map_or("", |s| if s { "true" } else { "false" }));
        t.end_row();
    }
    t
}

/// sweep.json (schema `gaincert.sweep.v1`): the result with the study's input files.
pub fn json(result: &SweepResult, inputs: &crate::input::InputLog) -> serde_json::Value {
    let mut v = serde_json::json!({ "schema": "gaincert.sweep.v1" });
    if let (Some(o), Ok(serde_json::Value::Object(r))) = (v.as_object_mut(), serde_json::to_value(result)) {
        o.extend(r);
        o.insert("inputs".into(), serde_json::json!(inputs.files));
    }
    v
}

/// Writes sweep.csv and sweep.json into `dir` (created if missing); returns their paths.
pub fn write(result: &SweepResult, inputs: &crate::input::InputLog, dir: &Path) -> Result<Vec<PathBuf>, OutputError> {
    std::fs::create_dir_all(dir).map_err(|e| OutputError::io(dir, e))?;
    let (c, j) = (dir.join("sweep.csv"), dir.join("sweep.json"));
    csv(result).write_to(&c)?;
    output::write_json(&j, &json(result, inputs))?;
    Ok(vec![c, j])
}

/// The boundaries along the grid: where ρ crosses 1, where eq. (19) stops certifying, and the
/// sampled-data certificate's largest H0, as lines of text.
fn boundaries(r: &SweepResult) -> Vec<String> {
    let mut out = Vec::new();
    let x = r.grid.x();
    let field = |f: &dyn Fn(&Cell) -> Option<f64>| r.cells.iter().map(f).collect::<Vec<_>>();
    let rho = field(&|c| c.spectral_radius.map(|v| v - 1.0));
    match r.grid.y() {
        None => {
            let c = contour::crossings(x, &rho);
            out.push(format!("ρ = 1 at {} = {}", x.parameter.column(), list(&c)));
        }
        Some(y) => {
            let s = contour::segments(x, y, &rho);
            out.push(format!("ρ = 1 contour: {} segments", s.len()));
        }
    }
    for b in &r.eq19 {
        out.push(format!(
            "eq. (19) certifies H0 < {:.6e} m/N at gain scale {}",
            b.max_certified_h0_m_per_n, b.gain_scale
        ));
    }
    for b in &r.sampled {
        let p = &b.point;
        let at = format!(
            "k_e = {} N/m, μ = {}, T = {} s, gain scale {}",
            p.stiffness_n_per_m, p.friction_coefficient, p.controller_period_s, p.gain_scale
        );
        out.push(match (&b.error, b.certified_h0_m_per_n) {
            (Some(e), _) => format!("sampled-data certificate at {at}: not computed ({e})"),
            (None, Some(h)) => format!("sampled-data certificate at {at}: H0 ≤ {h:.6e} m/N"),
            (None, None) => format!("sampled-data certificate at {at}: no H0 certified"),
        });
    }
    out
}

fn list(v: &[f64]) -> String {
    if v.is_empty() {
        return "none in the range".into();
    }
    v.iter().map(|x| format!("{x:.6e}")).collect::<Vec<_>>().join(", ")
}

/// The summary printed on stdout: counts, boundaries and the files written.
pub fn summary(r: &SweepResult, files: &[PathBuf]) -> String {
    let c = &r.counts;
    let axes: Vec<String> = (r.grid.axes.iter())
        .map(|a| format!("{} × {}", a.parameter.column(), a.values.len()))
        .collect();
    let mut t = format!(
        "gaincert {} sweep — study `{}`, {} ({} cells)\n",
        r.tool_version,
        r.study,
        axes.join(" by "),
        r.cells.len()
    );
    t += &format!(
        "simulated: {} stable, {} unstable, {} inconclusive; ρ < 1 in {} cells; eq. (19) certifies {} cells\n",
        c.stable, c.unstable, c.inconclusive, c.spectral_radius_below_one, c.eq19_certified
    );
    for l in boundaries(r) {
        t += &format!("{l}\n");
    }
    let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
    t += &format!("wrote {}\n", names.join(", "));
    t
}
