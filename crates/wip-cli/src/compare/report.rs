//! The comparison as text: the table on stdout, the Markdown job summary, the JUnit XML.

use super::diff::{Presence, Report};
use super::tol::Group;
use crate::out::summary::md_cell;

const HEADER: [&str; 6] = ["run", "field", "baseline", "new", "change", "tolerance"];

fn cells(d: &super::diff::Diff) -> [&str; 6] {
    [
        &d.run,
        &d.field,
        &d.baseline,
        &d.new,
        &d.change,
        &d.tolerance,
    ]
}

/// The differences as an aligned plain-text table; empty when there are none.
pub fn table(r: &Report) -> String {
    if r.n_diffs() == 0 {
        return String::new();
    }
    let rows: Vec<[&str; 6]> = r.diffs().map(cells).collect();
    let mut width = HEADER.map(|h| h.chars().count());
    for row in &rows {
        for (w, c) in width.iter_mut().zip(row) {
            *w = (*w).max(c.chars().count());
        }
    }
    let line = |row: &[&str; 6]| {
        let mut s = String::new();
        for (k, (c, w)) in row.iter().zip(width).enumerate() {
            if k + 1 == row.len() {
                s.push_str(c);
            } else {
                s.push_str(c);
                s.push_str(&" ".repeat(w - c.chars().count() + 2));
            }
        }
        s.trim_end().to_string() + "\n"
    };
    let mut out = line(&HEADER);
    for row in &rows {
        out.push_str(&line(row));
    }
    out
}

/// One line saying how the comparison came out.
pub fn verdict(r: &Report) -> String {
    let n = r.n_diffs();
    if n == 0 {
        format!(
            "all within tolerance ({} runs, {} fields, {} strikes matched)",
            r.runs.len(),
            r.fields_checked,
            r.strikes_matched
        )
    } else {
        format!(
            "{n} beyond tolerance in {} of {} runs",
            r.runs_beyond(),
            r.runs.len()
        )
    }
}

/// The Markdown job summary: a heading, the verdict, and the table when something moved.
pub fn markdown(r: &Report, baseline: &str, new: &str) -> String {
    let mut out = format!(
        "### wip compare\n\nBaseline {}, new {}: {}.\n",
        md_cell(baseline),
        md_cell(new),
        verdict(r)
    );
    if r.n_diffs() == 0 {
        return out;
    }
    out.push_str("\n| run | field | baseline | new | change | tolerance |\n");
    out.push_str("|---|---|---:|---:|---|---|\n");
    for d in r.diffs() {
        let c = cells(d).map(md_cell);
        out.push_str(&format!(
            "| {} | `{}` | {} | {} | {} | {} |\n",
            c[0], c[1], c[2], c[3], c[4], c[5]
        ));
    }
    out
}

/// Text made safe for XML 1.0, in content and in attribute values: the five special
/// characters as entities, tabs and line breaks as character references (so that attribute
/// values keep them), and the characters XML cannot carry at all as U+FFFD.
pub fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\t' => out.push_str("&#9;"),
            '\n' => out.push_str("&#10;"),
            '\r' => out.push_str("&#13;"),
            c if (c as u32) < 0x20 || c == '\u{FFFE}' || c == '\u{FFFF}' => out.push('\u{FFFD}'),
            c => out.push(c),
        }
    }
    out
}

/// JUnit XML: one `<testsuite>` per run, one `<testcase>` per group of fields, one
/// `<failure>` per field beyond tolerance. A run on one side only has a single failing test
/// case, `presence`. Valid against `crates/wip-cli/tests/data/junit.xsd` (Jenkins/Ant layout).
pub fn junit(r: &Report, baseline: &str, new: &str) -> String {
    let x = xml_escape;
    let mut suites = String::new();
    let (mut tests, mut failures) = (0, 0);
    for run in &r.runs {
        let groups: Vec<Group> = match run.presence {
            Presence::Both => Group::CHECKED
                .into_iter()
                .filter(|g| *g == Group::Strikes || run.checked.contains_key(g))
                .collect(),
            _ => vec![Group::Presence],
        };
        let mut cases = String::new();
        let mut failed = 0;
        for g in &groups {
            let diffs: Vec<_> = run.diffs.iter().filter(|d| d.group == *g).collect();
            let head = format!(
                "    <testcase name=\"{}\" classname=\"wip.compare.{}\" time=\"0\"",
                x(g.name()),
                x(&run.run)
            );
            if diffs.is_empty() {
                cases.push_str(&head);
                cases.push_str("/>\n");
                continue;
            }
            failed += 1;
            cases.push_str(&head);
            cases.push_str(">\n");
            for d in diffs {
                let message = format!(
                    "{}: baseline {}, new {}, change {} (tolerance {})",
                    d.field, d.baseline, d.new, d.change, d.tolerance
                );
                cases.push_str(&format!(
                    "      <failure type=\"beyond tolerance\" message=\"{}\">{}</failure>\n",
                    x(&message),
                    x(&d.detail)
                ));
            }
            cases.push_str("    </testcase>\n");
        }
        tests += groups.len();
        failures += failed;
        suites.push_str(&format!(
            "  <testsuite name=\"{}\" tests=\"{}\" failures=\"{failed}\" errors=\"0\" skipped=\"0\" time=\"0\">\n",
            x(&run.run),
            groups.len()
        ));
        suites.push_str(&format!(
            "    <properties>\n      <property name=\"baseline\" value=\"{}\"/>\n      <property name=\"new\" value=\"{}\"/>\n    </properties>\n",
            x(baseline),
            x(new)
        ));
        suites.push_str(&cases);
        suites.push_str("  </testsuite>\n");
    }
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuites name=\"wip compare\" tests=\"{tests}\" failures=\"{failures}\" errors=\"0\" time=\"0\">\n{suites}</testsuites>\n"
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xml_escaping_covers_markup_quotes_breaks_and_control_characters() {
        assert_eq!(
            xml_escape("a<b & \"c\" 'd'>\n\t\u{1}"),
            "a&lt;b &amp; &quot;c&quot; &apos;d&apos;&gt;&#10;&#9;\u{FFFD}"
        );
        assert_eq!(xml_escape("E|L_int → ± µs"), "E|L_int → ± µs");
    }
}
