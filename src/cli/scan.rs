//! `gaincert scan`.

use super::{Outcome, ScanArgs, TaskArg};
use crate::analysis::SensitivityProblem;
use crate::analysis::scan::{
    JointBox, ScanRow, ScanSummary, branch_and_bound, grid_config, random_config, scan_indexed,
};
use crate::kinematics::TaskSpace;
use crate::model::Chain;
use crate::report::AtomicFile;
use crate::input::InputError;
use crate::input::InputLog;
use crate::study::dto::RobotRefDto;
use crate::study::{load_gains, load_robot};
use anyhow::{Context, bail};
use rayon::prelude::*;
use std::fmt::Write as _;
use std::path::Path;

#[derive(Clone, Copy, PartialEq)]
enum RowFormat {
    Csv,
    Jsonl,
}

pub(super) fn run(a: ScanArgs) -> anyhow::Result<Outcome> {
    let mut log = InputLog::default();
    let robot = RobotRefDto {
        file: a.robot.display().to_string(),
        base_link: a.base.clone(),
        tip_link: a.tip.clone(),
        tip_offset_m: a.tip_offset_m.as_ref().map(|v| [v[0], v[1], v[2]]),
    };
    let chain = load_robot(Path::new("--robot"), Path::new(""), &robot, &mut log)?;
    let gains = load_gains(&a.gains, &chain, &mut log)?;
    let task = match a.task {
        TaskArg::PlanarXy => TaskSpace::PlanarXy,
        TaskArg::Translation => TaskSpace::Translation,
        TaskArg::Full => {
            let l = a
                .characteristic_length_m
                .ok_or_else(|| InputError::new("--characteristic-length-m", None, "required with --task full"))?;
            TaskSpace::Full {
                characteristic_length_m: crate::input::positive(Path::new("--characteristic-length-m"), "", l)?,
            }
        }
    };
    let prob = SensitivityProblem {
        task,
        compliance: gains.compliance(),
        directions: Vec::new(),
    };
    let bx = JointBox::from_limits(&chain);
    let n = chain.dof();

    if a.bound {
        if !(a.tolerance.is_finite() && a.tolerance > 0.0) {
            return Err(InputError::new("--tolerance", None, "expected a number > 0").into());
        }
        let b = branch_and_bound(&chain, &prob, &bx, a.tolerance, a.max_boxes);
        if a.json {
            println!("{}", serde_json::to_string_pretty(&b)?);
        } else {
            println!(
                "σmin(S) over the joint-limit box of `{}` ({} joints, task {}): certified lower bound {:.6e} m/N, best sample {:.6e} m/N",
                chain.name,
                n,
                task.name(),
                b.lower_bound,
                b.best_sample
            );
            println!(
                "  {} boxes; {}",
                b.boxes,
                if b.converged {
                    format!("gap within {} relative", a.tolerance)
                } else {
                    "box budget spent before the gap closed (bound is loose)".into()
                }
            );
        }
        return Ok(Outcome::Pass);
    }

    // The configuration source: (count, generator).
    let configs: Option<Vec<f64>> = match &a.configs {
        Some(p) => Some(read_configs(p, &chain, &mut log)?),
        None => None,
    };
    let count: u64 = if let Some(c) = &configs {
        (c.len() / n) as u64
    } else if let Some(g) = a.grid {
        if g == 0 {
            return Err(InputError::new("--grid", None, "expected at least 1 point per joint").into());
        }
        g.checked_pow(n as u32)
            .filter(|&c| c <= 1 << 40)
            .ok_or_else(|| InputError::new("--grid", None, format!("{g}^{n} configurations is too many")))?
    } else if let Some(r) = a.random {
        r
    } else if a.joint_box {
        bail!(InputError::new(
            "--box",
            None,
            "give one of --grid N, --random N --seed S or --bound"
        ));
    } else {
        bail!(InputError::new(
            "scan",
            None,
            "give --configs FILE.csv or --box with --grid, --random or --bound"
        ));
    };
    let seed = a.seed.unwrap_or(0);
    let make_q = |i: u64, q: &mut [f64]| {
        if let Some(c) = &configs {
            q.copy_from_slice(&c[i as usize * n..(i as usize + 1) * n]);
        } else if let Some(g) = a.grid {
            grid_config(&bx, g as usize, i, q);
        } else {
            random_config(&bx, seed, i, q);
        }
    };
    let format = match &a.out {
        Some(p) if p.extension().and_then(|e| e.to_str()) == Some("jsonl") => RowFormat::Jsonl,
        Some(p) if p.extension().and_then(|e| e.to_str()) == Some("csv") => RowFormat::Csv,
        Some(p) => return Err(InputError::new(p, None, "the output file must end in .csv or .jsonl").into()),
        None => RowFormat::Csv,
    };
    let mut file = match &a.out {
        Some(p) => Some(AtomicFile::create(p).with_context(|| format!("cannot create {}", p.display()))?),
        None => None,
    };
    let names: Vec<String> = chain.joints.iter().map(|j| j.name.clone()).collect();
    if let (Some(f), RowFormat::Csv) = (file.as_mut(), format) {
        let header = format!(
            "{},x,y,z,sigma_min_s,sigma_max_s,sigma_min_j,manipulability\n",
            names.join(",")
        );
        f.write_all(header.as_bytes())?;
    }
    let mut summary = ScanSummary::new();
    scan_indexed(
        &chain,
        &prob,
        count,
        make_q,
        |_, rows: &[ScanRow]| -> anyhow::Result<()> {
            for (q, m) in rows {
                summary.add(&q[..n], m);
            }
            if let Some(f) = file.as_mut() {
                // Format in parallel, write in order.
                let parts: Vec<String> = rows
                    .par_chunks(4096)
                    .map(|c| format_rows(c, n, &names, format))
                    .collect();
                for p in parts {
                    f.write_all(p.as_bytes())?;
                }
            }
            Ok(())
        },
    )?;
    if let Some(f) = file {
        f.commit()?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!(
            "{} configurations of `{}` (task {}): min σmin(S) {:.6e} m/N, max σmax(S) {:.6e} m/N, min σmin(J) {:.6e} m/rad, min manipulability {:.6e}",
            summary.count,
            chain.name,
            task.name(),
            summary.min_sigma_min_s,
            summary.max_sigma_max_s,
            summary.min_sigma_min_j,
            summary.min_manipulability
        );
        if let Some(p) = &a.out {
            println!("wrote {}", p.display());
        }
    }
    Ok(Outcome::Pass)
}

fn format_rows(rows: &[ScanRow], n: usize, names: &[String], format: RowFormat) -> String {
    let mut s = String::with_capacity(rows.len() * 200);
    for (q, m) in rows {
        match format {
            RowFormat::Csv => {
                for v in &q[..n] {
                    let _ = write!(s, "{v},");
                }
                let _ = writeln!(
                    s,
                    "{},{},{},{},{},{},{}",
                    m.world_tip_m[0],
                    m.world_tip_m[1],
                    m.world_tip_m[2],
                    m.sigma_min_s,
                    m.sigma_max_s,
                    m.sigma_min_j,
                    m.manipulability
                );
            }
            RowFormat::Jsonl => {
                s.push('{');
                for (k, v) in q[..n].iter().enumerate() {
                    let _ = write!(s, "\"{}\":{},", names[k], json_num(*v));
                }
                let _ = writeln!(
                    s,
                    "\"x\":{},\"y\":{},\"z\":{},\"sigma_min_s\":{},\"sigma_max_s\":{},\"sigma_min_j\":{},\"manipulability\":{}}}",
                    json_num(m.world_tip_m[0]),
                    json_num(m.world_tip_m[1]),
                    json_num(m.world_tip_m[2]),
                    json_num(m.sigma_min_s),
                    json_num(m.sigma_max_s),
                    json_num(m.sigma_min_j),
                    json_num(m.manipulability)
                );
            }
        }
    }
    s
}

/// JSON has no NaN/∞: write null.
fn json_num(v: f64) -> String {
    if v.is_finite() { format!("{v}") } else { "null".into() }
}

/// Reads a configurations CSV (header = joint names in any order) into chain-ordered rows.
fn read_configs(path: &Path, chain: &Chain, log: &mut InputLog) -> Result<Vec<f64>, InputError> {
    let text = log.read(path)?;
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let header = rdr
        .headers()
        .map_err(|e| InputError::new(path, None, format!("malformed CSV header: {e}")).at(1, 1))?
        .clone();
    let n = chain.dof();
    let mut col_of = vec![usize::MAX; n];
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
    let mut out = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map(|p| p.line() as usize).unwrap_or(0);
            InputError::new(path, None, format!("malformed CSV row: {e}")).at(line, 1)
        })?;
        let line = rec.position().map(|p| p.line() as usize).unwrap_or(0);
        for (j, &c) in col_of.iter().enumerate() {
            let cell = rec.get(c).unwrap_or("");
            let v: f64 = cell.parse().map_err(|_| {
                InputError::new(
                    path,
                    Some(&chain.joints[j].name),
                    format!("expected a number, got {cell:?}"),
                )
                .at(line, c + 1)
            })?;
            if !v.is_finite() {
                return Err(InputError::new(
                    path,
                    Some(&chain.joints[j].name),
                    format!("expected a finite number, got {cell}"),
                )
                .at(line, c + 1));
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
