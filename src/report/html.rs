//! The self-contained HTML rendering of a report [`Document`]: one file, inline CSS and inline
//! SVG figures, no scripts, fonts or network; readable on a laptop and printable
//! (`@media print`). Numbers quoted from the certificate carry `data-cert` (JSON pointer) and
//! `data-value` (the JSON text) so that they can be checked against `certificate.json`.
//!
//! The entry point that writes a whole report is [`write_report`] (re-exported from
//! [`super::document`]).

use super::document::{Block, Document, FigureDoc, Inline, Tone};
pub use super::document::{ReportError, ReportFiles, ReportInput, write_report};
use std::fmt::Write;

/// Escapes text for HTML element content and attribute values.
pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            _ => o.push(c),
        }
    }
    o
}

fn tone_class(t: Tone) -> &'static str {
    match t {
        Tone::Good => "good",
        Tone::Bad => "bad",
        Tone::Warn => "warn",
        Tone::Neutral => "neutral",
    }
}

fn inline(out: &mut String, xs: &[Inline]) {
    for x in xs {
        match x {
            Inline::Text(s) => out.push_str(&escape(s)),
            Inline::Strong(s) => {
                let _ = write!(out, "<strong>{}</strong>", escape(s));
            }
            Inline::Code(s) => {
                let _ = write!(out, "<code>{}</code>", escape(s));
            }
            Inline::Cert(c) => {
                let class = match c.tone {
                    Some(t) => format!("num badge {}", tone_class(t)),
                    None if c.format == "hash" => "num hash".to_string(),
                    None if c.format == "str" => "num text".to_string(),
                    None => "num".to_string(),
                };
                let _ = write!(
                    out,
                    "<span class=\"{class}\" data-cert=\"{}\" data-value=\"{}\" data-format=\"{}\">{}</span>",
                    escape(&c.pointer),
                    escape(&c.json),
                    escape(&c.format),
                    escape(&c.text)
                );
            }
            Inline::Badge(t, s) => {
                let _ = write!(out, "<span class=\"badge {}\">{}</span>", tone_class(*t), escape(s));
            }
            Inline::Link(href, s) => {
                let _ = write!(out, "<a href=\"{}\">{}</a>", escape(href), escape(s));
            }
        }
    }
}

fn figure(out: &mut String, f: &FigureDoc) {
    let _ = write!(
        out,
        "<figure id=\"figure-{}\" class=\"plot\"><div class=\"svg\">{}</div><figcaption><strong>Figure {}. {}.</strong> ",
        f.number,
        f.svg,
        f.number,
        escape(&f.title)
    );
    inline(out, &f.caption);
    let _ = writeln!(
        out,
        " <span class=\"files\">Files: <a href=\"{s}.svg\">{s}.svg</a>, <a href=\"{s}.png\">{s}.png</a></span></figcaption></figure>",
        s = escape(&f.stem)
    );
}

const CSS: &str = r#"
:root { --good: #2e7d32; --bad: #c62828; --warn: #9a6700; --ink: #1d1d1f; --muted: #5f6368; --line: #dadce0; --bg: #f4f5f7; }
* { box-sizing: border-box; }
html { -webkit-text-size-adjust: 100%; }
body { margin: 0; background: var(--bg); color: var(--ink);
  font: 16px/1.55 "DejaVu Sans", Verdana, "Segoe UI", Roboto, Helvetica, Arial, sans-serif; }
main { max-width: 1080px; margin: 0 auto; padding: 28px 40px 64px; background: #fff; min-height: 100vh; }
header h1 { font-size: 1.75rem; margin: 0 0 4px; letter-spacing: -0.01em; }
header p { margin: 0 0 18px; color: var(--muted); }
h2 { font-size: 1.35rem; margin: 36px 0 10px; padding-bottom: 4px; border-bottom: 2px solid var(--line); }
h3 { font-size: 1.1rem; margin: 28px 0 8px; }
p { margin: 8px 0; }
a { color: #1a56b0; }
nav.toc { font-size: 0.92rem; background: #f8f9fa; border: 1px solid var(--line); border-radius: 6px; padding: 8px 16px; margin: 14px 0; }
nav.toc > ul { margin: 4px 0; padding-left: 0; list-style: none; }
nav.toc ul ul { list-style: none; padding-left: 18px; margin: 2px 0 4px; }
nav.toc li { break-inside: avoid; }
.callout { border-left: 6px solid var(--muted); background: #f6f7f8; padding: 12px 16px; margin: 12px 0; border-radius: 0 6px 6px 0; }
.callout p:first-child { font-size: 1.08rem; font-weight: 600; }
.callout p { margin: 4px 0; }
.callout.good { border-color: var(--good); background: #edf7ee; }
.callout.bad { border-color: var(--bad); background: #fdeeee; }
.callout.warn { border-color: #d39e00; background: #fff8e1; }
.table-wrap { overflow-x: auto; margin: 10px 0 18px; }
table { border-collapse: collapse; width: 100%; font-size: 0.9rem; }
.table-wrap table { margin: 0; }
table.facts { margin: 10px 0 18px; font-size: 0.93rem; }
th, td { border-bottom: 1px solid var(--line); padding: 5px 8px; text-align: left; vertical-align: top; }
#paper td:nth-child(1) { width: 19%; } #paper td:nth-child(2) { width: 11%; } #paper td:nth-child(3) { width: 30%; }
#requested td { white-space: nowrap; }
th { background: #f1f3f4; font-weight: 600; }
table.facts th { width: 23%; background: transparent; font-weight: 600; }
.num { font-variant-numeric: tabular-nums; white-space: nowrap; }
.num.text { white-space: normal; }
.num.hash, code { font-family: "DejaVu Sans Mono", Menlo, Consolas, monospace; font-size: 0.86em; white-space: normal; word-break: break-all; }
.badge { display: inline-block; padding: 0 7px; border-radius: 4px; font-weight: 600; font-size: 0.9em; white-space: nowrap; }
.badge.good { background: #dcefdc; color: #1b5e20; }
.badge.bad { background: #fbdada; color: #a11a1a; }
.badge.warn { background: #fff0c2; color: #7a5200; }
.badge.neutral { background: #eceff1; color: #37474f; }
figure { margin: 14px 0 30px; }
figure .svg svg { display: block; width: 100%; height: auto; max-width: 960px; margin: 0 auto; }
figure .svg svg text { font-family: "DejaVu Sans", Verdana, sans-serif; }
figcaption { font-size: 0.93rem; color: #303134; margin-top: 6px; }
figcaption .files { color: var(--muted); font-size: 0.9em; }
pre { background: #f1f3f4; padding: 10px 14px; border-radius: 6px; overflow-x: auto; }
ul { padding-left: 22px; }
li { margin: 4px 0; }
footer { margin-top: 40px; color: var(--muted); font-size: 0.85rem; }
@media (max-width: 760px) { main { padding: 16px; } table.facts th { width: auto; } }
@media print {
  @page { margin: 14mm; }
  body { background: #fff; font-size: 10.5pt; }
  main { max-width: none; padding: 0; }
  nav.toc { display: none; }
  a { color: inherit; text-decoration: none; }
  figure, table, .callout, tr { break-inside: avoid; }
  h2, h3 { break-after: avoid; }
  figure .svg svg { max-width: 100%; }
  .callout, .badge, th { -webkit-print-color-adjust: exact; print-color-adjust: exact; }
}
"#;

/// Renders the document as one self-contained HTML file.
pub fn render(doc: &Document) -> String {
    let mut o = String::with_capacity(1 << 20);
    let _ = write!(
        o,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>{}</title>\n<style>{CSS}</style>\n</head>\n<body>\n<main>\n<header>\n<h1>{}</h1>\n<p>",
        escape(&doc.title),
        escape(&doc.title)
    );
    inline(&mut o, &doc.subtitle);
    o.push_str("</p>\n</header>\n");
    // Table of contents after the verdict (the verdict comes first).
    let mut toc_done = false;
    for block in &doc.blocks {
        if let Block::Heading(2, id, _) = block
            && id != "verdict"
            && !toc_done
        {
            toc_done = true;
            toc(&mut o, doc);
        }
        block_html(&mut o, doc, block);
    }
    o.push_str("<footer>Self-contained report: no scripts, fonts or network resources. The same content is in report.md beside this file.</footer>\n</main>\n</body>\n</html>\n");
    o
}

/// The table of contents: the level-2 headings, each with its level-3 headings nested.
fn toc(o: &mut String, doc: &Document) {
    o.push_str("<nav class=\"toc\"><strong>Contents</strong><ul>");
    let (mut open_li, mut open_sub) = (false, false);
    for block in &doc.blocks {
        let Block::Heading(l, id, text) = block else {
            continue;
        };
        let link = format!("<a href=\"#{}\">{}</a>", escape(id), escape(text));
        if *l == 2 {
            if open_sub {
                o.push_str("</ul>");
                open_sub = false;
            }
            if open_li {
                o.push_str("</li>");
            }
            let _ = write!(o, "<li>{link}");
            open_li = true;
        } else {
            if !open_sub {
                o.push_str("<ul>");
                open_sub = true;
            }
            let _ = write!(o, "<li>{link}</li>");
        }
    }
    if open_sub {
        o.push_str("</ul>");
    }
    if open_li {
        o.push_str("</li>");
    }
    o.push_str("</ul></nav>\n");
}

/// Each item's inlines between `open` and `close`.
fn each(o: &mut String, items: &[Vec<Inline>], open: &str, close: &str) {
    for it in items {
        o.push_str(open);
        inline(o, it);
        o.push_str(close);
    }
}

/// One block.
fn block_html(o: &mut String, doc: &Document, block: &Block) {
    match block {
        Block::Heading(l, id, text) => {
            let _ = writeln!(o, "<h{l} id=\"{}\">{}</h{l}>", escape(id), escape(text));
        }
        Block::Para(xs) => each(o, std::slice::from_ref(xs), "<p>", "</p>\n"),
        Block::Callout(t, paras) => {
            let _ = write!(o, "<div class=\"callout {}\">", tone_class(*t));
            each(o, paras, "<p>", "</p>");
            o.push_str("</div>\n");
        }
        Block::Facts(rows) => {
            o.push_str("<table class=\"facts\"><tbody>\n");
            for (k, v) in rows {
                let _ = write!(o, "<tr><th scope=\"row\">{}</th><td>", escape(k));
                inline(o, v);
                o.push_str("</td></tr>\n");
            }
            o.push_str("</tbody></table>\n");
        }
        Block::Table(id, header, rows) => {
            let _ = write!(o, "<div class=\"table-wrap\"><table id=\"{}\"><thead><tr>", escape(id));
            for h in header {
                let _ = write!(o, "<th scope=\"col\">{}</th>", escape(h));
            }
            o.push_str("</tr></thead><tbody>\n");
            for r in rows {
                o.push_str("<tr>");
                each(o, r, "<td>", "</td>");
                o.push_str("</tr>\n");
            }
            o.push_str("</tbody></table></div>\n");
        }
        Block::Figure(i) => {
            if let Some(f) = doc.figures.get(*i) {
                figure(o, f);
            }
        }
        Block::List(items) => {
            o.push_str("<ul>\n");
            each(o, items, "<li>", "</li>\n");
            o.push_str("</ul>\n");
        }
        Block::Code(s) => {
            let _ = writeln!(o, "<pre><code>{}</code></pre>", escape(s));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::escape;

    proptest::proptest! {
        /// Escaped text has no markup characters left and unescapes to the original.
        #[test]
        fn escape_is_reversible_and_inert(s in "\\PC{0,60}") {
            let e = escape(&s);
            proptest::prop_assert!(!e.contains('<') && !e.contains('>') && !e.contains('"') && !e.contains('\''));
            let back = e
                .replace("&lt;", "<")
                .replace("&gt;", ">")
                .replace("&quot;", "\"")
                .replace("&#39;", "'")
                .replace("&amp;", "&");
            proptest::prop_assert_eq!(back, s);
        }
    }
}
