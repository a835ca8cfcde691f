//! `gaincert scan`: maps the arguments to [`crate::analysis::scan_files`] and
//! [`crate::analysis::scan::branch_and_bound`], and prints their summaries.

use super::{Outcome, ScanArgs, TaskArg};
use crate::analysis::SensitivityProblem;
use crate::analysis::scan::{JointBox, branch_and_bound};
use crate::analysis::scan_files::{self, ConfigSource, RowFormat, RowWriter};
use crate::input::InputError;
use crate::input::InputLog;
use crate::kinematics::TaskSpace;
use crate::model::Chain;
use crate::output;
use crate::study::dto::RobotRefDto;
use crate::study::{load_gains, load_robot};
use std::path::Path;

pub(super) fn run(a: ScanArgs) -> anyhow::Result<Outcome> {
    let mut log = InputLog::default();
    let robot = RobotRefDto {
        file: a.robot.display().to_string(),
        base_link: a.base.clone(),
        tip_link: a.tip.clone(),
        tip_offset_m: a.tip_offset_m,
    };
    let chain = load_robot(
        Path::new("--robot"),
        &crate::input::Folder::working_directory(),
        &robot,
        &mut log,
    )?;
    let gains = load_gains(&a.gains, &chain, &mut log)?;
    let task = task_space(&a)?;
    let prob = SensitivityProblem {
        task,
        compliance: gains.compliance(),
        directions: Vec::new(),
    };
    if a.bound {
        if !(a.tolerance.is_finite() && a.tolerance > 0.0) {
            return Err(InputError::new("--tolerance", None, "expected a number > 0").into());
        }
        let b = branch_and_bound(&chain, &prob, &JointBox::from_limits(&chain), a.tolerance, a.max_boxes);
        if a.json {
            output::print_json(&b)?;
        } else {
            output::print_text(&scan_files::bound_text(&b, &chain, task, a.tolerance));
        }
        return Ok(Outcome::Pass);
    }
    let source = config_source(&a, &chain, &mut log)?;
    check_row_count(&a, source.count(chain.dof()), chain.dof())?;
    let rows = match &a.out {
        Some(p) => {
            let format = RowFormat::from_path(p)
                .ok_or_else(|| InputError::new(p, None, "the output file must end in .csv or .jsonl"))?;
            Some(RowWriter::create(p, format, &chain)?)
        }
        None => None,
    };
    let summary = scan_files::scan_to(&chain, &prob, &source, rows)?;
    if a.json {
        output::print_json(&summary)?;
    } else {
        output::print_text(&scan_files::summary_text(&summary, &chain, task, a.out.as_deref()));
    }
    Ok(Outcome::Pass)
}

/// `--task` and `--characteristic-length-m`.
fn task_space(a: &ScanArgs) -> Result<TaskSpace, InputError> {
    Ok(match a.task {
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
    })
}

/// Refuses a scan of more than `--max-rows` configurations before anything is written, naming
/// the flag that asked for them and the output's estimated size.
fn check_row_count(a: &ScanArgs, count: u64, dof: usize) -> Result<(), InputError> {
    if count <= a.max_rows {
        return Ok(());
    }
    let flag = if a.grid.is_some() {
        "--grid"
    } else if a.random.is_some() {
        "--random"
    } else {
        "--configs"
    };
    // A row holds the joints, the tip's x, y, z and four metrics, about 18 bytes each.
    let bytes = count as f64 * (dof + 7) as f64 * 18.0;
    let size = if a.out.is_some() {
        format!(" (about {:.1} GB of rows)", bytes / 1e9)
    } else {
        String::new()
    };
    Err(InputError::new(
        flag,
        None,
        format!(
            "{count} configurations{size} is more than --max-rows {}: use fewer, or raise --max-rows if this is meant",
            a.max_rows
        ),
    ))
}

/// `--configs FILE`, or `--box` with `--grid N` or `--random N --seed S`.
fn config_source(a: &ScanArgs, chain: &Chain, log: &mut InputLog) -> Result<ConfigSource, InputError> {
    let n = chain.dof();
    if let Some(p) = &a.configs {
        return Ok(ConfigSource::Listed(scan_files::read_configs(p, chain, log)?));
    }
    if let Some(g) = a.grid {
        if g == 0 {
            return Err(InputError::new("--grid", None, "expected at least 1 point per joint"));
        }
        let count = g
            .checked_pow(n as u32)
            .filter(|&c| c <= 1 << 40)
            .ok_or_else(|| InputError::new("--grid", None, format!("{g}^{n} configurations is too many")))?;
        return Ok(ConfigSource::Grid { per_joint: g, count });
    }
    if let Some(count) = a.random {
        if count == 0 {
            return Err(InputError::new("--random", None, "expected at least 1 configuration"));
        }
        let seed = a.seed.unwrap_or(0);
        return Ok(ConfigSource::Random { seed, count });
    }
    Err(if a.joint_box {
        InputError::new("--box", None, "give one of --grid N, --random N --seed S or --bound")
    } else {
        InputError::new(
            "scan",
            None,
            "give --configs FILE.csv or --box with --grid, --random or --bound",
        )
    })
}
