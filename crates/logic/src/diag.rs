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

    /// Renders the diagnostic with the source line and an underline, without colour. Spans are
    /// byte offsets (so the snippet agrees with the `line:column` header on non-ASCII input);
    /// a line longer than [`MAX_SHOWN_LINE`] bytes is shown as an excerpt around the span.
    pub fn render(&self) -> String {
        use ariadne::{Config, IndexType, Label, Report, ReportKind, Source};
        let (line, col) = self.line_col();
        let line_start = self.source[..self.span.start]
            .rfind('\n')
            .map_or(0, |i| i + 1);
        let line_end = self.source[self.span.start..]
            .find('\n')
            .map_or(self.source.len(), |i| self.span.start + i);
        if line_end - line_start > MAX_SHOWN_LINE {
            return self.render_excerpt(line, col, line_start, line_end);
        }
        let mut out = Vec::new();
        let span = (self.file.as_str(), self.span.clone());
        let label_text = if self.label.is_empty() {
            self.message.clone()
        } else {
            self.label.clone()
        };
        let report = Report::build(ReportKind::Error, span.clone())
            .with_config(
                Config::default()
                    .with_color(false)
                    .with_index_type(IndexType::Byte),
            )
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

impl Diagnostic {
    /// A one-line excerpt of at most about [`MAX_SHOWN_LINE`] bytes around the span start.
    fn render_excerpt(
        &self,
        line: usize,
        col: usize,
        line_start: usize,
        line_end: usize,
    ) -> String {
        let src = &self.source;
        let half = MAX_SHOWN_LINE / 2;
        let mut from = self.span.start.saturating_sub(half).max(line_start);
        while !src.is_char_boundary(from) {
            from -= 1;
        }
        let mut to = (self.span.start + half).min(line_end);
        while !src.is_char_boundary(to) {
            to += 1;
        }
        let prefix = if from > line_start { "…" } else { "" };
        let suffix = if to < line_end { "…" } else { "" };
        let pad = prefix.chars().count() + src[from..self.span.start].chars().count();
        let width = src[self.span.start..self.span.end.min(to).max(self.span.start)]
            .chars()
            .count()
            .max(1);
        let label = if self.label.is_empty() {
            &self.message
        } else {
            &self.label
        };
        let gutter = " ".repeat(line.to_string().len());
        format!(
            "Error: {file}:{line}:{col}: {msg}\n{gutter} ╭─[ {file}:{line}:{col} ]\n{gutter} │\n{line} │ {prefix}{text}{suffix}\n{gutter} │ {sp}{under} {label}\n",
            file = self.file,
            msg = self.message,
            text = &src[from..to],
            sp = " ".repeat(pad),
            under = "^".repeat(width),
        )
    }
}

/// The longest source line a rendered diagnostic shows whole (bytes).
pub const MAX_SHOWN_LINE: usize = 240;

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
    fn non_ascii_snippets_agree_with_the_header() {
        // The span is in bytes: the underline must sit under `@`, on line 3.
        let src = "ä\nöü x\nß y @ z";
        let at = src.find('@').unwrap();
        let d = Diagnostic::new("u.kyx", src, at..at + 1, "unexpected `@`");
        let r = d.render();
        assert!(r.contains("u.kyx:3:5"), "{r}");
        assert!(r.contains(" 3 │ ß y @ z"), "{r}");
    }

    #[test]
    fn long_lines_are_excerpted() {
        let src = format!("{}@{}", "x + ".repeat(100_000), "x".repeat(10));
        let at = src.find('@').unwrap();
        let d = Diagnostic::new("l.kyx", src.as_str(), at..at + 1, "unexpected `@`");
        let r = d.render();
        assert!(r.len() < 2 * MAX_SHOWN_LINE + 200, "{} bytes", r.len());
        assert!(r.contains("l.kyx:1:400001"), "{r}");
        let under = r.lines().last().unwrap();
        let text = r.lines().nth(3).unwrap();
        assert_eq!(
            under.find('^').map(|i| under[..i].chars().count()),
            text.find('@').map(|i| text[..i].chars().count()),
            "{r}"
        );
    }

    #[test]
    fn render_names_location_and_underlines() {
        let d = Diagnostic::new("m.kyx", "x := 1\ny := ;", 12..13, "expected a term");
        let r = d.render();
        assert!(r.contains("m.kyx:2:6"), "{r}");
        assert!(r.contains("y := ;"), "{r}");
    }
}
