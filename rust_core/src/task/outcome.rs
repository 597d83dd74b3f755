//! How a step or an episode ended.

/// How an episode ended (or that it has not).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
#[repr(u8)]
pub enum Outcome {
    #[default]
    Running = 0,
    /// Reached `y <= 0` within the docking tolerances.
    Docked = 1,
    /// Reached `y <= 0` outside them.
    Missed = 2,
    /// `|beta|` exceeded the jackknife limit (90 degrees).
    Jackknifed = 3,
    /// Left the workspace: `|x| > x_limit` or `y > y_max`.
    OutOfBounds = 4,
    /// The step limit was reached first.
    Truncated = 5,
}

impl Outcome {
    pub const ALL: [Outcome; 6] = [
        Outcome::Running,
        Outcome::Docked,
        Outcome::Missed,
        Outcome::Jackknifed,
        Outcome::OutOfBounds,
        Outcome::Truncated,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Outcome::Running => "running",
            Outcome::Docked => "docked",
            Outcome::Missed => "missed",
            Outcome::Jackknifed => "jackknifed",
            Outcome::OutOfBounds => "out_of_bounds",
            Outcome::Truncated => "truncated",
        }
    }

    pub fn from_code(code: u8) -> Option<Outcome> {
        Outcome::ALL.get(code as usize).copied()
    }

    /// Docked, Missed, Jackknifed or OutOfBounds: the MDP reached a terminal state.
    pub fn is_terminal(self) -> bool {
        matches!(
            self,
            Outcome::Docked | Outcome::Missed | Outcome::Jackknifed | Outcome::OutOfBounds
        )
    }

    pub fn is_done(self) -> bool {
        self != Outcome::Running
    }
}

/// What one step produced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepResult {
    pub reward: f64,
    pub outcome: Outcome,
    /// Steering angle applied in the step, degrees.
    pub theta_deg: f64,
}

impl StepResult {
    pub fn terminated(&self) -> bool {
        self.outcome.is_terminal()
    }
    pub fn truncated(&self) -> bool {
        self.outcome == Outcome::Truncated
    }
}
