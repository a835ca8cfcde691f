//! The files of `gaincert scan`: the configurations it reads (a CSV of joint values, a grid or
//! seeded random samples of the joint-limit box), the per-configuration rows it writes (CSV or
//! JSON Lines) and its human summaries.

use super::metrics::{PointMetrics, SensitivityProblem};
use super::scan::{BoxBound, JointBox, ScanRow, ScanSummary, grid_config, random_config, scan_indexed};
use crate::input::InputError;
use crate::input::InputLog;
use crate::kinematics::TaskSpace;
use crate::model::Chain;
use crate::output::{AtomicFile, CsvTable, OutputError, json_line};
use rayon::prelude::*;
use serde::ser::{Serialize, SerializeMap, Serializer};
use std::path::Path;

/// Where a scan's configurations come from.
#[derive(Debug, Clone, PartialEq)]
pub enum ConfigSource {
    /// Listed configurations, chain order, `dof` values each (from [`read_configs`]).
    Listed(Vec<f64>),
    /// A grid of the joint-limit box with `per_joint` points per joint, `count` in all.
    Grid {
        /// Points per joint.
        per_joint: u64,
        /// per_joint^dof.
        count: u64,
    },
    /// `count` uniform random configurations of the box from `seed`.
    Random {
        /// Seed.
        seed: u64,
        /// Configurations.
        count: u64,
    },
}

impl ConfigSource {
    /// Number of configurations for a chain of `dof` joints.
    pub fn count(&self, dof: usize) -> u64 {
        match self {
            Self::Listed(q) => (q.len() / dof.max(1)) as u64,
            Self::Grid { count, .. } | Self::Random { count, .. } => *count,
        }
    }

    /// Writes configuration `i` into `q` (length dof).
    pub fn config(&self, bx: &JointBox, i: u64, q: &mut [f64]) {
        let n = q.len();
        match self {
            Self::Listed(c) => q.copy_from_slice(&c[i as usize * n..(i as usize + 1) * n]),
            Self::Grid { per_joint, .. } => grid_config(bx, *per_joint as usize, i, q),
            Self::Random { seed, .. } => random_config(bx, *seed, i, q),
        }
    }
}

/// The format of the per-configuration rows, from the output file's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RowFormat {
    /// `.csv`: a header of joint names then the metrics.
    Csv,
    /// `.jsonl`: one object per configuration, keyed by joint name.
    Jsonl,
}

impl RowFormat {
    /// `.csv` or `.jsonl`; `None` for any other name.
    pub fn from_path(path: &Path) -> Option<Self> {
        match path.extension().and_then(|e| e.to_str()) {
            Some("csv") => Some(Self::Csv),
            Some("jsonl") => Some(Self::Jsonl),
            _ => None,
        }
    }
}

/// One row of a `.jsonl` scan file: the joint values by name, then the metrics.
struct JsonRow<'a> {
    names: &'a [String],
    q: &'a [f64],
    m: &'a PointMetrics,
}

impl Serialize for JsonRow<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let m = self.m;
        let mut map = s.serialize_map(Some(self.q.len() + 7))?;
        for (name, v) in self.names.iter().zip(self.q) {
            map.serialize_entry(name, v)?;
        }
        map.serialize_entry("x", &m.world_tip_m[0])?;
        map.serialize_entry("y", &m.world_tip_m[1])?;
        map.serialize_entry("z", &m.world_tip_m[2])?;
        map.serialize_entry("sigma_min_s", &m.sigma_min_s)?;
        map.serialize_entry("sigma_max_s", &m.sigma_max_s)?;
        map.serialize_entry("sigma_min_j", &m.sigma_min_j)?;
        map.serialize_entry("manipulability", &m.manipulability)?;
        map.end()
    }
}

/// The rows file of a scan, written atomically as the chunks arrive.
#[derive(Debug)]
pub struct RowWriter {
    file: AtomicFile,
    format: RowFormat,
    names: Vec<String>,
}

impl RowWriter {
    /// Starts `path` for the joints of `chain` (the CSV header is written here).
    pub fn create(path: &Path, format: RowFormat, chain: &Chain) -> Result<Self, OutputError> {
        let mut file = AtomicFile::create(path).map_err(|e| OutputError::io(path, e))?;
        let names: Vec<String> = chain.joints.iter().map(|j| j.name.clone()).collect();
        if format == RowFormat::Csv {
            let mut t = CsvTable::new();
            t.cells(names.iter().map(String::as_str));
            t.cells([
                "x",
                "y",
                "z",
                "sigma_min_s",
                "sigma_max_s",
                "sigma_min_j",
                "manipulability",
            ]);
            t.end_row();
            let header = t.finish(&path.display().to_string())?;
            file.write_all(&header).map_err(|e| OutputError::io(path, e))?;
        }
        Ok(Self { file, format, names })
    }

    /// The bytes of consecutive rows.
    fn encode(&self, rows: &[ScanRow]) -> Result<Vec<u8>, OutputError> {
        let n = self.names.len();
        match self.format {
            RowFormat::Csv => {
                let mut t = CsvTable::with_capacity(rows.len() * 200);
                for (q, m) in rows {
                    t.numbers(&q[..n]).numbers(&m.world_tip_m);
                    t.numbers(&[m.sigma_min_s, m.sigma_max_s, m.sigma_min_j, m.manipulability]);
                    t.end_row();
                }
                t.finish("scan rows")
            }
            RowFormat::Jsonl => {
                let mut buf = Vec::with_capacity(rows.len() * 200);
                for (q, m) in rows {
                    let row = JsonRow {
                        names: &self.names,
                        q: &q[..n],
                        m,
                    };
                    json_line(&mut buf, &row).map_err(|cause| OutputError::Json {
                        what: "scan rows".into(),
                        cause,
                    })?;
                }
                Ok(buf)
            }
        }
    }

    /// Appends rows in order (encoded in parallel).
    pub fn write(&mut self, rows: &[ScanRow]) -> Result<(), OutputError> {
        let parts: Vec<Vec<u8>> = rows
            .par_chunks(4096)
            .map(|c| self.encode(c))
            .collect::<Result<_, _>>()?;
        for p in parts {
            self.file
                .write_all(&p)
                .map_err(|e| OutputError::io(self.file.path(), e))?;
        }
        Ok(())
    }

    /// Renames the file into place.
    pub fn commit(self) -> Result<(), OutputError> {
        let path = self.file.path().to_path_buf();
        self.file.commit().map_err(|e| OutputError::io(&path, e))
    }
}

/// Scans the configurations of `source`, writing their rows to `rows` if given; returns the
/// summary.
pub fn scan_to(
    chain: &Chain,
    prob: &SensitivityProblem,
    source: &ConfigSource,
    mut rows: Option<RowWriter>,
) -> Result<ScanSummary, OutputError> {
    let n = chain.dof();
    let bx = JointBox::from_limits(chain);
    let mut summary = ScanSummary::new();
    scan_indexed(
        chain,
        prob,
        source.count(n),
        |i, q| source.config(&bx, i, q),
        |_, chunk: &[ScanRow]| -> Result<(), OutputError> {
            for (q, m) in chunk {
                summary.add(&q[..n], m);
            }
            match rows.as_mut() {
                Some(w) => w.write(chunk),
                None => Ok(()),
            }
        },
    )?;
    if let Some(w) = rows {
        w.commit()?;
    }
    Ok(summary)
}

/// The one-line summary of a scan (and the rows file, if written).
pub fn summary_text(s: &ScanSummary, chain: &Chain, task: TaskSpace, rows: Option<&Path>) -> String {
    let mut t = format!(
        "{} configurations of `{}` (task {}): min σmin(S) {:.6e} m/N, max σmax(S) {:.6e} m/N, min σmin(J) {:.6e} m/rad, min manipulability {:.6e}\n",
        s.count,
        chain.name,
        task.name(),
        s.min_sigma_min_s,
        s.max_sigma_max_s,
        s.min_sigma_min_j,
        s.min_manipulability
    );
    if let Some(p) = rows {
        t += &format!("wrote {}\n", p.display());
    }
    t
}

/// The summary of a branch-and-bound run with relative tolerance `tolerance`.
pub fn bound_text(b: &BoxBound, chain: &Chain, task: TaskSpace, tolerance: f64) -> String {
    format!(
        "σmin(S) over the joint-limit box of `{}` ({} joints, task {}): certified lower bound {:.6e} m/N, best sample {:.6e} m/N\n  {} boxes; {}\n",
        chain.name,
        chain.dof(),
        task.name(),
        b.lower_bound,
        b.best_sample,
        b.boxes,
        if b.converged {
            format!("gap within {tolerance} relative")
        } else {
            "box budget spent before the gap closed (bound is loose)".into()
        }
    )
}

/// Column of each chain joint in a configurations CSV header (any order, each joint once).
fn header_columns(path: &Path, header: &csv::StringRecord, chain: &Chain) -> Result<Vec<usize>, InputError> {
    let mut col_of = vec![usize::MAX; chain.dof()];
    for (c, h) in header.iter().enumerate() {
        let Some(j) = chain.joint_index(h) else {
            return Err(InputError::new(
                path,
                Some(h),
                format!(
                    "`{h}` is not a joint of the chain (joints: {})",
                    chain.joint_names().join(", ")
                ),
            )
            .at(1, c + 1));
        };
        if col_of[j] != usize::MAX {
            return Err(InputError::new(path, Some(h), "joint appears twice in the header").at(1, c + 1));
        }
        col_of[j] = c;
    }
    if let Some(j) = col_of.iter().position(|&c| c == usize::MAX) {
        return Err(InputError::new(path, Some(&chain.joints[j].name), "joint missing from the header").at(1, 1));
    }
    Ok(col_of)
}

/// Reads a configurations CSV (header = joint names in any order) into chain-ordered rows.
pub fn read_configs(path: &Path, chain: &Chain, log: &mut InputLog) -> Result<Vec<f64>, InputError> {
    let text = log.read(path)?;
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let header = rdr
        .headers()
        .map_err(|e| InputError::new(path, None, format!("malformed CSV header: {e}")).at(1, 1))?
        .clone();
    let col_of = header_columns(path, &header, chain)?;
    let mut out = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map(|p| p.line() as usize).unwrap_or(0);
            InputError::new(path, None, format!("malformed CSV row: {e}")).at(line, 1)
        })?;
        let line = rec.position().map(|p| p.line() as usize).unwrap_or(0);
        for (j, &c) in col_of.iter().enumerate() {
            let cell = rec.get(c).unwrap_or("");
            let joint = Some(chain.joints[j].name.as_str());
            let v: f64 = cell.parse().map_err(|_| {
                InputError::new(path, joint, format!("expected a number, got {cell:?}")).at(line, c + 1)
            })?;
            if !v.is_finite() {
                return Err(
                    InputError::new(path, joint, format!("expected a finite number, got {cell}")).at(line, c + 1),
                );
            }
            out.push(v);
        }
    }
    if out.is_empty() {
        return Err(InputError::new(
            path,
            None,
            "no configurations (the file has only a header)",
        ));
    }
    Ok(out)
}
