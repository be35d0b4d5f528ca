//! Reports: the tables a run prints, in plain text, the figures (pressure
//! maps, bar charts) drawn as PNG by [`figures`] for the hip ([`hip`]) and
//! the knee ([`knee`]), and the ParaView files of solved cases
//! ([`paraview`]).

pub mod figures;
pub mod hip;
pub mod knee;
pub mod outputs;
pub mod paraview;
pub mod population;

use crate::claims::{ClaimOutcome, Verdict};
use crate::measure::{self, Metrics};
use crate::study::units;
use std::fmt::Write as _;

/// A metrics table: one row per case, one column per metric, values in the
/// display unit of each metric (mm, MPa, mm², ...).
pub fn metrics_table(rows: &[(String, Metrics)], columns: &[String]) -> String {
    let mut header = vec!["case".to_string()];
    for c in columns {
        let unit = measure::metric(c)
            .map(|m| m.dim.display_unit().0)
            .unwrap_or("");
        header.push(if unit.is_empty() {
            c.clone()
        } else {
            format!("{c} ({unit})")
        });
    }
    let mut table = vec![header];
    for (name, m) in rows {
        let mut row = vec![name.clone()];
        for c in columns {
            let factor = measure::metric(c)
                .map(|m| m.dim.display_unit().1)
                .unwrap_or(1.0);
            row.push(
                m.get(c)
                    .map_or("—".to_string(), |v| units::format_number(v * factor)),
            );
        }
        table.push(row);
    }
    render(&table)
}

/// The width, in characters, that `run` and `show` fit their tables and
/// lines to unless asked for everything (`--wide`).
pub const WIDTH: usize = 100;

/// [`metrics_table`] fitted to `width` characters (`None`: one table,
/// however wide): the metric columns are split into as many tables as
/// needed, each starting with the case column.
pub fn metrics_table_fit(
    rows: &[(String, Metrics)],
    columns: &[String],
    width: Option<usize>,
) -> String {
    let Some(width) = width else {
        return metrics_table(rows, columns);
    };
    let full = metrics_table(rows, &[]);
    let case_w = full.lines().next().map_or(4, |l| l.chars().count());
    let mut groups: Vec<Vec<String>> = Vec::new();
    let mut used = case_w;
    for c in columns {
        let one = metrics_table(rows, std::slice::from_ref(c));
        let col_w = one.lines().map(|l| l.chars().count()).max().unwrap_or(0) - case_w;
        match groups.last_mut() {
            Some(g) if used + col_w <= width => {
                g.push(c.clone());
                used += col_w;
            }
            _ => {
                groups.push(vec![c.clone()]);
                used = case_w + col_w;
            }
        }
    }
    if groups.is_empty() {
        return full;
    }
    groups
        .iter()
        .map(|g| metrics_table(rows, g))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Wrap every line of `text` longer than `width` characters at spaces;
/// continuation lines are indented four more than the line they continue.
/// `None` leaves the text as it is.
pub fn wrap(text: &str, width: Option<usize>) -> String {
    let Some(width) = width else {
        return text.to_string();
    };
    let mut out = String::new();
    for line in text.split_inclusive('\n') {
        let (body, nl) = match line.strip_suffix('\n') {
            Some(b) => (b, "\n"),
            None => (line, ""),
        };
        if body.chars().count() <= width {
            out.push_str(line);
            continue;
        }
        let lead = body.len() - body.trim_start().len();
        let indent = " ".repeat(lead + 4);
        let mut current = body[..lead].to_string();
        let mut fresh = true;
        for word in body[lead..].split(' ') {
            let need = current.chars().count() + usize::from(!fresh) + word.chars().count();
            if !fresh && need > width {
                out.push_str(current.trim_end());
                out.push('\n');
                current = indent.clone();
                fresh = true;
            }
            if !fresh {
                current.push(' ');
            }
            current.push_str(word);
            fresh = false;
        }
        out.push_str(current.trim_end());
        out.push_str(nl);
    }
    out
}

/// The claims with their verdicts, and the numbers behind each.
pub fn claims_table(claims: &[ClaimOutcome]) -> String {
    let mut out = String::new();
    for c in claims {
        let _ = writeln!(
            out,
            "[{}] {}{}",
            c.verdict.words(),
            c.name,
            c.text.as_ref().map_or(String::new(), |t| format!(": {t}"))
        );
        if let Some(s) = &c.source {
            let _ = writeln!(out, "    source: {s}");
        }
        if let Some(p) = &c.population {
            out.push_str(&population::claim_lines(c, p));
            continue;
        }
        let mut reasons: Vec<&str> = Vec::new();
        for ch in &c.checks {
            match (ch.passed, ch.value) {
                (Some(p), Some(v)) => {
                    let _ = writeln!(
                        out,
                        "    {} {}{}: {} {}",
                        if p { "ok  " } else { "FAIL" },
                        ch.check,
                        if ch.binding.is_empty() {
                            String::new()
                        } else {
                            format!(" [{}]", ch.binding)
                        },
                        ch.shown.clone().unwrap_or_else(|| units::format_number(v)),
                        ch.against.as_deref().unwrap_or("")
                    );
                }
                _ => {
                    if let Some(r) = ch.reason.as_deref()
                        && !reasons.contains(&r)
                    {
                        reasons.push(r);
                    }
                }
            }
        }
        if c.verdict == Verdict::NotComputable || !reasons.is_empty() {
            for r in reasons.iter().take(3) {
                let _ = writeln!(out, "    not computable: {r}");
            }
            if reasons.len() > 3 {
                let _ = writeln!(out, "    ... and {} more", reasons.len() - 3);
            }
        }
    }
    let count = |v| claims.iter().filter(|c| c.verdict == v).count();
    let _ = writeln!(
        out,
        "claims: {} reproduced, {} not reproduced, {} not yet computable{}",
        count(Verdict::Reproduced),
        count(Verdict::NotReproduced),
        count(Verdict::NotComputable),
        match count(Verdict::Reported) {
            0 => String::new(),
            n => format!(", {n} reported"),
        }
    );
    out
}

/// Align a table of strings in columns.
pub fn render(table: &[Vec<String>]) -> String {
    let cols = table.iter().map(Vec::len).max().unwrap_or(0);
    let mut widths = vec![0; cols];
    for row in table {
        for (i, cell) in row.iter().enumerate() {
            widths[i] = widths[i].max(cell.chars().count());
        }
    }
    let mut out = String::new();
    for (r, row) in table.iter().enumerate() {
        let line: Vec<String> = row
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let pad = widths[i] - c.chars().count();
                if i == 0 {
                    format!("{c}{}", " ".repeat(pad))
                } else {
                    format!("{}{c}", " ".repeat(pad))
                }
            })
            .collect();
        let _ = writeln!(out, "{}", line.join("  ").trim_end());
        if r == 0 {
            let total: usize = widths.iter().sum::<usize>() + 2 * cols.saturating_sub(1);
            let _ = writeln!(out, "{}", "-".repeat(total));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_split_into_groups_that_fit_and_lines_wrap() {
        let columns: Vec<String> = [
            "reaction_force",
            "top_displacement",
            "apparent_stiffness",
            "max_volume_change",
            "newton_iterations",
            "elements",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let m: Metrics = columns.iter().map(|c| (c.clone(), 1.5)).collect();
        let rows = vec![("unconfined/strain10".to_string(), m)];
        let wide = metrics_table_fit(&rows, &columns, None);
        assert!(wide.lines().any(|l| l.chars().count() > 100));
        let fit = metrics_table_fit(&rows, &columns, Some(100));
        assert!(fit.lines().all(|l| l.chars().count() <= 100), "{fit}");
        for c in &columns {
            assert_eq!(fit.matches(c.as_str()).count(), 1, "{c}: {fit}");
        }
        // several tables, each with the case column
        let tables = fit.matches("unconfined/strain10").count();
        assert!(
            tables >= 2 && fit.matches("case ").count() == tables,
            "{fit}"
        );
        let long = format!("    ok   {} end\n", "word ".repeat(40));
        let w = wrap(&long, Some(50));
        assert!(w.lines().all(|l| l.chars().count() <= 50), "{w}");
        assert!(w.lines().skip(1).all(|l| l.starts_with("        ")), "{w}");
        assert_eq!(
            w.split_whitespace().count(),
            long.split_whitespace().count()
        );
        assert_eq!(wrap(&long, None), long);
    }
}
