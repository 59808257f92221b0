//! CSV as RFC 4180 writes it (comma, CRLF line ends, fields quoted when they hold a comma, a
//! quote or a line break, quotes doubled), with text cells a spreadsheet would run as a formula
//! neutralised.
//!
//! Neutralising follows the OWASP "CSV Injection" guidance: a cell that starts with `=`, `+`, `-`,
//! `@`, a tab or a carriage return gets a leading apostrophe and is quoted, so Excel, LibreOffice
//! and Google Sheets show it as text. Only text that came from people (patient IDs, names,
//! notes) goes through [`Csv::text`]; numbers the server formats itself go through
//! [`Csv::number`] unchanged, so a negative angle stays a number.

/// One CSV document being written into a buffer, row by row.
#[derive(Debug, Default)]
pub struct Csv {
    out: String,
    /// Cells written in the current row.
    cells: usize,
}

/// True when a spreadsheet would read `cell` as a formula (OWASP's list of leading characters).
pub fn looks_like_formula(cell: &str) -> bool {
    matches!(
        cell.chars().next(),
        Some('=' | '+' | '-' | '@' | '\t' | '\r')
    )
}

impl Csv {
    /// An empty document.
    pub fn new() -> Csv {
        Csv::default()
    }

    fn separator(&mut self) {
        if self.cells > 0 {
            self.out.push(',');
        }
        self.cells += 1;
    }

    fn quoted(&mut self, prefix: &str, cell: &str) {
        self.out.push('"');
        self.out.push_str(prefix);
        for ch in cell.chars() {
            if ch == '"' {
                self.out.push('"');
            }
            self.out.push(ch);
        }
        self.out.push('"');
    }

    /// A text cell from people: neutralised when it looks like a formula, quoted when needed.
    pub fn text(&mut self, cell: &str) -> &mut Csv {
        self.separator();
        if looks_like_formula(cell) {
            self.quoted("'", cell);
        } else if cell.contains([',', '"', '\n', '\r']) {
            self.quoted("", cell);
        } else {
            self.out.push_str(cell);
        }
        self
    }

    /// A number (or an empty cell for `None`) formatted by the server with `decimals`.
    pub fn number(&mut self, v: Option<f64>, decimals: usize) -> &mut Csv {
        self.separator();
        if let Some(v) = v.filter(|v| v.is_finite()) {
            self.out.push_str(&format!("{v:.decimals$}"));
        }
        self
    }

    /// An integer cell.
    pub fn int(&mut self, v: Option<i64>) -> &mut Csv {
        self.separator();
        if let Some(v) = v {
            self.out.push_str(&v.to_string());
        }
        self
    }

    /// Ends the row (CRLF, as RFC 4180 has it).
    pub fn end_row(&mut self) {
        self.out.push_str("\r\n");
        self.cells = 0;
    }

    /// The bytes written so far; the buffer starts again empty (for streaming in batches).
    pub fn take(&mut self) -> String {
        std::mem::take(&mut self.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_are_quoted_only_when_needed_and_formulas_are_neutralised() {
        let mut c = Csv::new();
        c.text("plain")
            .text("a,b")
            .text("say \"hi\"")
            .text("=HYPERLINK(\"x\")")
            .text("-2+3")
            .text("\tTAB")
            .text("")
            .number(Some(-12.345), 1)
            .number(None, 1)
            .int(Some(7));
        c.end_row();
        c.text("two\nlines");
        c.end_row();
        assert_eq!(
            c.take(),
            "plain,\"a,b\",\"say \"\"hi\"\"\",\"'=HYPERLINK(\"\"x\"\")\",\"'-2+3\",\"'\tTAB\",,-12.3,,7\r\n\"two\nlines\"\r\n"
        );
        assert!(c.take().is_empty());
        for s in ["=1", "+1", "-1", "@SUM(A1)", "\t", "\rx"] {
            assert!(looks_like_formula(s), "{s:?}");
        }
        for s in ["", "1", "P-1", " =1", "'=1"] {
            assert!(!looks_like_formula(s), "{s:?}");
        }
    }
}
