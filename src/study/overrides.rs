//! `--set KEY=VALUE`: what-if changes to a study without editing its file. Each override sets
//! one value at a dotted path of the study's JSON before it is parsed, so it is validated
//! exactly as the file would be (an unknown key or a wrong type is refused, naming the flag),
//! and it is recorded among the study's inputs (and so in the inputs' SHA-256).

use crate::input::{InputError, InputLog, parse_json, sha256_hex};
use serde::de::DeserializeOwned;
use serde_json::Value;
use std::path::Path;

/// One `--set KEY=VALUE`.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    /// The dotted path into the study (`environment.stiffness_n_per_m`).
    pub key: String,
    /// The value: the text read as JSON (a number, `true`, `null`, `[0, 1e-4]`, `{…}`), or
    /// as a string when it is not JSON (`desired`).
    pub value: Value,
    /// `KEY=VALUE` as given, for messages and the record of inputs.
    pub given: String,
}

impl Override {
    /// Parses `KEY=VALUE`.
    pub fn parse(given: &str) -> Result<Self, InputError> {
        let bad = |why: &str| InputError::new(format!("--set {given}"), None, why.to_owned());
        let (key, text) = given
            .split_once('=')
            .ok_or_else(|| bad("expected KEY=VALUE, e.g. environment.stiffness_n_per_m=40000"))?;
        let key = key.trim();
        let segment_ok = |s: &str| !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !key.split('.').all(segment_ok) {
            return Err(bad(
                "expected a dotted key of the study (letters, digits and `_` between dots), e.g. simulation.include_kv_dtheta_dot",
            ));
        }
        let value = serde_json::from_str(text).unwrap_or_else(|_| Value::String(text.to_owned()));
        Ok(Self {
            key: key.to_owned(),
            value,
            given: given.to_owned(),
        })
    }

    /// The pseudo-file named in errors this override causes.
    fn culprit(&self) -> String {
        format!("--set {}", self.given)
    }

    /// Sets the value in `study`, creating the objects on the way that the file leaves out.
    fn apply(&self, study: &mut Value) -> Result<(), InputError> {
        let mut at = study;
        let mut walked = String::new();
        let segments: Vec<&str> = self.key.split('.').collect();
        for (i, seg) in segments.iter().enumerate() {
            let Value::Object(map) = at else {
                return Err(InputError::new(
                    self.culprit(),
                    Some(&walked),
                    "is not an object in the study, so it has no keys to set",
                ));
            };
            if i + 1 == segments.len() {
                map.insert((*seg).to_owned(), self.value.clone());
                return Ok(());
            }
            if !walked.is_empty() {
                walked.push('.');
            }
            walked.push_str(seg);
            at = map.entry(*seg).or_insert_with(|| Value::Object(Default::default()));
        }
        Ok(())
    }

    /// Whether an error about `field` is about this override's value (the key itself, a part
    /// inside the value, or an object the key created).
    fn concerns(&self, field: &str) -> bool {
        let under = |long: &str, short: &str| {
            long == short || long.starts_with(&format!("{short}.")) || long.starts_with(&format!("{short}["))
        };
        under(field, &self.key) || under(&self.key, field)
    }
}

/// Parses a study's text with its overrides applied. Without overrides this is
/// [`parse_json`] (errors with line and column); with them, errors in the file's own syntax keep
/// their position, and errors in the changed values name the `--set` that caused them.
pub(super) fn parse_with<T: DeserializeOwned>(
    path: &Path,
    text: &str,
    overrides: &[Override],
) -> Result<T, InputError> {
    if overrides.is_empty() {
        return parse_json(path, text);
    }
    let mut v: Value = parse_json(path, text)?;
    for o in overrides {
        o.apply(&mut v)?;
    }
    serde_path_to_error::deserialize(v).map_err(|e| {
        let field = e.path().to_string();
        let field = (field != "." && !field.is_empty()).then_some(field);
        blame(
            path,
            overrides,
            InputError::new(path, field.as_deref(), e.into_inner().to_string()),
        )
    })
}

/// Re-attributes an error about the study to the override that changed the field at fault.
pub(super) fn blame(study: &Path, overrides: &[Override], e: InputError) -> InputError {
    if e.file != study {
        return e;
    }
    match (
        &e.field,
        overrides
            .iter()
            .rev()
            .find(|o| e.field.as_deref().is_some_and(|f| o.concerns(f))),
    ) {
        (Some(_), Some(o)) => InputError {
            file: o.culprit().into(),
            line_col: None,
            ..e
        },
        _ => e,
    }
}

/// Records the overrides among the inputs, so the inputs' SHA-256 says what a result was
/// computed from.
pub(super) fn record(log: &mut InputLog, overrides: &[Override]) {
    for o in overrides {
        log.files.push(crate::input::InputFile {
            path: o.culprit(),
            sha256: sha256_hex(o.given.as_bytes()),
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn values_are_json_or_else_strings() {
        let o = Override::parse("environment.stiffness_n_per_m=4e4").unwrap();
        assert_eq!(
            (o.key.as_str(), &o.value),
            ("environment.stiffness_n_per_m", &json!(40000.0))
        );
        assert_eq!(
            Override::parse("simulation.jacobian_at=desired").unwrap().value,
            json!("desired")
        );
        assert_eq!(Override::parse("a.b=[0, 1e-4]").unwrap().value, json!([0, 1e-4]));
        assert_eq!(Override::parse("a=x=y").unwrap().value, json!("x=y"));
        for bad in ["novalue", "=1", "a..b=1", "a.b c=1", ".a=1"] {
            let e = Override::parse(bad).unwrap_err();
            assert!(e.to_string().starts_with(&format!("--set {bad}:")), "{e}");
        }
    }

    #[test]
    fn applying_sets_the_value_and_creates_missing_objects() {
        let mut v = json!({"environment": {"stiffness_n_per_m": 8e4}, "name": "umn"});
        Override::parse("environment.stiffness_n_per_m=1")
            .unwrap()
            .apply(&mut v)
            .unwrap();
        Override::parse("simulation.torque_delay_s=0.001")
            .unwrap()
            .apply(&mut v)
            .unwrap();
        assert_eq!(v["environment"]["stiffness_n_per_m"], json!(1));
        assert_eq!(v["simulation"]["torque_delay_s"], json!(0.001));
        let e = Override::parse("name.first=1").unwrap().apply(&mut v).unwrap_err();
        assert_eq!(e.field.as_deref(), Some("name"), "{e}");
    }

    #[test]
    fn errors_in_changed_values_name_the_override() {
        #[derive(serde::Deserialize, Debug)]
        #[serde(deny_unknown_fields)]
        #[allow(dead_code)]
        struct Env {
            stiffness_n_per_m: f64,
        }
        #[derive(serde::Deserialize, Debug)]
        #[serde(deny_unknown_fields)]
        #[allow(dead_code)]
        struct S {
            environment: Env,
        }
        let p = Path::new("s.json");
        let text = r#"{"environment": {"stiffness_n_per_m": 8e4}}"#;
        for (set, field) in [
            ("environment.stifness_n_per_m=1", "environment.stifness_n_per_m"),
            (
                "environment.stiffness_n_per_m=\"stiff\"",
                "environment.stiffness_n_per_m",
            ),
        ] {
            let o = [Override::parse(set).unwrap()];
            let e = parse_with::<S>(p, text, &o).unwrap_err();
            assert_eq!(e.file, Path::new(&format!("--set {set}")), "{e}");
            assert_eq!(e.field.as_deref(), Some(field), "{e}");
        }
        // An error elsewhere stays the file's.
        let o = [Override::parse("environment.stiffness_n_per_m=1").unwrap()];
        let e = parse_with::<S>(p, r#"{"environment": {"stiffness_n_per_m": 8e4}, "x": 1}"#, &o).unwrap_err();
        assert_eq!(e.file, p, "{e}");
    }
}
