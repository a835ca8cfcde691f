//! Quoting certificate values: [`at!`] names a field path of the [`Certificate`] once and
//! yields both the typed value (so a renamed or removed field fails to compile) and its JSON
//! pointer into `certificate.json` (which the HTML carries as `data-cert`). The formatters turn
//! such an [`At`] into an [`Inline::Cert`].
//!
//! [`Certificate`]: crate::validation::certificate::Certificate

use super::{CertRef, Inline, Tone};
use crate::sim::RunVerdict;
use serde::Serialize;
use std::collections::BTreeMap;

/// A value inside the certificate and its JSON pointer (RFC 6901, `""` for the root).
#[derive(Debug, Clone)]
pub(super) struct At<'a, T> {
    /// The value.
    pub value: &'a T,
    /// Where it is in the certificate's JSON.
    pub pointer: String,
}

impl<'a, T> At<'a, T> {
    /// The root of a quoted document.
    pub fn root(value: &'a T) -> Self {
        Self {
            value,
            pointer: String::new(),
        }
    }
}

impl<'a, T> At<'a, Option<T>> {
    /// The value of an optional section, at the same pointer (serde writes `Some(x)` as `x`).
    pub fn some(&self) -> Option<At<'a, T>> {
        self.value.as_ref().map(|value| At {
            value,
            pointer: self.pointer.clone(),
        })
    }
}

impl<'a, V> At<'a, BTreeMap<String, V>> {
    /// Each entry of a map, its key escaped as a pointer token (`~` → `~0`, `/` → `~1`).
    pub fn entries(&self) -> impl Iterator<Item = (&'a str, At<'a, V>)> + '_ {
        self.value.iter().map(|(k, value)| {
            let token = k.replace('~', "~0").replace('/', "~1");
            (
                k.as_str(),
                At {
                    value,
                    pointer: format!("{}/{token}", self.pointer),
                },
            )
        })
    }
}

/// `at!(base, field.path[index].more)`: the [`At`] of a field path below the [`At`] `base`.
/// Field names are the serialised names (the certificate's structs are not renamed); indices
/// are pointer tokens.
macro_rules! at {
    ($base:expr, $($field:ident $([$idx:expr])?).+) => {{
        let base = &$base;
        let value = base.value;
        let mut pointer = base.pointer.clone();
        $(
            pointer.push('/');
            pointer.push_str(stringify!($field));
            $(
                pointer.push('/');
                pointer.push_str(&($idx).to_string());
            )?
        )+
        $crate::report::document::quote::At {
            value: &value $(.$field $([$idx])?)+,
            pointer,
        }
    }};
}
pub(super) use at;

/// A number as `certificate.json` holds it: a non-finite or missing value is `null` there,
/// which the report shows as NaN.
pub(super) trait Number {
    /// The value, NaN for `null`.
    fn number(&self) -> f64;
}

impl Number for f64 {
    fn number(&self) -> f64 {
        if self.is_finite() { *self } else { f64::NAN }
    }
}

impl Number for Option<f64> {
    fn number(&self) -> f64 {
        self.map_or(f64::NAN, |v| v.number())
    }
}

/// The value's JSON text, as in `certificate.json` (compact).
fn json_text<T: Serialize>(v: &T) -> String {
    serde_json::to_string(v).unwrap_or_else(|_| "null".into())
}

fn quote<T: Serialize>(at: &At<T>, format: &str, text: String, tone: Option<Tone>) -> Inline {
    Inline::Cert(CertRef {
        pointer: at.pointer.clone(),
        json: json_text(at.value),
        text,
        format: format.into(),
        tone,
    })
}

/// Scientific notation, 4 significant digits (exact zero as `0`).
pub(super) fn sci<T: Number + Serialize>(at: At<T>) -> Inline {
    let v = at.value.number();
    quote(
        &at,
        "sci3",
        if v == 0.0 { "0".into() } else { format!("{v:.3e}") },
        None,
    )
}

/// Fixed decimals.
pub(super) fn fix<T: Number + Serialize>(at: At<T>, d: usize) -> Inline {
    let v = at.value.number();
    quote(&at, &format!("fix{d}"), format!("{v:.d$}"), None)
}

/// Percent of a fraction.
pub(super) fn pct<T: Number + Serialize>(at: At<T>, d: usize) -> Inline {
    let v = at.value.number() * 100.0;
    quote(&at, &format!("pct{d}"), format!("{v:.d$} %"), None)
}

/// An integer.
pub(super) fn int(at: At<usize>) -> Inline {
    quote(&at, "int", at.value.to_string(), None)
}

/// A digest (shown in a monospace font).
pub(super) fn hash<T: AsRef<str> + Serialize>(at: At<T>) -> Inline {
    quote(&at, "hash", at.value.as_ref().to_string(), None)
}

/// A string.
pub(super) fn string<T: AsRef<str> + Serialize>(at: At<T>) -> Inline {
    quote(&at, "str", at.value.as_ref().to_string(), None)
}

/// A simulation verdict, toned.
pub(super) fn verdict(at: At<RunVerdict>) -> Inline {
    let v = *at.value;
    quote(
        &at,
        "str",
        super::runs::verdict_word(v).into(),
        Some(super::runs::verdict_tone(v)),
    )
}

/// Tones of a flag: `true` is good news, `false` bad.
pub(super) const GOOD_IF_TRUE: [Tone; 2] = [Tone::Good, Tone::Bad];

/// A boolean shown as one of two words, toned `tones[0]` when true and `tones[1]` when false.
pub(super) fn yes_no(at: At<bool>, yes: &str, no: &str, tones: [Tone; 2]) -> Inline {
    let v = *at.value;
    let (text, tone) = if v { (yes, tones[0]) } else { (no, tones[1]) };
    quote(&at, "bool", text.to_string(), Some(tone))
}

#[cfg(test)]
mod tests {
    use super::super::{Block, Document, Inline, PaperComparison, ReportInput, ValidationData, build_document};
    use super::*;
    use crate::study::Study;
    use crate::validation::certificate::certify_scenario;
    use crate::validation::closed_loop::validate;
    use serde_json::Value;

    #[test]
    fn at_names_the_path_once() {
        let m: BTreeMap<String, f64> = [("a/b~c".to_string(), 1.5)].into();
        let root = At::root(&m);
        let (k, e) = root.entries().next().unwrap();
        assert_eq!((k, *e.value, e.pointer.as_str()), ("a/b~c", 1.5, "/a~1b~0c"));
        let v = vec![Some(2.0), None];
        struct S {
            v: Vec<Option<f64>>,
        }
        let s = S { v };
        let at = at!(At::root(&s), v[1]);
        assert_eq!((at.pointer.as_str(), at.value.number().is_nan()), ("/v/1", true));
    }

    fn cert_refs(doc: &Document) -> Vec<CertRef> {
        let mut inlines: Vec<&Inline> = doc.subtitle.iter().collect();
        for f in &doc.figures {
            inlines.extend(&f.caption);
        }
        for block in &doc.blocks {
            match block {
                Block::Para(v) => inlines.extend(v),
                Block::Callout(_, rows) | Block::List(rows) => inlines.extend(rows.iter().flatten()),
                Block::Facts(rows) => inlines.extend(rows.iter().flat_map(|r| &r.1)),
                Block::Table(_, _, rows) => inlines.extend(rows.iter().flatten().flatten()),
                Block::Heading(..) | Block::Figure(_) | Block::Code(_) => {}
            }
        }
        inlines
            .into_iter()
            .filter_map(|i| match i {
                Inline::Cert(c) => Some(c.clone()),
                _ => None,
            })
            .collect()
    }

    /// Every pointer of the UMN report (validated, with the paper table) resolves in the
    /// serialised certificate to the quoted value.
    #[test]
    fn every_quoted_pointer_resolves_to_the_quoted_value() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let study = Study::load(&root.join("specs/umn/study.json")).expect("UMN study loads");
        let scenario = study.scenario();
        let (pc, mut cert) = certify_scenario(&scenario);
        let (validation, runs) = validate(&scenario, &cert).expect("UMN validates");
        cert.validation = Some(validation);
        let val = ValidationData {
            runs,
            ..Default::default()
        };
        let paper = PaperComparison::from_reference(study.reference.as_ref().expect("the UMN study has a reference"));
        let input = ReportInput {
            scenario: &scenario,
            certificate: &cert,
            path: &pc,
            validation: Some(&val),
            paper: Some(&paper),
            command: None,
        };
        let tmp = tempfile::tempdir().expect("temporary folder");
        let doc = build_document(&input, tmp.path()).expect("document builds");
        let json = serde_json::to_value(&cert).expect("certificate serialises");
        let refs = cert_refs(&doc);
        for r in &refs {
            let v = json
                .pointer(&r.pointer)
                .unwrap_or_else(|| panic!("{} does not resolve", r.pointer));
            assert_eq!(v.to_string(), r.json, "{}", r.pointer);
            assert!(!matches!(v, Value::Null), "{} is null", r.pointer);
        }
        for p in [
            "/h0/requested/0/certified",
            "/validation/runs/0/verdict",
            "/validation/consistent",
            "/validation/boundary/simulation/stable_h0_m_per_n",
            "/refinement/lipschitz_sigma_s/",
        ] {
            assert!(refs.iter().any(|r| r.pointer.starts_with(p)), "{p} is not quoted");
        }
    }
}
