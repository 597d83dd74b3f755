//! The crate's one error type. Every fallible public function returns `Result<T, Error>`;
//! the Python bindings turn each variant into a `ValueError` carrying the same message, except
//! [`Error::EpisodeState`], which becomes a `RuntimeError`.

use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum Error {
    /// A numeric parameter outside its allowed range.
    #[error("invalid {field} = {value}: allowed {allowed}")]
    InvalidParam {
        field: &'static str,
        value: f64,
        allowed: String,
    },
    /// A name (mode, model, preset) that is not one of the allowed ones.
    #[error("unknown {field} {value:?}: allowed {allowed}")]
    UnknownName {
        field: &'static str,
        value: String,
        allowed: &'static str,
    },
    /// A setting that the others rule out, such as an action mode without the controller it
    /// needs; `field` names the setting.
    #[error("{field} {message}")]
    Incompatible {
        field: &'static str,
        message: &'static str,
    },
    /// An action that is NaN or infinite.
    #[error("action must be finite, got {0}")]
    NonFiniteAction(f64),
    /// `step` called before `reset`, or after the episode ended.
    #[error("{0}")]
    EpisodeState(&'static str),
    /// Serialised state that cannot be restored.
    #[error("cannot restore state: {0}")]
    Restore(String),
    /// A fuzzy-controller definition (FLL) that cannot be read; `line` is 1-based.
    #[error("line {line}: {message}")]
    Fll { line: usize, message: String },
    /// A fuzzy engine that is not well formed.
    #[error("invalid fuzzy engine: {0}")]
    Engine(String),
    /// An ONNX policy that cannot be loaded or run (feature `onnx`).
    #[cfg(feature = "onnx")]
    #[error("{0}")]
    Onnx(#[from] crate::onnx::OnnxError),
}

pub type Result<T> = std::result::Result<T, Error>;
