//! Located diagnostics: every parse or check error names the file, line and column and
//! underlines the offending text. Rendering goes through `ariadne`.

use std::fmt;
use std::ops::Range;

/// A single error located in a source file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Diagnostic {
    /// The file name as shown to the user (or `<input>`).
    pub file: String,
    /// The whole source text the span points into.
    pub source: String,
    /// Byte range of the offending text.
    pub span: Range<usize>,
    /// The headline ("expected `;` after assignment").
    pub message: String,
    /// The label under the underline (may be empty).
    pub label: String,
}

impl Diagnostic {
    pub fn new(
        file: impl Into<String>,
        source: impl Into<String>,
        span: Range<usize>,
        message: impl Into<String>,
    ) -> Self {
        let source = source.into();
        let start = span.start.min(source.len());
        let end = span.end.clamp(start, source.len());
        Diagnostic {
            file: file.into(),
            source,
            span: start..end,
            message: message.into(),
            label: String::new(),
        }
    }

    pub fn with_label(mut self, label: impl Into<String>) -> Self {
        self.label = label.into();
        self
    }

    /// 1-based (line, column) of the span start; the column counts characters.
    pub fn line_col(&self) -> (usize, usize) {
        line_col(&self.source, self.span.start)
    }

    /// Renders the diagnostic with the source line and an underline, without colour.
    pub fn render(&self) -> String {
        use ariadne::{Config, Label, Report, ReportKind, Source};
        let (line, col) = self.line_col();
        let mut out = Vec::new();
        let span = (self.file.as_str(), self.span.clone());
        let label_text = if self.label.is_empty() {
            self.message.clone()
        } else {
            self.label.clone()
        };
        let report = Report::build(ReportKind::Error, span.clone())
            .with_config(Config::default().with_color(false))
            .with_message(format!("{}:{}:{}: {}", self.file, line, col, self.message))
            .with_label(Label::new(span).with_message(label_text))
            .finish();
        if report
            .write(
                (self.file.as_str(), Source::from(self.source.as_str())),
                &mut out,
            )
            .is_err()
        {
            return format!("{}:{}:{}: {}", self.file, line, col, self.message);
        }
        String::from_utf8_lossy(&out).into_owned()
    }
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (line, col) = self.line_col();
        write!(f, "{}:{}:{}: {}", self.file, line, col, self.message)
    }
}

impl std::error::Error for Diagnostic {}

/// 1-based line and character column of byte offset `pos` in `src`.
pub fn line_col(src: &str, pos: usize) -> (usize, usize) {
    let pos = pos.min(src.len());
    let mut line = 1;
    let mut line_start = 0;
    for (i, c) in src.char_indices() {
        if i >= pos {
            break;
        }
        if c == '\n' {
            line += 1;
            line_start = i + 1;
        }
    }
    let col = src[line_start..pos].chars().count() + 1;
    (line, col)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_col_counts_lines_and_chars() {
        let src = "ab\ncd√e\nf";
        assert_eq!(line_col(src, 0), (1, 1));
        assert_eq!(line_col(src, 3), (2, 1));
        let e = src.find('e').unwrap();
        assert_eq!(line_col(src, e), (2, 4));
    }

    #[test]
    fn render_names_location_and_underlines() {
        let d = Diagnostic::new("m.kyx", "x := 1\ny := ;", 12..13, "expected a term");
        let r = d.render();
        assert!(r.contains("m.kyx:2:6"), "{r}");
        assert!(r.contains("y := ;"), "{r}");
    }
}
