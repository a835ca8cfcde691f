//! ros2_control parameter files: the PID gains of a controller,
//! `<controller>.ros__parameters.gains.<joint>.{p, d, i, …}`.
//!
//! The file is a ROS 2 parameter file: top-level keys are node names (or namespaces holding
//! nodes), each node's parameters sit under `ros__parameters`. A controller is any node whose
//! parameters hold a `gains` mapping. Everything outside the gains blocks is ROS's business and
//! is skipped; inside a gains entry every key must be one control_toolbox's PID or a
//! ros2_controllers controller accepts (`deny_unknown_fields`), because a misspelt gain that is
//! silently ignored is the failure this check exists to catch.
//!
//! Parsing is two-staged: serde DTOs with source positions ([`Spanned`]) from `serde-saphyr`
//! (duplicate keys are errors), then validation against the chain in [`super::gainfile`].

use crate::input::InputError;
use serde::Deserialize;
use serde::de::{self, DeserializeSeed, IgnoredAny, MapAccess, Visitor};
use serde_saphyr::{Location, Spanned};
use std::cell::RefCell;
use std::fmt;
use std::path::Path;

/// A 1-based line and column in a text file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, serde::Serialize)]
pub struct Pos {
    /// Line, from 1.
    pub line: usize,
    /// Column, from 1.
    pub column: usize,
}

impl Pos {
    /// The position of a parser location (`None` when the parser does not know it).
    pub fn of(l: &Location) -> Option<Pos> {
        (l.line() > 0).then(|| Pos {
            line: l.line() as usize,
            column: (l.column() as usize).max(1),
        })
    }
}

/// One joint's PID block as control_toolbox and ros2_controllers spell it. All keys are
/// optional in the file; `p` and `d` are required by the validation (ros2_control would default
/// them to 0, which is no stiffness at all).
///
/// Generations: `i_clamp` (ROS 1 / early ROS 2 joint_trajectory_controller, symmetric clamp),
/// `i_clamp_max`/`i_clamp_min` with `antiwindup` (control_toolbox PidROS), and the newer
/// `u_clamp_*`, `antiwindup_strategy`, `tracking_time_constant`, `error_deadband`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidGainsDto {
    /// Proportional gain → Kp (N·m/rad for an effort interface).
    pub p: Option<Spanned<f64>>,
    /// Derivative gain → Kv (N·m·s/rad).
    pub d: Option<Spanned<f64>>,
    /// Integral gain: not part of the analysed PD law (reported, never dropped silently).
    pub i: Option<Spanned<f64>>,
    /// Symmetric integral clamp (older generation).
    pub i_clamp: Option<Spanned<f64>>,
    /// Upper integral clamp.
    pub i_clamp_max: Option<Spanned<f64>>,
    /// Lower integral clamp.
    pub i_clamp_min: Option<Spanned<f64>>,
    /// Upper output clamp.
    pub u_clamp_max: Option<Spanned<f64>>,
    /// Lower output clamp.
    pub u_clamp_min: Option<Spanned<f64>>,
    /// Velocity feed-forward scale (joint_trajectory_controller).
    pub ff_velocity_scale: Option<Spanned<f64>>,
    /// Feed-forward gain (pid_controller).
    pub feedforward_gain: Option<Spanned<f64>>,
    /// Anti-windup flag (control_toolbox before `antiwindup_strategy`).
    pub antiwindup: Option<bool>,
    /// `none`, `back_calculation` or `conditional_integration`.
    pub antiwindup_strategy: Option<Spanned<String>>,
    /// Back-calculation time constant (s).
    pub tracking_time_constant: Option<Spanned<f64>>,
    /// Error band in which integration stops.
    pub error_deadband: Option<Spanned<f64>>,
    /// Wrap angle errors (pid_controller).
    pub angle_wraparound: Option<bool>,
    /// Wrap angle errors (older joint_trajectory_controller).
    pub normalize_error: Option<bool>,
}

/// The numeric keys of [`PidGainsDto`], for messages.
pub const NUMERIC_KEYS: [&str; 12] = [
    "p",
    "d",
    "i",
    "i_clamp",
    "i_clamp_max",
    "i_clamp_min",
    "u_clamp_max",
    "u_clamp_min",
    "ff_velocity_scale",
    "feedforward_gain",
    "tracking_time_constant",
    "error_deadband",
];

impl PidGainsDto {
    /// The numeric keys with their values, in [`NUMERIC_KEYS`] order (`p` and `d` first).
    pub fn numeric(&self) -> [(&'static str, &Option<Spanned<f64>>); 12] {
        let values = [
            &self.p,
            &self.d,
            &self.i,
            &self.i_clamp,
            &self.i_clamp_max,
            &self.i_clamp_min,
            &self.u_clamp_max,
            &self.u_clamp_min,
            &self.ff_velocity_scale,
            &self.feedforward_gain,
            &self.tracking_time_constant,
            &self.error_deadband,
        ];
        std::array::from_fn(|k| (NUMERIC_KEYS[k], values[k]))
    }
}

/// One `gains.<joint>` entry with the positions of its key and value.
#[derive(Debug)]
pub struct GainEntry {
    /// The joint name as written.
    pub joint: String,
    /// Where the `<joint>:` key is: the line a reviewer changes.
    pub key_pos: Option<Pos>,
    /// The PID block.
    pub pid: PidGainsDto,
}

/// A node's `ros__parameters` as far as the check needs them.
#[derive(Debug, Default)]
pub struct ParamsDto {
    /// Position of the `gains` key, with the entries in file order.
    pub gains: Option<(Option<Pos>, Vec<GainEntry>)>,
    /// `joints` (joint_trajectory_controller, effort controllers) and its position.
    pub joints: Option<(Option<Pos>, Vec<String>)>,
    /// `command_interfaces` (joint_trajectory_controller) and its position.
    pub command_interfaces: Option<(Option<Pos>, Vec<String>)>,
    /// `command_interface` (pid_controller) and its position.
    pub command_interface: Option<(Option<Pos>, String)>,
    /// A dotted parameter name under `gains.` (`gains.joint1.p: …`), which this reader does not
    /// interpret: reported instead of ignored.
    pub dotted_gains_key: Option<(Option<Pos>, String)>,
}

/// A controller found in the file.
#[derive(Debug)]
pub struct ControllerDto {
    /// Node path as written (`umn_controller`, `/ns/umn_controller`, `ns/umn_controller`).
    pub name: String,
    /// Position of the node's key.
    pub name_pos: Option<Pos>,
    /// Its parameters (with a `gains` block).
    pub params: ParamsDto,
}

/// Nodes of a parameter file, flattened, in file order.
#[derive(Debug, Default)]
pub struct ParamFile {
    /// Every node with `ros__parameters`, controllers or not.
    pub nodes: Vec<ControllerDto>,
}

/// Parses a ROS 2 parameter file. Syntax errors, wrong types, duplicate keys and unknown keys in
/// a gains entry are [`InputError`]s with the file, the field path and line:column.
pub fn parse(path: &Path, text: &str) -> Result<ParamFile, InputError> {
    let mut opts = serde_saphyr::options::Options::default();
    opts.with_snippet = false;
    // YAML requires unique keys; a repeated gain would otherwise silently win or lose.
    opts.duplicate_keys = serde_saphyr::options::DuplicateKeyPolicy::Error;
    let ctx = Ctx::default();
    let mut last = String::new();
    let res = serde_saphyr::with_deserializer_from_str_with_options(text, opts, |de| {
        let mut track = serde_path_to_error::Track::new();
        let r = NodeSeed {
            ctx: &ctx,
            prefix: String::new(),
        }
        .deserialize(serde_path_to_error::Deserializer::new(de, &mut track));
        if r.is_err() {
            // serde_path_to_error sees the derived gains struct's field names; the node/joint part
            // of the path comes from our own visitors (`ctx`), whose span-carrying keys it cannot see.
            // A `Spanned<T>` adds a synthetic `value` segment below the field.
            let path = track.path();
            let mut segs = path
                .iter()
                .rev()
                .skip_while(|s| matches!(s, serde_path_to_error::Segment::Map { key } if key == "value"));
            if let Some(serde_path_to_error::Segment::Map { key }) = segs.next() {
                last = key.clone();
            }
        }
        r
    });
    let nodes = match res {
        Ok(n) => n,
        Err(e) => {
            let loc = e.location();
            let mut msg = e.without_snippet().to_string();
            if let Some(i) = msg.rfind(" at line ") {
                msg.truncate(i);
            }
            // serde-saphyr's advice names its own option, which a user cannot set.
            if let Some(i) = msg.find(", set DuplicateKeyPolicy") {
                msg.truncate(i);
                msg.push_str(" (each key may appear once in a mapping)");
            }
            let mut field: Vec<String> = ctx.path.borrow().clone();
            if !last.is_empty() && last != "value" && field.last() != Some(&last) {
                field.push(last.clone());
            }
            if NUMERIC_KEYS.contains(&last.as_str()) && msg.starts_with("expected string scalar") {
                // serde-saphyr's wording when a sequence or mapping stands where a number belongs.
                msg = "expected a number".into();
            }
            let field = field.join(".");
            let err = InputError::new(path, (!field.is_empty()).then_some(field.as_str()), msg);
            return Err(match loc.as_ref().and_then(Pos::of) {
                Some(p) => err.at(p.line, p.column),
                None => err,
            });
        }
    };
    Ok(ParamFile { nodes })
}

/// The path of keys being read, for error messages (left in place when an error unwinds).
#[derive(Default)]
struct Ctx {
    path: RefCell<Vec<String>>,
}

impl Ctx {
    fn push(&self, k: &str) {
        self.path.borrow_mut().push(k.to_owned());
    }
    fn pop(&self) {
        self.path.borrow_mut().pop();
    }
}

/// A node or namespace mapping: `ros__parameters` or child nodes.
struct NodeSeed<'a> {
    ctx: &'a Ctx,
    prefix: String,
}

impl<'de> DeserializeSeed<'de> for NodeSeed<'_> {
    type Value = Vec<ControllerDto>;
    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_map(self)
    }
}

impl<'de> Visitor<'de> for NodeSeed<'_> {
    type Value = Vec<ControllerDto>;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a mapping of node names to `ros__parameters` (a ROS 2 parameter file)")
    }

    fn visit_unit<E: de::Error>(self) -> Result<Self::Value, E> {
        // An empty document: no nodes (reported later as "no controller with gains").
        Ok(Vec::new())
    }

    fn visit_map<A: MapAccess<'de>>(self, mut m: A) -> Result<Self::Value, A::Error> {
        let mut out = Vec::new();
        while let Some(k) = m.next_key::<Spanned<String>>()? {
            self.ctx.push(&k.value);
            if k.value == "ros__parameters" {
                let params = m.next_value_seed(ParamsSeed { ctx: self.ctx })?;
                out.push(ControllerDto {
                    name: self.prefix.clone(),
                    name_pos: None,
                    params,
                });
            } else {
                let name = if self.prefix.is_empty() {
                    k.value.clone()
                } else {
                    format!("{}/{}", self.prefix, k.value)
                };
                let mut children = m.next_value_seed(NodeSeed {
                    ctx: self.ctx,
                    prefix: name,
                })?;
                for c in children.iter_mut().filter(|c| c.name_pos.is_none()) {
                    // The node's own parameters: it is named by this key.
                    c.name_pos = Pos::of(&k.referenced);
                }
                out.append(&mut children);
            }
            self.ctx.pop();
        }
        Ok(out)
    }
}

/// A `ros__parameters` mapping.
struct ParamsSeed<'a> {
    ctx: &'a Ctx,
}

impl<'de> DeserializeSeed<'de> for ParamsSeed<'_> {
    type Value = ParamsDto;
    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_map(self)
    }
}

impl<'de> Visitor<'de> for ParamsSeed<'_> {
    type Value = ParamsDto;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a mapping of parameter names to values")
    }

    fn visit_unit<E: de::Error>(self) -> Result<Self::Value, E> {
        Ok(ParamsDto::default())
    }

    fn visit_map<A: MapAccess<'de>>(self, mut m: A) -> Result<Self::Value, A::Error> {
        let mut p = ParamsDto::default();
        while let Some(k) = m.next_key::<Spanned<String>>()? {
            self.ctx.push(&k.value);
            let at = Pos::of(&k.referenced);
            match k.value.as_str() {
                "gains" => {
                    let entries = m.next_value_seed(GainsSeed { ctx: self.ctx })?;
                    p.gains = Some((at, entries));
                }
                "joints" => p.joints = Some((at, m.next_value::<Vec<String>>()?)),
                "command_interfaces" => p.command_interfaces = Some((at, m.next_value::<Vec<String>>()?)),
                "command_interface" => p.command_interface = Some((at, m.next_value::<String>()?)),
                other => {
                    if other.starts_with("gains.") && p.dotted_gains_key.is_none() {
                        p.dotted_gains_key = Some((at, other.to_owned()));
                    }
                    m.next_value::<IgnoredAny>()?;
                }
            }
            self.ctx.pop();
        }
        Ok(p)
    }
}

/// A `gains` mapping: joint name → PID block.
struct GainsSeed<'a> {
    ctx: &'a Ctx,
}

impl<'de> DeserializeSeed<'de> for GainsSeed<'_> {
    type Value = Vec<GainEntry>;
    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_map(self)
    }
}

impl<'de> Visitor<'de> for GainsSeed<'_> {
    type Value = Vec<GainEntry>;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a mapping of joint names to PID gains `{p: …, d: …}`")
    }

    fn visit_map<A: MapAccess<'de>>(self, mut m: A) -> Result<Self::Value, A::Error> {
        let mut out = Vec::new();
        while let Some(k) = m.next_key::<Spanned<String>>()? {
            self.ctx.push(&k.value);
            let pid = m.next_value::<PidGainsDto>()?;
            out.push(GainEntry {
                joint: k.value.clone(),
                key_pos: Pos::of(&k.referenced),
                pid,
            });
            self.ctx.pop();
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = "controller_manager:
  ros__parameters:
    update_rate: 147
    umn_controller:
      type: effort_controllers/JointGroupEffortController
umn_controller:
  ros__parameters:
    joints: [joint1, joint3]
    gains:
      joint1: {p: 315.0, d: 35.0, i: 0.0, i_clamp: 0.0}
      joint3:
        p: 111.0
        d: 13.1
";

    fn err(text: &str) -> InputError {
        parse(Path::new("c.yaml"), text).unwrap_err()
    }

    #[test]
    fn finds_the_controller_and_the_lines_of_its_entries() {
        let f = parse(Path::new("c.yaml"), BASE).unwrap();
        let names: Vec<&str> = f.nodes.iter().map(|n| n.name.as_str()).collect();
        assert_eq!(names, ["controller_manager", "umn_controller"]);
        let c = &f.nodes[1];
        assert_eq!(c.name_pos.map(|p| p.line), Some(6));
        let (gpos, entries) = c.params.gains.as_ref().unwrap();
        assert_eq!(gpos.map(|p| p.line), Some(9));
        assert_eq!(entries[0].joint, "joint1");
        assert_eq!(entries[0].key_pos, Some(Pos { line: 10, column: 7 }));
        assert_eq!(entries[1].key_pos, Some(Pos { line: 11, column: 7 }));
        assert_eq!(
            entries[1].pid.p.as_ref().map(|p| (p.value, p.referenced.line())),
            Some((111.0, 12))
        );
        assert_eq!(c.params.joints.as_ref().unwrap().1, ["joint1", "joint3"]);
    }

    #[test]
    fn namespaces_join_node_names() {
        let f = parse(
            Path::new("c.yaml"),
            "robot1:\n  ctl:\n    ros__parameters:\n      gains: {j: {p: 1, d: 1}}\n",
        )
        .unwrap();
        assert_eq!(f.nodes[0].name, "robot1/ctl");
        assert_eq!(f.nodes[0].name_pos.map(|p| p.line), Some(2));
    }

    #[test]
    fn errors_carry_field_and_position() {
        let e = err(&BASE.replace("i_clamp: 0.0", "i_clmp: 0.0"));
        assert_eq!(e.line_col.map(|p| p.0), Some(10), "{e}");
        assert!(e.message.contains("unknown field `i_clmp`"), "{e}");
        assert_eq!(
            e.field.as_deref(),
            Some("umn_controller.ros__parameters.gains.joint1.i_clmp"),
            "{e}"
        );

        let e = err(&BASE.replace("d: 13.1", "d: [1]"));
        assert_eq!(e.line_col, Some((13, 12)), "{e}");
        assert_eq!(
            e.field.as_deref(),
            Some("umn_controller.ros__parameters.gains.joint3.d"),
            "{e}"
        );
        assert_eq!(e.message, "expected a number");

        let e = err(&BASE.replace("      joint3:", "      joint1:"));
        assert_eq!(e.line_col, Some((11, 7)), "{e}");
        assert!(e.message.contains("duplicate mapping key"), "{e}");

        let e = err(&BASE.replace("p: 111.0", "p: 111.0: 3"));
        assert_eq!(e.line_col.map(|p| p.0), Some(12), "{e}");

        let e = err("- 1\n");
        assert_eq!(e.line_col, Some((1, 1)), "{e}");
    }
}
