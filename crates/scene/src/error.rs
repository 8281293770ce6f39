//! Errors and warnings of scene loading (Wavefront OBJ and MTL files).
//!
//! Not from the paper: the paper assumes a scene is given. Invariant: every
//! error names the file and, for a problem in the text, its 1-based line, and
//! its `Display` is one line, `file:line: what is wrong`, so a user can go
//! straight to the spot. A scene is either loaded whole or not at all; what
//! the loader tolerated (a missing MTL file, an unknown statement) is a
//! [`LoadWarning`] kept in the loaded mesh, never printed.

use std::fmt;

/// Why a scene could not be loaded.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SceneError {
    /// The OBJ file itself could not be read. (A missing MTL file is only a
    /// [`LoadWarning`].) The operating system's reason is the error's
    /// `source()`, printed after this message by `{:#}` (anyhow) or any
    /// chain-walking reporter; Display does not repeat it.
    #[error("cannot read {file}")]
    Io {
        /// The file as the caller named it.
        file: String,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// A line of an OBJ or MTL file is malformed.
    #[error("{file}:{line}: {kind}")]
    Parse {
        /// The OBJ or MTL file holding the line.
        file: String,
        /// The 1-based line number (the first line of a statement continued
        /// with a trailing backslash).
        line: usize,
        /// What is wrong with it.
        kind: ParseErrorKind,
    },
    /// The OBJ file is valid text but holds no face, so there is nothing to
    /// trace (an empty file, or a point cloud).
    #[error(
        "{file}: no faces (the file has {vertices} vertices and no `f` line), so there is no scene to load"
    )]
    Empty {
        /// The OBJ file.
        file: String,
        /// How many `v` lines it has.
        vertices: usize,
    },
    /// The grid could not be built (for instance it would exceed the memory
    /// budget even at the coarsest resolution). grid-core's error is the
    /// `source()`.
    #[error("{file}: the grid cannot be built")]
    Grid {
        /// The scene the grid was for.
        file: String,
        /// What grid-core said.
        source: grid_core::GridError,
    },
    /// The build was cancelled by its observer
    /// ([`crate::MeshGrid::build_with_progress`]).
    #[error("{file}: the grid build was cancelled")]
    Cancelled {
        /// The scene the grid was for.
        file: String,
    },
    /// A set of files to load a scene from ([`crate::load_obj_bundle`])
    /// was empty.
    #[error("no file was given, so there is no scene to load")]
    NoFile,
    /// A mesh given as arrays (not read from a file) is inconsistent.
    #[error("invalid mesh: {message}")]
    InvalidMesh {
        /// What is inconsistent.
        message: String,
    },
}

/// The kinds of index a face corner `v/vt/vn` holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IndexKind {
    /// `v`: a position.
    Vertex,
    /// `vt`: a texture coordinate.
    TexCoord,
    /// `vn`: a normal.
    Normal,
}

impl fmt::Display for IndexKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            IndexKind::Vertex => "vertex",
            IndexKind::TexCoord => "texture coordinate",
            IndexKind::Normal => "normal",
        })
    }
}

/// What is wrong with a line, for [`SceneError::Parse`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum ParseErrorKind {
    /// A token is not the number (or other value) the statement needs.
    #[error("bad {what} \"{token}\" (expected {expected})")]
    BadValue {
        /// What the token should have been, e.g. "vertex coordinate".
        what: &'static str,
        /// The token as written.
        token: String,
        /// What would have been accepted, e.g. "a number".
        expected: &'static str,
    },
    /// A number parsed but is NaN or infinite, or too large for `f32`.
    #[error("{what} \"{token}\" is not finite (NaN, infinity, or beyond the f32 range)")]
    NotFinite {
        /// What the number is, e.g. "vertex coordinate".
        what: &'static str,
        /// The token as written.
        token: String,
    },
    /// A statement has too few or too many values.
    #[error("`{statement}` takes {expected}, found {found} value(s)")]
    WrongCount {
        /// The statement keyword, e.g. "v".
        statement: &'static str,
        /// How many values it takes, in words.
        expected: &'static str,
        /// How many the line has.
        found: usize,
    },
    /// A face index is 0; OBJ indices start at 1 (or are negative).
    #[error(
        "{kind} index 0 is invalid (OBJ indices start at 1; negative ones count back from the last)"
    )]
    ZeroIndex {
        /// Which index of the corner.
        kind: IndexKind,
    },
    /// A positive face index is larger than the number of elements the whole
    /// file defines.
    #[error("{kind} index {index} is out of range (the file defines {count})")]
    IndexOutOfRange {
        /// Which index of the corner.
        kind: IndexKind,
        /// The index as written.
        index: i64,
        /// How many elements of that kind the file defines.
        count: usize,
    },
    /// A negative (relative) face index reaches before the first element.
    #[error(
        "relative {kind} index {index} reaches before the first one (only {count} defined before this line)"
    )]
    RelativeIndexBeforeStart {
        /// Which index of the corner.
        kind: IndexKind,
        /// The index as written.
        index: i64,
        /// How many elements of that kind precede the line.
        count: usize,
    },
    /// A face has fewer than 3 corners.
    #[error("face has {count} vertices (a face needs at least 3)")]
    TooFewVertices {
        /// How many corners it has.
        count: usize,
    },
    /// The line holds a NUL byte: the file is binary, not OBJ/MTL text.
    #[error("binary data (NUL byte); this is not a text OBJ/MTL file")]
    Binary,
    /// The line is not valid UTF-8 (nor ASCII): not OBJ/MTL text.
    #[error("invalid UTF-8; this is not a text OBJ/MTL file")]
    InvalidUtf8,
    /// A statement that needs a name has none (`newmtl` alone).
    #[error("`{statement}` needs a name")]
    MissingName {
        /// The statement keyword.
        statement: &'static str,
    },
    /// The file has more elements than 32-bit indices (and the
    /// `0xFFFFFFFF` "miss" triangle number of the benchmark protocol) allow.
    #[error("more than {limit} {what}; indices are 32-bit")]
    TooMany {
        /// What overflowed, e.g. "triangles".
        what: &'static str,
        /// The largest count allowed.
        limit: u64,
    },
}

/// Something the loader tolerated and worked around, kept in the loaded mesh
/// (`Mesh::warnings`) rather than printed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LoadWarning {
    /// The OBJ or MTL file it concerns.
    pub file: String,
    /// The 1-based line it concerns, if it concerns one (the first, when
    /// several lines are summarised in one warning).
    pub line: Option<usize>,
    /// What was tolerated and what the loader did instead.
    pub message: String,
}

impl LoadWarning {
    /// A warning about one line (or the first of several).
    pub(crate) fn at(file: &str, line: usize, message: impl Into<String>) -> Self {
        LoadWarning {
            file: file.to_owned(),
            line: Some(line),
            message: message.into(),
        }
    }
}

impl fmt::Display for LoadWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "{}:{}: warning: {}", self.file, line, self.message),
            None => write!(f, "{}: warning: {}", self.file, self.message),
        }
    }
}

/// Shorthand for a [`SceneError::Parse`].
pub(crate) fn parse_error(file: &str, line: usize, kind: ParseErrorKind) -> SceneError {
    SceneError::Parse {
        file: file.to_owned(),
        line,
        kind,
    }
}
