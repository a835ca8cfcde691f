//! CSV tables and JSON Lines records. Numbers are written in Rust's shortest round-trip decimal
//! form (`Display` of `f64`: `0.0005`, `1`, `-0`), the form of every table the tool has written.

use super::{OutputError, write_file};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// A CSV document built in memory through [`csv::Writer`], which quotes the fields that need it
/// (a joint name with a comma or a quote). The first error is kept and reported by
/// [`CsvTable::finish`], so that filling a table reads as a list of cells.
#[derive(Debug)]
pub struct CsvTable {
    writer: csv::Writer<Vec<u8>>,
    number: String,
    error: Option<csv::Error>,
}

impl Default for CsvTable {
    fn default() -> Self {
        Self::new()
    }
}

impl CsvTable {
    /// An empty table.
    pub fn new() -> Self {
        Self::with_capacity(0)
    }

    /// An empty table with room for `bytes` bytes.
    pub fn with_capacity(bytes: usize) -> Self {
        Self {
            writer: csv::WriterBuilder::new().from_writer(Vec::with_capacity(bytes)),
            number: String::new(),
            error: None,
        }
    }

    fn keep(&mut self, r: csv::Result<()>) {
        if let Err(e) = r
            && self.error.is_none()
        {
            self.error = Some(e);
        }
    }

    /// Appends a text cell to the current row.
    pub fn cell(&mut self, text: &str) -> &mut Self {
        let r = self.writer.write_field(text);
        self.keep(r);
        self
    }

    /// Appends text cells.
    pub fn cells<'a>(&mut self, texts: impl IntoIterator<Item = &'a str>) -> &mut Self {
        for t in texts {
            self.cell(t);
        }
        self
    }

    /// Appends a number cell.
    pub fn number(&mut self, v: f64) -> &mut Self {
        self.number.clear();
        let _ = write!(self.number, "{v}");
        let r = self.writer.write_field(&self.number);
        self.keep(r);
        self
    }

    /// Appends number cells.
    pub fn numbers<'a>(&mut self, vs: impl IntoIterator<Item = &'a f64>) -> &mut Self {
        for &v in vs {
            self.number(v);
        }
        self
    }

    /// Ends the current row.
    pub fn end_row(&mut self) -> &mut Self {
        let r = self.writer.write_record(None::<&[u8]>);
        self.keep(r);
        self
    }

    /// The CSV bytes; `what` names the table in the error.
    pub fn finish(self, what: &str) -> Result<Vec<u8>, OutputError> {
        let csv_error = |cause| OutputError::Csv {
            what: what.to_string(),
            cause,
        };
        if let Some(e) = self.error {
            return Err(csv_error(e));
        }
        self.writer.into_inner().map_err(|e| csv_error(e.into_error().into()))
    }

    /// Writes the table to `path` atomically.
    pub fn write_to(self, path: &Path) -> Result<(), OutputError> {
        let bytes = self.finish(&path.display().to_string())?;
        write_file(path, &bytes)
    }
}

/// serde_json's compact form with numbers as in [`CsvTable`] (non-finite numbers are `null`,
/// which serde_json decides before it asks the formatter).
struct DisplayFloats;

impl serde_json::ser::Formatter for DisplayFloats {
    fn write_f64<W: ?Sized + std::io::Write>(&mut self, w: &mut W, v: f64) -> std::io::Result<()> {
        write!(w, "{v}")
    }

    fn write_f32<W: ?Sized + std::io::Write>(&mut self, w: &mut W, v: f32) -> std::io::Result<()> {
        write!(w, "{v}")
    }
}

/// Appends `value` to `buf` as one JSON Lines record (compact JSON and a newline); strings are
/// escaped by serde_json.
pub fn json_line<T: Serialize + ?Sized>(buf: &mut Vec<u8>, value: &T) -> Result<(), serde_json::Error> {
    let mut ser = serde_json::Serializer::with_formatter(&mut *buf, DisplayFloats);
    value.serialize(&mut ser)?;
    buf.push(b'\n');
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_numbers_keep_the_display_form_and_names_are_quoted_only_when_needed() {
        let mut t = CsvTable::new();
        t.cells(["t_s", "a,b", "plain"]).end_row();
        t.numbers(&[0.0005, 1.0, -0.0]).end_row();
        let s = String::from_utf8(t.finish("test").unwrap()).unwrap();
        assert_eq!(s, "t_s,\"a,b\",plain\n0.0005,1,-0\n");
    }

    #[test]
    fn json_line_escapes_strings_and_writes_null_for_non_finite() {
        let mut buf = Vec::new();
        let v = std::collections::BTreeMap::from([("a\"b\\", 1.0), ("n", f64::NAN), ("s", 1e-7)]);
        json_line(&mut buf, &v).unwrap();
        let s = String::from_utf8(buf).unwrap();
        assert_eq!(s, "{\"a\\\"b\\\\\":1,\"n\":null,\"s\":0.0000001}\n");
        let back: serde_json::Value = serde_json::from_str(&s).unwrap();
        assert_eq!(back["a\"b\\"], 1.0);
    }
}
