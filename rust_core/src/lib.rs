//! truck_core: the truck-and-trailer backer-upper simulation and cascaded fuzzy control behind
//! truck-env. Pure Rust; the Python bindings (`python` module) compile only with the `python`
//! cargo feature.

pub mod batch;
pub mod control;
pub mod detmath;
pub mod dynamics;
pub mod error;
pub mod fuzzy;
pub mod infeasible;
pub mod isa;
#[cfg(feature = "onnx")]
pub mod onnx;
pub mod planner;
pub mod seeding;
pub mod task;

#[cfg(feature = "python")]
mod python;

pub use dynamics::{step, wrap_angle, Model, Params, State};
pub use error::{Error, Result};
