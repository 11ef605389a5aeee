//! The data crate's one error type.

/// What can go wrong reading a log or a trace. Every variant names the file and, where it applies, the
/// line (1-based), the field and the value.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DataError {
    /// The file could not be read.
    #[error("{file}: cannot read: {message}")]
    Io {
        /// Path of the file.
        file: String,
        /// The operating system's message.
        message: String,
    },
    /// The file or folder could not be written.
    #[error("{file}: cannot write: {message}")]
    Write {
        /// Path of the file or folder.
        file: String,
        /// The operating system's message.
        message: String,
    },
    /// The file holds no data rows.
    #[error("{file}: no data rows (expected {expected})")]
    Empty {
        /// Path of the file.
        file: String,
        /// What a valid file holds.
        expected: &'static str,
    },
    /// A row has the wrong number of fields.
    #[error("{file}:{line}: {found} fields, expected {expected} ({layout})")]
    WrongWidth {
        /// Path of the file.
        file: String,
        /// 1-based line number.
        line: usize,
        /// Fields found.
        found: usize,
        /// Fields expected.
        expected: usize,
        /// Which layout was expected.
        layout: &'static str,
    },
    /// A field does not hold a valid value.
    #[error("{file}:{line}: field {column} ({field}) = {value:?}: expected {expected}")]
    Malformed {
        /// Path of the file.
        file: String,
        /// 1-based line number.
        line: usize,
        /// 0-based column.
        column: usize,
        /// Name of the field.
        field: &'static str,
        /// The text found.
        value: String,
        /// What a valid value looks like.
        expected: &'static str,
    },
    /// An option's value is not valid.
    #[error("{option} {value:?}: expected {expected}")]
    Option {
        /// The option.
        option: &'static str,
        /// The text given.
        value: String,
        /// What a valid value looks like.
        expected: &'static str,
    },
}
