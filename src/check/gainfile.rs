//! Proposed gain files as people have them: gaincert JSON (`{"kp": {…}, "kv": {…}}`) and
//! ros2_control controller YAML (see [`super::ros2`]), validated against the study's chain.
//!
//! ros2_control → analysis: `p` → Kp, `d` → Kv (the PD law of eq. 8 with an effort command
//! interface: N·m/rad and N·m·s/rad). Every other key of a gains entry (`i`, clamps, feed-forward,
//! anti-windup) is outside the analysed law and is reported as a [`Note`], never dropped silently.

use super::ros2::{self, ControllerDto, GainEntry, Pos};
use crate::input::InputError;
use crate::input::sha256_hex;
use crate::model::gains::{self, Gains, GainsError};
use crate::model::{Chain, JointKind};

use serde::Serialize;
use std::collections::BTreeMap;

use std::path::{Path, PathBuf};

/// Which format the gain file is in.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(tag = "format", rename_all = "snake_case")]
pub enum GainFormat {
    /// gaincert gains JSON.
    GaincertJson,
    /// A ros2_control parameter file.
    Ros2Control {
        /// The controller whose gains were read.
        controller: String,
    },
}

/// How much a note matters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Severity {
    /// For information.
    Notice,
    /// Something the analysis does not cover and that changes the closed loop (a non-zero
    /// integral gain).
    Warning,
}

/// A remark about the input that is not a failure.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Note {
    /// Notice or warning.
    pub severity: Severity,
    /// The file it is about.
    pub file: String,
    /// The joint, when about one gains entry.
    pub joint: Option<String>,
    /// Where in the file.
    pub pos: Option<Pos>,
    /// The remark.
    pub message: String,
}

/// A loaded, validated proposed gain file.
#[derive(Debug, Clone)]
pub struct GainFile {
    /// The file as given on the command line.
    pub path: PathBuf,
    /// Its bytes (hashed into the certificate).
    pub bytes: Vec<u8>,
    /// Its format.
    pub format: GainFormat,
    /// The gains in chain order.
    pub gains: Gains,
    /// Position of each joint's gain entry (YAML: the `<joint>:` key under `gains`; JSON: the
    /// joint's key under `kp`): where annotations point.
    pub entries: BTreeMap<String, Pos>,
    /// Parts of the file the analysis does not use, and other remarks.
    pub notes: Vec<Note>,
}

impl GainFile {
    /// SHA-256 of the file's bytes.
    pub fn sha256(&self) -> String {
        sha256_hex(&self.bytes)
    }
}

/// Loads a proposed gain file for `chain`: `.json` is gaincert JSON, `.yaml`/`.yml` a
/// ros2_control parameter file whose controller is `controller` (required when the file holds
/// several controllers with gains).
pub fn load(path: &Path, chain: &Chain, controller: Option<&str>) -> Result<GainFile, InputError> {
    let bytes = crate::input::read_bytes(path, crate::settings::MAX_INPUT_FILE_BYTES)?;
    let text = std::str::from_utf8(&bytes).map_err(|_| InputError::new(path, None, "file is not valid UTF-8 text"))?;
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let (format, gains, entries, notes) = match ext.as_str() {
        "json" => {
            if controller.is_some() {
                return Err(InputError::new(
                    "--controller",
                    None,
                    "only for ros2_control YAML gain files; a gaincert JSON file holds one set of gains",
                ));
            }
            let (g, e) = load_json(path, text, chain)?;
            (GainFormat::GaincertJson, g, e, Vec::new())
        }
        "yaml" | "yml" => load_ros2(path, text, chain, controller)?,
        _ => {
            return Err(InputError::new(
                path,
                None,
                "expected a gaincert gains file (.json) or a ros2_control parameter file (.yaml, .yml)",
            ));
        }
    };
    Ok(GainFile {
        path: path.to_path_buf(),
        bytes,
        format,
        gains,
        entries,
        notes,
    })
}

fn load_json(path: &Path, text: &str, chain: &Chain) -> Result<(Gains, BTreeMap<String, Pos>), InputError> {
    let g = gains::load_json(path, text, chain)?;
    let entries = chain
        .joints
        .iter()
        .filter_map(|j| {
            gains::locate_key(text, "kp", &j.name).map(|(line, column)| (j.name.clone(), Pos { line, column }))
        })
        .collect();
    Ok((g, entries))
}

type Loaded = (GainFormat, Gains, BTreeMap<String, Pos>, Vec<Note>);

/// An error about `field` of the file at `path`, at `pos` when known.
fn field_error(path: &Path, field: &str, msg: impl Into<String>, pos: Option<Pos>) -> InputError {
    let e = InputError::new(path, Some(field), msg);
    match pos {
        Some(p) => e.at(p.line, p.column),
        None => e,
    }
}

fn load_ros2(path: &Path, text: &str, chain: &Chain, wanted: Option<&str>) -> Result<Loaded, InputError> {
    let file = ros2::parse(path, text)?;
    let c = select_controller(path, &file, wanted)?;
    let prefix = format!("{}.ros__parameters", c.name);
    let params = &c.params;
    let (gains_pos, entries) = params.gains.as_ref().expect("candidates have gains");
    check_params(path, &prefix, params)?;
    let gfield = format!("{prefix}.gains");
    let known = chain.joint_names().join(", ");
    let read = read_entries(path, chain, params, entries, &gfield, &known)?;
    if let Some(missing) = chain.joints.iter().find(|j| !read.kp.contains_key(&j.name)) {
        return Err(field_error(
            path,
            &gfield,
            format!(
                "no gains for joint `{}`; every chain joint needs `{{p: …, d: …}}` (joints: {known})",
                missing.name
            ),
            *gains_pos,
        ));
    }
    let g = Gains::from_named(chain, &read.kp, &read.kv).map_err(|(field, e)| {
        // Unreachable for values checked in `pd`, kept as an error rather than a panic.
        let joint = match &e {
            GainsError::UnknownJoint { joint, .. }
            | GainsError::Missing(joint)
            | GainsError::NotPositive { joint, .. } => joint.clone(),
        };
        let key = if field == "kp" { "p" } else { "d" };
        field_error(
            path,
            &format!("{gfield}.{joint}.{key}"),
            e.to_string(),
            read.pos.get(&joint).copied(),
        )
    })?;
    Ok((
        GainFormat::Ros2Control {
            controller: c.name.clone(),
        },
        g,
        read.pos,
        read.notes,
    ))
}

/// The controller whose gains are read: `wanted`, or the only one with a `gains` block.
fn select_controller<'f>(
    path: &Path,
    file: &'f ros2::ParamFile,
    wanted: Option<&str>,
) -> Result<&'f ControllerDto, InputError> {
    let candidates: Vec<&ControllerDto> = file.nodes.iter().filter(|n| n.params.gains.is_some()).collect();
    let list = || {
        if candidates.is_empty() {
            "none".to_owned()
        } else {
            candidates
                .iter()
                .map(|c| format!("`{}`", c.name))
                .collect::<Vec<_>>()
                .join(", ")
        }
    };
    let trim = |s: &str| s.trim_start_matches('/').to_owned();
    if let Some(w) = wanted {
        return candidates
            .iter()
            .find(|c| trim(&c.name) == trim(w))
            .copied()
            .ok_or_else(|| {
                InputError::new(
                    path,
                    None,
                    format!(
                        "no controller `{w}` with a `gains` block; controllers with gains: {}",
                        list()
                    ),
                )
            });
    }
    match candidates.as_slice() {
        [c] => Ok(c),
        [] => {
            if let Some(n) = file.nodes.iter().find(|n| n.params.dotted_gains_key.is_some()) {
                let (p, k) = n.params.dotted_gains_key.as_ref().expect("filtered on is_some");
                return Err(field_error(
                    path,
                    &format!("{}.ros__parameters.{k}", n.name),
                    "dotted gain parameter names are not read; write the nested form `gains: {<joint>: {p: …, d: …}}`",
                    *p,
                ));
            }
            Err(InputError::new(
                path,
                None,
                "no controller with a `gains` block; expected `<controller>: {ros__parameters: {gains: {<joint>: {p: …, d: …}}}}`",
            ))
        }
        _ => Err(InputError::new(
            path,
            None,
            format!(
                "several controllers have a `gains` block: {}; choose one with --controller NAME",
                list()
            ),
        )),
    }
}

/// The chosen controller's parameters besides the gains: no dotted gain names, and an
/// `effort` command interface when one is named.
fn check_params(path: &Path, prefix: &str, params: &ros2::ParamsDto) -> Result<(), InputError> {
    if let Some((p, k)) = &params.dotted_gains_key {
        return Err(field_error(
            path,
            &format!("{prefix}.{k}"),
            "dotted gain parameter names are not read; put this gain in the nested `gains` block",
            *p,
        ));
    }
    // Gains of a velocity- or position-command loop are not joint stiffnesses: the analysis of
    // S = J Kp⁻¹ Jᵀ needs Kp in N·m/rad, which only an effort loop has.
    let interfaces: Option<(Option<Pos>, Vec<String>, &str)> = params
        .command_interfaces
        .as_ref()
        .map(|(p, v)| (*p, v.clone(), "command_interfaces"))
        .or_else(|| {
            params
                .command_interface
                .as_ref()
                .map(|(p, v)| (*p, vec![v.clone()], "command_interface"))
        });
    if let Some((p, list, key)) = interfaces
        && !list.iter().any(|i| i == "effort")
    {
        return Err(field_error(
            path,
            &format!("{prefix}.{key}"),
            format!(
                "the gains drive the {list:?} command interface(s); only an `effort` loop's p and d are the joint \
                 stiffness Kp (N·m/rad) and damping Kv the analysis needs"
            ),
            p,
        ));
    }
    Ok(())
}

/// The gains entries of a controller, by joint name.
struct ReadGains {
    kp: BTreeMap<String, f64>,
    kv: BTreeMap<String, f64>,
    /// Position of each entry's key.
    pos: BTreeMap<String, Pos>,
    notes: Vec<Note>,
}

/// Reads the gains entries (under `gfield`): chain joints listed in the controller's `joints`,
/// valid p and d, and a note for the keys the analysis ignores.
fn read_entries(
    path: &Path,
    chain: &Chain,
    params: &ros2::ParamsDto,
    entries: &[GainEntry],
    gfield: &str,
    known: &str,
) -> Result<ReadGains, InputError> {
    let mut read = ReadGains {
        kp: BTreeMap::new(),
        kv: BTreeMap::new(),
        pos: BTreeMap::new(),
        notes: Vec::new(),
    };
    for e in entries {
        let jf = format!("{gfield}.{}", e.joint);
        let Some(j) = chain.joint_index(&e.joint) else {
            return Err(field_error(
                path,
                &jf,
                format!("`{}` is not a joint of the chain (joints: {known})", e.joint),
                e.key_pos,
            ));
        };
        if let Some((jp, joints)) = &params.joints
            && !joints.contains(&e.joint)
        {
            let line = jp.map(|p| format!(" (line {})", p.line)).unwrap_or_default();
            return Err(field_error(
                path,
                &jf,
                format!(
                    "joint `{}` has gains but is not in the controller's `joints` list{line}: {joints:?}",
                    e.joint
                ),
                e.key_pos,
            ));
        }
        let (p_value, d_value) = pd(path, &jf, e, chain.joints[j].kind)?;
        read.kp.insert(e.joint.clone(), p_value);
        read.kv.insert(e.joint.clone(), d_value);
        if let Some(p) = e.key_pos {
            read.pos.insert(e.joint.clone(), p);
        }
        if let Some(n) = ignored_note(path, &jf, e)? {
            read.notes.push(n);
        }
    }
    Ok(read)
}

/// p and d of one entry: required, finite and > 0.
fn pd(path: &Path, jf: &str, e: &GainEntry, kind: JointKind) -> Result<(f64, f64), InputError> {
    let (kp_unit, kv_unit) = match kind {
        JointKind::Revolute => ("N·m/rad", "N·m·s/rad"),
        JointKind::Prismatic => ("N/m", "N·s/m"),
    };
    let get = |key: &str, v: &Option<serde_saphyr::Spanned<f64>>, what: &str, unit: &str| -> Result<f64, InputError> {
        match v {
            None => Err(field_error(
                path,
                &format!("{jf}.{key}"),
                format!("missing: the {what} ({unit}) is required (ros2_control would default it to 0)"),
                e.key_pos,
            )),
            Some(s) if s.value.is_finite() && s.value > 0.0 => Ok(s.value),
            Some(s) => Err(field_error(
                path,
                &format!("{jf}.{key}"),
                format!("expected the {what} as a finite number > 0 ({unit}), got {}", s.value),
                Pos::of(&s.referenced).or(e.key_pos),
            )),
        }
    };
    Ok((
        get("p", &e.pid.p, "proportional gain Kp", kp_unit)?,
        get("d", &e.pid.d, "derivative gain Kv", kv_unit)?,
    ))
}

/// Validates the keys the analysis does not use and reports them in one note.
fn ignored_note(path: &Path, jf: &str, e: &GainEntry) -> Result<Option<Note>, InputError> {
    let items = ignored_items(path, jf, e)?;
    if items.is_empty() {
        return Ok(None);
    }
    let integral = e.pid.i.as_ref().map(|s| s.value).filter(|&i| i != 0.0);
    let (severity, message) = match integral {
        Some(i) => (
            Severity::Warning,
            format!(
                "gains.{}: the integral gain i = {i} is NOT covered: the certificate analyses the PD law (p → Kp, d → Kv, \
                 eq. 8) only; also ignored: {}",
                e.joint,
                items.join(", ")
            ),
        ),
        None => (
            Severity::Notice,
            format!(
                "gains.{}: ignored by the analysis (PD law: p → Kp, d → Kv): {}",
                e.joint,
                items.join(", ")
            ),
        ),
    };
    Ok(Some(Note {
        severity,
        file: path.display().to_string(),
        joint: Some(e.joint.clone()),
        pos: e.key_pos,
        message,
    }))
}

/// The ignored keys of one entry as `key = value`, validated: numbers not NaN (and finite
/// except the clamps), one clamp generation, min ≤ max, a known anti-windup strategy.
fn ignored_items(path: &Path, jf: &str, e: &GainEntry) -> Result<Vec<String>, InputError> {
    let g = &e.pid;
    let mut items = numeric_items(path, jf, e)?;
    if g.i_clamp.is_some() && (g.i_clamp_max.is_some() || g.i_clamp_min.is_some()) {
        return Err(field_error(
            path,
            &format!("{jf}.i_clamp"),
            "give either the symmetric `i_clamp` or `i_clamp_max`/`i_clamp_min`, not both generations",
            e.key_pos,
        ));
    }
    for (lo, hi, name) in [
        (&g.i_clamp_min, &g.i_clamp_max, "i_clamp"),
        (&g.u_clamp_min, &g.u_clamp_max, "u_clamp"),
    ] {
        if let (Some(lo), Some(hi)) = (lo, hi)
            && lo.value > hi.value
        {
            return Err(field_error(
                path,
                &format!("{jf}.{name}_min"),
                format!("{name}_min = {} is above {name}_max = {}", lo.value, hi.value),
                Pos::of(&lo.referenced).or(e.key_pos),
            ));
        }
    }
    if let Some(s) = &g.antiwindup_strategy {
        if !["none", "back_calculation", "conditional_integration"].contains(&s.value.as_str()) {
            return Err(field_error(
                path,
                &format!("{jf}.antiwindup_strategy"),
                format!(
                    "expected `none`, `back_calculation` or `conditional_integration`, got {:?}",
                    s.value
                ),
                Pos::of(&s.referenced).or(e.key_pos),
            ));
        }
        items.push(format!("antiwindup_strategy = {}", s.value));
    }
    for (key, v) in [
        ("antiwindup", g.antiwindup),
        ("angle_wraparound", g.angle_wraparound),
        ("normalize_error", g.normalize_error),
    ] {
        if let Some(b) = v {
            items.push(format!("{key} = {b}"));
        }
    }
    Ok(items)
}

/// The ignored numeric keys of one entry as `key = value`: not NaN, finite except the clamps.
fn numeric_items(path: &Path, jf: &str, e: &GainEntry) -> Result<Vec<String>, InputError> {
    let mut items: Vec<String> = Vec::new();
    // p and d are the analysed gains (see `pd`).
    for (key, v) in e.pid.numeric().into_iter().skip(2) {
        if let Some(s) = v {
            // Clamps may be ±.inf (their ros2_control defaults); NaN is never meaningful.
            let clamp = key.contains("clamp");
            if s.value.is_nan() || (!clamp && !s.value.is_finite()) {
                let expected = if clamp {
                    "a number (±.inf allowed)"
                } else {
                    "a finite number"
                };
                return Err(field_error(
                    path,
                    &format!("{jf}.{key}"),
                    format!("expected {expected}, got {}", s.value),
                    Pos::of(&s.referenced).or(e.key_pos),
                ));
            }
            items.push(format!("{key} = {}", s.value));
        }
    }
    Ok(items)
}
