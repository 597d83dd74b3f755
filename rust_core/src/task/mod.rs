//! The docking task: workspace, reset distribution, outcomes, reward and the `Episode` that
//! steps one rig under one action mode.
//!
//! Public units: lengths as the paper's, angles in **degrees**. Actions arrive normalised to
//! [-1, 1] (clipped; NaN and infinities are errors) and are scaled to +-30 degrees.
//!
//! - `config`: the workspace, tolerances, reset box and their validation ([`TaskConfig`]).
//! - `outcome`: how a step or an episode ended ([`Outcome`], [`StepResult`]).
//! - [`reward`]: the shaped reward.
//! - `step`: the per-env step that [`Episode`] and [`crate::batch::Batch`] share (with the
//!   action mode's controls from [`crate::control`]): the action's scaling, the dynamics step
//!   judged at the dock line, observations, reset draws.
//! - `options`: the randomised rig, the observation noise and the steering rate limit, and
//!   the per-env state they add ([`Extras`]).
//! - `episode`: one rig stepped under one action mode ([`Episode`]).

mod config;
mod episode;
mod options;
mod outcome;
pub mod reward;
mod step;

pub use config::{ResetRange, TaskConfig, Tolerance};
pub use episode::{Episode, Snapshot};
pub use options::{normal_pair, Extras, ExtrasSnapshot, Randomize, NOISE_STREAM, PARAMS_STREAM};
pub use outcome::{Outcome, StepResult};
pub use reward::{potential, terminal_bonus};
pub use step::{
    action_to_deg, advance, advance_with, judge, observe, observe_deg, sample_state, start_of_step,
    OBS_BOUND, OBS_DIM,
};
