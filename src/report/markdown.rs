//! The Markdown rendering of a report [`Document`]: the same content as `index.html`, with
//! each figure as an image file beside `report.md` (PNG, which every Markdown viewer shows, and
//! a link to the SVG).

use super::document::{Block, Document, Inline, Tone};
use std::fmt::Write;

/// Escapes Markdown inline syntax characters in plain text.
fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        if matches!(c, '\\' | '*' | '_' | '`' | '[' | ']' | '<' | '>' | '|' | '#') {
            o.push('\\');
        }
        o.push(c);
    }
    o
}

fn badge(t: Tone, s: &str) -> String {
    match t {
        Tone::Good | Tone::Neutral => format!("**{}**", escape(s)),
        Tone::Bad => format!("**⚠ {}**", escape(s)),
        Tone::Warn => format!("**({})**", escape(s)),
    }
}

fn inline(xs: &[Inline]) -> String {
    let mut o = String::new();
    for x in xs {
        match x {
            Inline::Text(s) => o.push_str(&escape(s)),
            Inline::Strong(s) => {
                let _ = write!(o, "**{}**", escape(s.trim_end()));
                if s.ends_with(' ') {
                    o.push(' ');
                }
            }
            Inline::Code(s) => {
                let _ = write!(o, "`{s}`");
            }
            Inline::Cert(c) => match c.tone {
                Some(t) => o.push_str(&badge(t, &c.text)),
                None if c.format == "hash" => {
                    let _ = write!(o, "`{}`", c.text);
                }
                None => o.push_str(&escape(&c.text)),
            },
            Inline::Badge(t, s) => o.push_str(&badge(*t, s)),
            Inline::Link(href, s) => {
                let _ = write!(o, "[{}]({href})", escape(s));
            }
        }
    }
    o
}

/// Renders the document as Markdown (GitHub-flavoured tables).
pub fn render(doc: &Document) -> String {
    let mut o = String::with_capacity(64 << 10);
    let _ = writeln!(o, "# {}\n", escape(&doc.title));
    let _ = writeln!(o, "{}\n", inline(&doc.subtitle));
    for block in &doc.blocks {
        match block {
            Block::Heading(l, id, text) => {
                let _ = writeln!(
                    o,
                    "<a id=\"{id}\"></a>\n\n{} {}\n",
                    "#".repeat(*l as usize),
                    escape(text)
                );
            }
            Block::Para(xs) => {
                let _ = writeln!(o, "{}\n", inline(xs));
            }
            Block::Callout(_, paras) => {
                let lines: Vec<String> = paras.iter().map(|p| format!("> {}", inline(p))).collect();
                let _ = writeln!(o, "{}\n", lines.join("\n>\n"));
            }
            Block::Facts(rows) => {
                o.push_str("| | |\n|---|---|\n");
                for (k, v) in rows {
                    let _ = writeln!(o, "| **{}** | {} |", escape(k), inline(v));
                }
                o.push('\n');
            }
            Block::Table(_, header, rows) => {
                let _ = writeln!(
                    o,
                    "| {} |",
                    header.iter().map(|h| escape(h)).collect::<Vec<_>>().join(" | ")
                );
                let _ = writeln!(o, "|{}", "---|".repeat(header.len()));
                for r in rows {
                    let _ = writeln!(o, "| {} |", r.iter().map(|c| inline(c)).collect::<Vec<_>>().join(" | "));
                }
                o.push('\n');
            }
            Block::Figure(i) => {
                if let Some(f) = doc.figures.get(*i) {
                    let _ = writeln!(
                        o,
                        "![Figure {}. {}]({}.png)\n\n*Figure {}. {}.* {} (SVG: [{}.svg]({}.svg))\n",
                        f.number,
                        escape(&f.title),
                        f.stem,
                        f.number,
                        escape(&f.title),
                        inline(&f.caption),
                        f.stem,
                        f.stem
                    );
                }
            }
            Block::List(items) => {
                for it in items {
                    let _ = writeln!(o, "- {}", inline(it));
                }
                o.push('\n');
            }
            Block::Code(s) => {
                let _ = writeln!(o, "```sh\n{s}\n```\n");
            }
        }
    }
    o
}
