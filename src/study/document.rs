//! What every study's report is written with: Markdown tables (the figures are
//! `study::figures`).

use std::fmt::Write as _;

/// A Markdown table: the header, its rule, then one line per row.
pub(crate) fn table<H: AsRef<str>>(md: &mut String, header: &[H], rows: impl IntoIterator<Item = Vec<String>>) {
    let header: Vec<&str> = header.iter().map(AsRef::as_ref).collect();
    let _ = writeln!(md, "| {} |\n|{}", header.join(" | "), "---|".repeat(header.len()));
    for row in rows {
        let _ = writeln!(md, "| {} |", row.join(" | "));
    }
}
