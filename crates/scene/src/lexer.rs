//! The text of OBJ and MTL files, below the statements: decoding the
//! bytes, logical lines (comments, continuations, line numbers), the rest of
//! a line after its keyword, numbers, and the summary of skipped statements.
//! Both readers (`obj`, `mtl`) use it; it knows neither.
//!
//! Not from the paper. Invariant: every line keeps the 1-based number of the
//! physical line it starts on, so errors and warnings can name it.

use std::borrow::Cow;
use std::collections::HashMap;

use crate::error::{LoadWarning, ParseErrorKind, SceneError, parse_error};

/// The text of an OBJ or MTL file, checked: no NUL byte, valid UTF-8, any
/// byte-order mark removed.
///
/// # Errors
/// [`ParseErrorKind::Binary`] or [`ParseErrorKind::InvalidUtf8`] naming the
/// line of the first bad byte.
pub(crate) fn decode_text<'a>(file: &str, bytes: &'a [u8]) -> Result<&'a str, SceneError> {
    let line_of = |offset: usize| bytes[..offset].iter().filter(|&&b| b == b'\n').count() + 1;
    if bytes.contains(&0) {
        let offset = bytes.iter().position(|&b| b == 0).unwrap_or(0);
        return Err(parse_error(file, line_of(offset), ParseErrorKind::Binary));
    }
    let text = std::str::from_utf8(bytes).map_err(|error| {
        parse_error(
            file,
            line_of(error.valid_up_to()),
            ParseErrorKind::InvalidUtf8,
        )
    })?;
    Ok(text.strip_prefix('\u{feff}').unwrap_or(text))
}

/// The logical lines of OBJ/MTL text with their 1-based numbers: `\n` or
/// `\r\n` ends a line, `#` starts a comment to the end of the line (also
/// after values, as in `Kd 0.63 0.065 0.05 # Red`), and a line whose content
/// ends in `\` continues on the next, as the OBJ specification allows. A
/// comment hides a trailing backslash, so `# C:\models\` does not swallow the
/// line after it.
pub(crate) struct Lines<'a> {
    /// The text not yet split.
    rest: &'a str,
    /// The number of the next physical line.
    next_number: usize,
}

impl<'a> Lines<'a> {
    /// The lines of `text`.
    pub(crate) fn new(text: &'a str) -> Self {
        Lines {
            rest: text,
            next_number: 1,
        }
    }

    /// The next physical line without its end and comment.
    fn physical(&mut self) -> &'a str {
        // One scan for both the line end and the comment start: this loop is
        // most of the time spent outside number parsing.
        let bytes = self.rest.as_bytes();
        let mut comment = None;
        let mut end = bytes.len();
        for (i, &b) in bytes.iter().enumerate() {
            if b == b'\n' {
                end = i;
                break;
            }
            if b == b'#' && comment.is_none() {
                comment = Some(i);
            }
        }
        // Both positions hold ASCII bytes, so they are char boundaries.
        let line = &self.rest[..end];
        self.rest = self.rest.get(end + 1..).unwrap_or("");
        self.next_number += 1;
        match comment {
            Some(comment) => &line[..comment],
            None => line.strip_suffix('\r').unwrap_or(line),
        }
    }
}

/// Strips the continuation backslash from `content`, if it has one.
fn continued(content: &str) -> Option<&str> {
    content.trim_end().strip_suffix('\\')
}

impl<'a> Iterator for Lines<'a> {
    type Item = (usize, Cow<'a, str>);

    fn next(&mut self) -> Option<Self::Item> {
        if self.rest.is_empty() {
            return None;
        }
        let number = self.next_number;
        let first = self.physical();
        let Some(head) = continued(first) else {
            return Some((number, Cow::Borrowed(first)));
        };
        let mut joined = head.to_owned();
        while !self.rest.is_empty() {
            let next = self.physical();
            joined.push(' ');
            match continued(next) {
                Some(head) => joined.push_str(head),
                None => {
                    joined.push_str(next);
                    break;
                }
            }
        }
        Some((number, Cow::Owned(joined)))
    }
}

/// What follows the first token `keyword` of `content`, trimmed: a name that
/// may contain spaces (`usemtl`, `newmtl`, `mtllib`).
pub(crate) fn rest_after_keyword<'a>(content: &'a str, keyword: &str) -> &'a str {
    let content = content.trim_start_matches(|c: char| c.is_ascii_whitespace());
    content
        .get(keyword.len()..)
        .unwrap_or("")
        .trim_matches(|c: char| c.is_ascii_whitespace())
}

/// Parses a finite f32 the way Rust's `str::parse` does (the f32 nearest to
/// the decimal text).
///
/// # Errors
/// [`ParseErrorKind::BadValue`] for text that is not a number,
/// [`ParseErrorKind::NotFinite`] for NaN, infinity or overflow.
pub(crate) fn parse_f32(
    file: &str,
    line: usize,
    what: &'static str,
    token: &str,
) -> Result<f32, SceneError> {
    match token.parse::<f32>() {
        Ok(value) if value.is_finite() => Ok(value),
        Ok(_) => Err(parse_error(
            file,
            line,
            ParseErrorKind::NotFinite {
                what,
                token: token.to_owned(),
            },
        )),
        Err(_) => Err(parse_error(
            file,
            line,
            ParseErrorKind::BadValue {
                what,
                token: token.to_owned(),
                expected: "a number",
            },
        )),
    }
}

/// How many distinct skipped statements [`Ignored`] tracks one by one; a
/// text file that is not OBJ at all would otherwise make a warning per line.
const MAX_IGNORED_KINDS: usize = 16;

/// Statements skipped while reading a file, summarised as one warning per
/// kind (first line and count) rather than one per line.
#[derive(Default)]
pub(crate) struct Ignored {
    /// Per kind: the statement, why it is skipped, its first line, its count.
    kinds: Vec<(String, &'static str, usize, usize)>,
    /// Where each kind is in `kinds`.
    index: HashMap<String, usize>,
    /// Lines of kinds beyond [`MAX_IGNORED_KINDS`]: the first, and how many.
    others: Option<(usize, usize)>,
}

impl Ignored {
    /// Notes that `statement` on `line` was skipped because it `reason`.
    pub(crate) fn note(&mut self, statement: &str, line: usize, reason: &'static str) {
        if let Some(&i) = self.index.get(statement) {
            self.kinds[i].3 += 1;
        } else if self.kinds.len() < MAX_IGNORED_KINDS {
            self.index.insert(statement.to_owned(), self.kinds.len());
            self.kinds.push((statement.to_owned(), reason, line, 1));
        } else {
            let (first, count) = self.others.get_or_insert((line, 0));
            *first = (*first).min(line);
            *count += 1;
        }
    }

    /// The summary warnings, in order of first appearance.
    pub(crate) fn into_warnings(self, file: &str, format: &str, warnings: &mut Vec<LoadWarning>) {
        for (statement, reason, line, count) in self.kinds {
            let message = if count == 1 {
                format!("`{statement}` {reason}; skipped")
            } else {
                format!("`{statement}` {reason}; skipped on {count} lines")
            };
            warnings.push(LoadWarning::at(file, line, message));
        }
        if let Some((line, count)) = self.others {
            warnings.push(LoadWarning::at(
                file,
                line,
                format!("{count} more lines with other statements unknown to {format}; skipped"),
            ));
        }
    }
}
