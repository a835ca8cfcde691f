//! Joint PD gains, keyed by joint name in the file and stored in chain order.
//!
//! File format (JSON): `{"kp": {"joint1": 315.0, …}, "kv": {"joint1": 35.0, …}}` with Kp in
//! N·m/rad (N/m for prismatic joints) and Kv in N·m·s/rad (N·s/m). Every chain joint must have
//! both gains, every key must be a chain joint, and every value must be finite and > 0.

use super::Chain;
use crate::input::{InputError, parse_json};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;
use thiserror::Error;

/// Validated joint gains in chain order.
#[derive(Debug, Clone, PartialEq)]
pub struct Gains {
    /// Proportional gains Kp (N·m/rad or N/m), chain order.
    pub kp_nm_per_rad: Vec<f64>,
    /// Derivative gains Kv (N·m·s/rad or N·s/m), chain order.
    pub kv_nm_s_per_rad: Vec<f64>,
}

/// Problems matching gains to a chain (the file loader turns these into [`InputError`]s).
#[derive(Debug, Error, PartialEq)]
pub enum GainsError {
    /// A key names no joint of the chain.
    #[error("`{joint}` is not a joint of the chain (joints: {known})")]
    UnknownJoint {
        /// The key.
        joint: String,
        /// The chain's joints.
        known: String,
    },
    /// A chain joint has no gain.
    #[error("no gain for joint `{0}`")]
    Missing(String),
    /// A gain is NaN, infinite, zero or negative.
    #[error("gain of joint `{joint}` must be a finite number > 0, got {value}")]
    NotPositive {
        /// The joint.
        joint: String,
        /// The value given.
        value: f64,
    },
}

/// The gains file as written.
#[derive(Debug, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
pub struct GainsDto {
    /// Free text.
    #[serde(default)]
    pub comment: Option<String>,
    /// Kp by joint name (each joint once).
    #[serde(deserialize_with = "crate::input::unique_keys")]
    pub kp: BTreeMap<String, f64>,
    /// Kv by joint name (each joint once).
    #[serde(deserialize_with = "crate::input::unique_keys")]
    pub kv: BTreeMap<String, f64>,
}

impl Gains {
    /// Orders named gains by the chain, rejecting unknown, missing and non-positive values.
    /// Returns the field (`kp` or `kv`) at fault with the error.
    pub fn from_named(
        chain: &Chain,
        kp: &BTreeMap<String, f64>,
        kv: &BTreeMap<String, f64>,
    ) -> Result<Self, (&'static str, GainsError)> {
        let order = |field: &'static str, m: &BTreeMap<String, f64>| -> Result<Vec<f64>, (&'static str, GainsError)> {
            for k in m.keys() {
                if chain.joint_index(k).is_none() {
                    return Err((
                        field,
                        GainsError::UnknownJoint {
                            joint: k.clone(),
                            known: chain.joint_names().join(", "),
                        },
                    ));
                }
            }
            chain
                .joints
                .iter()
                .map(|j| {
                    let v = *m
                        .get(&j.name)
                        .ok_or_else(|| (field, GainsError::Missing(j.name.clone())))?;
                    if v.is_finite() && v > 0.0 {
                        Ok(v)
                    } else {
                        Err((
                            field,
                            GainsError::NotPositive {
                                joint: j.name.clone(),
                                value: v,
                            },
                        ))
                    }
                })
                .collect()
        };
        Ok(Self {
            kp_nm_per_rad: order("kp", kp)?,
            kv_nm_s_per_rad: order("kv", kv)?,
        })
    }

    /// Joint compliances w_i = 1/Kp_i (rad/(N·m)): the diagonal of Kp⁻¹ in eq. (14).
    pub fn compliance(&self) -> Vec<f64> {
        self.kp_nm_per_rad.iter().map(|k| 1.0 / k).collect()
    }
}

/// Loads a gaincert gains JSON file for a chain.
pub fn load_json(path: &Path, text: &str, chain: &Chain) -> Result<Gains, InputError> {
    let dto: GainsDto = parse_json(path, text)?;
    Gains::from_named(chain, &dto.kp, &dto.kv).map_err(|(field, e)| {
        let f = match &e {
            GainsError::UnknownJoint { joint, .. }
            | GainsError::Missing(joint)
            | GainsError::NotPositive { joint, .. } => {
                format!("{field}.{joint}")
            }
        };
        let mut err = InputError::new(path, Some(&f), e.to_string());
        if let Some((l, c)) = locate_key(text, field, &f[field.len() + 1..]) {
            err = err.at(l, c);
        }
        err
    })
}

/// Best-effort line/column of `"joint"` inside the `"section"` object of a JSON text, so that
/// value errors found after parsing still point at their line.
pub(crate) fn locate_key(text: &str, section: &str, key: &str) -> Option<(usize, usize)> {
    let sec = text.find(&format!("\"{section}\""))?;
    let rel = text[sec..].find(&format!("\"{key}\""))?;
    let off = sec + rel;
    let line = text[..off].matches('\n').count() + 1;
    let col = off - text[..off].rfind('\n').map(|i| i + 1).unwrap_or(0) + 1;
    Some((line, col))
}
