//! The audit summary: counts, the worst trajectories, every bad input with its reason, and a
//! histogram of the certified H0 (eq. 19) as SVG with the requested H0 drawn on it.

use super::row::{AuditVerdict, Row};
use plotters::prelude::*;
use std::fmt::Write;

/// Number of histogram bins.
pub const BINS: usize = 40;

/// A trajectory among the worst.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Worst {
    /// Input id.
    pub id: String,
    /// Largest certified H0 by eq. (19) (m/N).
    pub max_h0_m_per_n: f64,
    /// Time of the smallest σmin(S) (s).
    pub argmin_t_s: Option<f64>,
    /// Guaranteed distance to a singularity (rad).
    pub singular_margin_rad: Option<f64>,
}

/// Counts and extremes of an audit's rows.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Summary {
    /// Rows.
    pub rows: usize,
    /// The criterion of `pass` and `fail` (`eq19`, `sampled` or `both`).
    pub criterion: String,
    /// Requested H0 certified by the criterion.
    pub pass: usize,
    /// Not certified.
    pub fail: usize,
    /// Bad inputs.
    pub error: usize,
    /// Certified by the structured bound (a superset of `pass` up to rounding).
    pub pass_structured: usize,
    /// Rows whose refinement did not reach the tolerance within the sample budget.
    pub not_converged: usize,
    /// Trajectories whose commanded tip enters the wall (sampled criteria only).
    pub contact: usize,
    /// Of those, the ones whose requested H0 is certified for the sampled loop.
    pub contact_sampled_certified: usize,
    /// Smallest, median and largest sampled-certified H0 over the trajectories with contact
    /// (m/N; 0 where none is certified).
    pub max_h0_sampled_quantiles_m_per_n: Option<[f64; 3]>,
    /// The requested H0 (m/N).
    pub h0_m_per_n: f64,
    /// Smallest, median and largest certified H0 over the audited trajectories (m/N).
    pub max_h0_quantiles_m_per_n: Option<[f64; 3]>,
    /// Total samples evaluated by the certificates.
    pub samples: u64,
    /// The trajectories with the smallest certified H0 (ties by id).
    pub worst: Vec<Worst>,
    /// Every bad input: (id, reason).
    pub errors: Vec<(String, String)>,
}

/// Summarises rows for the requested H0, listing the `worst_n` worst trajectories.
pub fn summarize(rows: &[Row], h0_m_per_n: f64, criterion: &str, worst_n: usize) -> Summary {
    let count = |v: AuditVerdict| rows.iter().filter(|r| r.verdict == v).count();
    let mut ok: Vec<&Row> = rows.iter().filter(|r| r.verdict != AuditVerdict::Error).collect();
    ok.sort_by(|a, b| {
        let (x, y) = (a.max_h0_m_per_n.unwrap_or(0.0), b.max_h0_m_per_n.unwrap_or(0.0));
        x.total_cmp(&y).then_with(|| a.id.cmp(&b.id))
    });
    let q = |f: f64| {
        ok[((ok.len() - 1) as f64 * f).round() as usize]
            .max_h0_m_per_n
            .unwrap_or(0.0)
    };
    let contact: Vec<&Row> = rows.iter().filter(|r| r.contact == Some(true)).collect();
    let mut sampled: Vec<f64> = contact
        .iter()
        .map(|r| r.max_h0_sampled_m_per_n.unwrap_or(0.0))
        .collect();
    sampled.sort_by(f64::total_cmp);
    let qs = |f: f64| sampled[((sampled.len() - 1) as f64 * f).round() as usize];
    Summary {
        rows: rows.len(),
        criterion: criterion.to_owned(),
        contact: contact.len(),
        contact_sampled_certified: contact.iter().filter(|r| r.sampled_certified == Some(true)).count(),
        max_h0_sampled_quantiles_m_per_n: (!sampled.is_empty()).then(|| [qs(0.0), qs(0.5), qs(1.0)]),
        pass: count(AuditVerdict::Pass),
        fail: count(AuditVerdict::Fail),
        error: count(AuditVerdict::Error),
        pass_structured: rows.iter().filter(|r| r.pass_structured == Some(true)).count(),
        not_converged: rows.iter().filter(|r| r.converged == Some(false)).count(),
        h0_m_per_n,
        max_h0_quantiles_m_per_n: (!ok.is_empty()).then(|| [q(0.0), q(0.5), q(1.0)]),
        samples: rows.iter().filter_map(|r| r.samples).sum(),
        worst: ok
            .iter()
            .take(worst_n)
            .map(|r| Worst {
                id: r.id.clone(),
                max_h0_m_per_n: r.max_h0_m_per_n.unwrap_or(0.0),
                argmin_t_s: r.argmin_t_s,
                singular_margin_rad: r.singular_margin_rad,
            })
            .collect(),
        errors: rows
            .iter()
            .filter(|r| r.verdict == AuditVerdict::Error)
            .map(|r| (r.id.clone(), r.error.clone()))
            .collect(),
    }
}

impl Summary {
    /// The human summary.
    pub fn text(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{} trajectories: {} pass, {} fail, {} bad input (requested H0 = {:e} m/N, criterion {})",
            self.rows, self.pass, self.fail, self.error, self.h0_m_per_n, self.criterion
        );
        if self.criterion != "eq19" {
            let _ = writeln!(
                s,
                "sampled-data certificate: {} trajectories enter the wall, {} of them certified at the requested H0 \
                 (the others have no contact loop to certify)",
                self.contact, self.contact_sampled_certified
            );
            if let Some([lo, med, hi]) = self.max_h0_sampled_quantiles_m_per_n {
                let _ = writeln!(
                    s,
                    "sampled-certified H0 over those: min {lo:.4e}, median {med:.4e}, max {hi:.4e} m/N"
                );
            }
        }
        let _ = writeln!(s, "structured bound certifies {} of them", self.pass_structured);
        if let Some([lo, med, hi]) = self.max_h0_quantiles_m_per_n {
            let _ = writeln!(
                s,
                "certified H0 (eq. 19): min {lo:.4e}, median {med:.4e}, max {hi:.4e} m/N"
            );
        }
        if self.not_converged > 0 {
            let _ = writeln!(
                s,
                "{} certificates did not reach the tolerance within the sample budget (their bounds hold, but are looser)",
                self.not_converged
            );
        }
        if !self.worst.is_empty() {
            let _ = writeln!(s, "worst trajectories (smallest certified H0):");
            for w in &self.worst {
                let _ = write!(s, "  {}  H0 < {:.4e} m/N", w.id, w.max_h0_m_per_n);
                if let Some(t) = w.argmin_t_s {
                    let _ = write!(s, "  (min σmin(S) at t = {t:.4} s)");
                }
                if let Some(m) = w.singular_margin_rad {
                    let _ = write!(s, "  singular margin {m:.3e} rad");
                }
                s.push('\n');
            }
        }
        s
    }

    /// The bad inputs and why each is bad (for stderr; empty when there are none).
    pub fn errors_text(&self) -> String {
        let mut s = String::new();
        if !self.errors.is_empty() {
            let _ = writeln!(s, "bad inputs:");
            for (id, e) in &self.errors {
                let _ = writeln!(s, "  {id}: {e}");
            }
        }
        s
    }
}

/// Histogram counts of the certified H0 over [0, x_max): `BINS` equal bins, and x_max.
/// x_max covers every value and the requested H0 (5 % headroom).
pub fn histogram(rows: &[Row], h0_m_per_n: f64) -> (Vec<u32>, f64) {
    let vals: Vec<f64> = rows
        .iter()
        .filter(|r| r.verdict != AuditVerdict::Error)
        .filter_map(|r| r.max_h0_m_per_n)
        .collect();
    let top = vals.iter().copied().fold(h0_m_per_n, f64::max);
    let x_max = if top > 0.0 { 1.05 * top } else { 1.0 };
    let mut bins = vec![0u32; BINS];
    for v in vals {
        let i = ((v / x_max) * BINS as f64).floor();
        bins[(i.max(0.0) as usize).min(BINS - 1)] += 1;
    }
    (bins, x_max)
}

/// The histogram of certified H0 as an SVG document, with the requested H0 as a vertical line.
pub fn histogram_svg(rows: &[Row], h0_m_per_n: f64, title: &str) -> Result<String, String> {
    // plotters lays text out with registered fonts only (no system fonts): the shipped one.
    crate::output::fonts::register_fonts()?;
    let (bins, x_max) = histogram(rows, h0_m_per_n);
    let y_max = bins.iter().copied().max().unwrap_or(0).max(1);
    let y_top = y_max + y_max.div_ceil(10);
    let w = x_max / BINS as f64;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 520)).into_drawing_area();
        let e = |e: DrawingAreaErrorKind<_>| e.to_string();
        root.fill(&WHITE).map_err(e)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (crate::output::fonts::FAMILY, 20))
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(64)
            .build_cartesian_2d(0f64..x_max, 0u32..y_top)
            .map_err(e)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_desc("largest certified H0, eq. 19 (m/N)")
            .y_desc("trajectories")
            .x_label_formatter(&|x| format!("{x:.2e}"))
            .draw()
            .map_err(e)?;
        let bar = RGBColor(70, 110, 180).filled();
        chart
            .draw_series(
                bins.iter()
                    .enumerate()
                    .filter(|(_, c)| **c > 0)
                    .map(|(i, &c)| Rectangle::new([(i as f64 * w, 0), ((i + 1) as f64 * w, c)], bar)),
            )
            .map_err(e)?
            .label("trajectories per bin")
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], bar));
        let red = RGBColor(200, 30, 30);
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(h0_m_per_n, 0), (h0_m_per_n, y_top)],
                red.stroke_width(3),
            )))
            .map_err(e)?
            .label(format!("requested H0 = {h0_m_per_n:e} m/N: bars left of it fail"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], red.stroke_width(3)));
        chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE.mix(0.9))
            .draw()
            .map_err(e)?;
        root.present().map_err(e)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(id: &str, h: Option<f64>, v: AuditVerdict) -> Row {
        let mut r = Row::bad(id.into(), if v == AuditVerdict::Error { "broken" } else { "" });
        r.verdict = v;
        r.max_h0_m_per_n = h;
        r
    }

    #[test]
    fn counts_worst_and_bins() {
        let rows = vec![
            row("a", Some(3e-4), AuditVerdict::Pass),
            row("b", Some(1e-4), AuditVerdict::Fail),
            row("c", None, AuditVerdict::Error),
            row("d", Some(1e-4), AuditVerdict::Fail),
            row("e", Some(4e-4), AuditVerdict::Pass),
        ];
        let s = summarize(&rows, 2e-4, "eq19", 2);
        assert_eq!((s.rows, s.pass, s.fail, s.error), (5, 2, 2, 1));
        assert_eq!(s.worst.iter().map(|w| w.id.as_str()).collect::<Vec<_>>(), ["b", "d"]);
        assert_eq!(s.errors, vec![("c".to_string(), "broken".to_string())]);
        assert_eq!(s.max_h0_quantiles_m_per_n, Some([1e-4, 3e-4, 4e-4]));
        let (bins, x_max) = histogram(&rows, 2e-4);
        assert!((x_max - 4.2e-4).abs() < 1e-18);
        assert_eq!(bins.iter().sum::<u32>(), 4);
        // 1e-4 / 4.2e-4 · 40 = 9.52 → bin 9; 3e-4 → 28.57 → 28; 4e-4 → 38.1 → 38.
        assert_eq!((bins[9], bins[28], bins[38]), (2, 1, 1));
        let svg = histogram_svg(&rows, 2e-4, "audit").unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("requested H0 = 2e-4 m/N"),
            "{svg}"
        );
        // Three bars drawn, as rectangles of the bar colour.
        assert_eq!(
            svg.matches("fill=\"#466EB4\"").count(),
            3 + 1,
            "3 bars + the legend swatch"
        );
    }
}
