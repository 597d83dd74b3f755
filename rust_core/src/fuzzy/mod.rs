//! A small Mamdani fuzzy engine and a reader/writer for the subset of FLL (fuzzylite's
//! language) it supports.
//!
//! Types are named as FLL names them: [`Engine`], [`InputVariable`], [`OutputVariable`],
//! [`Term`], [`RuleBlock`], [`Rule`].
//!
//! Semantics (docs/architecture.md):
//! - terms are `Triangle a b c` or `Trapezoid a b c d` (a shoulder is a trapezoid whose first
//!   two or last two points coincide); memberships follow fuzzylite exactly;
//! - rules are conjunctions `if a is T1 and b is T2 ... then out is T`; AND = min,
//!   implication = min, aggregation = max;
//! - the centroid is computed **exactly** on the piecewise-linear aggregate over the output
//!   variable's range (see [`centroid`]); there is no sampling grid. Engines with the common
//!   structure (at most two output terms over any point, few terms per input point: the
//!   shipped FLC_C and FLC_T) take a compiled fast path with the centroid in closed form,
//!   within 1e-12 of the output range of the general path's (see `fast`);
//! - inputs outside a variable's range are clamped to it;
//! - if no rule fires (or the fired consequents have no area inside the output range), the
//!   output is the output variable's `default` if it is finite, else the midpoint of the output
//!   range, and [`Inference::fired`] is `false`.
//!
//! An engine has exactly one output variable and one rule block: the FLL reader rejects a
//! second `OutputVariable:` or `RuleBlock:` with its line number.
//!
//! Inference allocates nothing: memberships and clip levels live in fixed-size stack arrays,
//! so an engine is at most [`MAX_INPUTS`] inputs, [`MAX_INPUT_TERMS`] input terms in all,
//! [`MAX_OUTPUT_TERMS`] output terms and [`MAX_RULES`] rules (checked when it is built).
//! `Engine` holds no interior mutability: it is `Send + Sync` and can be shared by threads.
//!
//! This file holds the model's types and their accessors; the rest, by job:
//! - `compile`: building an engine ([`Engine::new`]; the checks of the whole engine and the
//!   compiled index form every inference path reads);
//! - `infer`: the inference entry points ([`Engine::infer`], [`Engine::infer_unchecked`],
//!   [`Engine::infer_block`], the general path, [`Engine::firing_strengths`],
//!   [`Engine::clip_levels`]);
//! - `fast`: the compiled fast path (sparse memberships, the closed-form centroid, the direct
//!   table, its row paths and its lanes over a block of rows);
//! - [`centroid`]: the exact centroid of the general path;
//! - `fll`: the FLL reader and writer ([`Engine::from_fll`], [`Engine::to_fll`]) and the rule
//!   grammar, which [`Engine::new`] reads its rule texts with too;
//! - `tune`: the term points as one list and an engine rebuilt from new ones
//!   ([`Engine::term_points`], [`Engine::with_term_points`]), for the tuners.

pub mod centroid;
mod compile;
mod fast;
mod fll;
mod infer;
mod tune;

pub use tune::TermPoints;

use crate::error::{Error, Result};
use compile::Compiled;
use std::fmt;

/// Rows per call worth giving [`Engine::infer_block`]: it groups up to this many rows at a
/// time by their inputs' cells, and the larger the groups, the more rows take its lanes.
pub const BLOCK_ROWS: usize = 1024;
/// Most input variables an engine may have.
pub const MAX_INPUTS: usize = 16;
/// Most terms over all input variables together.
pub const MAX_INPUT_TERMS: usize = 64;
/// Most terms the output variable may have.
pub const MAX_OUTPUT_TERMS: usize = 64;
/// Most rules an engine may have.
pub const MAX_RULES: usize = 256;

/// Words that cannot be used as names.
const RESERVED: [&str; 12] = [
    "if",
    "is",
    "and",
    "or",
    "then",
    "with",
    "not",
    "very",
    "somewhat",
    "seldom",
    "extremely",
    "any",
];

/// The shape of a term, with its points in the variable's units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// Rises from `a` to 1 at `b`, falls to 0 at `c`. `a <= b <= c`, `a < c`.
    Triangle { a: f64, b: f64, c: f64 },
    /// Rises from `a` to 1 at `b`, flat to `c`, falls to 0 at `d`. `a <= b <= c <= d`, `a < d`.
    /// `a == b` is a left shoulder (1 from `a` on), `c == d` a right shoulder.
    Trapezoid { a: f64, b: f64, c: f64, d: f64 },
}

impl Shape {
    /// The four corner points `[a, b, c, d]` (a triangle's peak is `b == c`).
    #[inline]
    pub fn points(&self) -> [f64; 4] {
        match *self {
            Shape::Triangle { a, b, c } => [a, b, b, c],
            Shape::Trapezoid { a, b, c, d } => [a, b, c, d],
        }
    }

    /// The FLL type name.
    pub fn type_name(&self) -> &'static str {
        match self {
            Shape::Triangle { .. } => "Triangle",
            Shape::Trapezoid { .. } => "Trapezoid",
        }
    }

    fn validate(&self) -> std::result::Result<(), String> {
        let p = self.points();
        if p.iter().any(|v| !v.is_finite()) {
            return Err(format!(
                "{} points must be finite numbers",
                self.type_name()
            ));
        }
        match *self {
            Shape::Triangle { a, b, c } => {
                if !(a <= b && b <= c) {
                    return Err(format!(
                        "Triangle points out of order: need a <= b <= c, got {a} {b} {c}"
                    ));
                }
                if a == c {
                    return Err(format!("degenerate Triangle: a == c == {a}"));
                }
            }
            Shape::Trapezoid { a, b, c, d } => {
                if !(a <= b && b <= c && c <= d) {
                    return Err(format!(
                        "Trapezoid points out of order: need a <= b <= c <= d, got {a} {b} {c} {d}"
                    ));
                }
                if a == d {
                    return Err(format!("degenerate Trapezoid: a == d == {a}"));
                }
            }
        }
        Ok(())
    }
}

/// Membership of `x` in the shape with corners `p` (fuzzylite's Triangle/Trapezoid).
#[inline(always)]
pub(crate) fn membership(p: &[f64; 4], x: f64) -> f64 {
    let [a, b, c, d] = *p;
    if x < a || x > d {
        0.0
    } else if x < b {
        (x - a) / (b - a)
    } else if x <= c {
        1.0
    } else if x < d {
        (d - x) / (d - c)
    } else {
        0.0
    }
}

/// A named membership function.
#[derive(Clone, Debug, PartialEq)]
pub struct Term {
    name: String,
    shape: Shape,
}

impl Term {
    /// A term of any supported shape; checks the name and the points.
    pub fn new(name: &str, shape: Shape) -> Result<Term> {
        validate_name(name).map_err(Error::Engine)?;
        shape
            .validate()
            .map_err(|m| Error::Engine(format!("term `{name}`: {m}")))?;
        Ok(Term {
            name: name.to_string(),
            shape,
        })
    }

    pub fn triangle(name: &str, a: f64, b: f64, c: f64) -> Result<Term> {
        Term::new(name, Shape::Triangle { a, b, c })
    }

    pub fn trapezoid(name: &str, a: f64, b: f64, c: f64, d: f64) -> Result<Term> {
        Term::new(name, Shape::Trapezoid { a, b, c, d })
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn shape(&self) -> &Shape {
        &self.shape
    }

    /// The membership degree of `x`, in [0, 1].
    pub fn membership(&self, x: f64) -> f64 {
        membership(&self.shape.points(), x)
    }
}

/// An input variable: a range (inputs are clamped to it) and its terms.
#[derive(Clone, Debug, PartialEq)]
pub struct InputVariable {
    name: String,
    description: String,
    range: (f64, f64),
    lock_range: bool,
    terms: Vec<Term>,
}

/// The output variable: a range (the centroid is taken over it), its terms, and the value
/// used when no rule fires.
#[derive(Clone, Debug, PartialEq)]
pub struct OutputVariable {
    name: String,
    description: String,
    range: (f64, f64),
    lock_range: bool,
    /// `None` stands for FLL's `default: nan` (the midpoint of the range is used).
    default: Option<f64>,
    terms: Vec<Term>,
}

fn check_variable(
    kind: &str,
    name: &str,
    range: (f64, f64),
    terms: &[Term],
) -> std::result::Result<(), String> {
    validate_name(name)?;
    validate_range(range)?;
    if terms.is_empty() {
        return Err(format!("{kind} `{name}` has no terms"));
    }
    for (i, t) in terms.iter().enumerate() {
        if terms[..i].iter().any(|u| u.name == t.name) {
            return Err(format!("{kind} `{name}` defines term `{}` twice", t.name));
        }
    }
    Ok(())
}

impl InputVariable {
    pub fn new(name: &str, range: (f64, f64), terms: Vec<Term>) -> Result<InputVariable> {
        check_variable("InputVariable", name, range, &terms).map_err(Error::Engine)?;
        Ok(InputVariable {
            name: name.to_string(),
            description: String::new(),
            range,
            lock_range: false,
            terms,
        })
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn description(&self) -> &str {
        &self.description
    }

    /// `(min, max)`; inputs are clamped to it.
    pub fn range(&self) -> (f64, f64) {
        self.range
    }

    pub fn lock_range(&self) -> bool {
        self.lock_range
    }

    pub fn terms(&self) -> &[Term] {
        &self.terms
    }

    pub fn term_index(&self, name: &str) -> Option<usize> {
        self.terms.iter().position(|t| t.name == name)
    }
}

impl OutputVariable {
    pub fn new(name: &str, range: (f64, f64), terms: Vec<Term>) -> Result<OutputVariable> {
        check_variable("OutputVariable", name, range, &terms).map_err(Error::Engine)?;
        Ok(OutputVariable {
            name: name.to_string(),
            description: String::new(),
            range,
            lock_range: false,
            default: None,
            terms,
        })
    }

    /// Sets the value returned when no rule fires (`None` or a non-finite value: the midpoint
    /// of the range).
    pub fn with_default(mut self, default: Option<f64>) -> OutputVariable {
        self.default = default.filter(|d| d.is_finite());
        self
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn description(&self) -> &str {
        &self.description
    }

    pub fn range(&self) -> (f64, f64) {
        self.range
    }

    pub fn lock_range(&self) -> bool {
        self.lock_range
    }

    /// The `default:` value, `None` for `nan`.
    pub fn default_value(&self) -> Option<f64> {
        self.default
    }

    /// The value used when no rule fires: `default` if finite, else the range's midpoint.
    pub fn fallback(&self) -> f64 {
        self.default.unwrap_or(0.5 * (self.range.0 + self.range.1))
    }

    pub fn terms(&self) -> &[Term] {
        &self.terms
    }

    pub fn term_index(&self, name: &str) -> Option<usize> {
        self.terms.iter().position(|t| t.name == name)
    }

    /// The aggregate membership `max_t min(heights[t], mu_t(y))` at `y` (terms in order;
    /// missing heights count as 0).
    pub fn aggregate_at(&self, heights: &[f64], y: f64) -> f64 {
        self.terms
            .iter()
            .zip(heights)
            .map(|(t, &h)| t.membership(y).min(h))
            .fold(0.0, f64::max)
    }
}

/// One rule, compiled: `antecedents` are `(input index, term index)` pairs joined by `and`;
/// `consequent` is a term index of the output variable.
#[derive(Clone, Debug, PartialEq)]
pub struct Rule {
    text: String,
    antecedents: Vec<(usize, usize)>,
    consequent: usize,
}

impl Rule {
    /// The rule in canonical FLL form, e.g. `if x is LE and alpha is LB then beta_ref is PS`.
    pub fn text(&self) -> &str {
        &self.text
    }

    pub fn antecedents(&self) -> &[(usize, usize)] {
        &self.antecedents
    }

    pub fn consequent(&self) -> usize {
        self.consequent
    }
}

impl fmt::Display for Rule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text)
    }
}

/// The engine's rules (conjunction Minimum, implication Minimum, activation General).
#[derive(Clone, Debug, PartialEq)]
pub struct RuleBlock {
    name: String,
    description: String,
    rules: Vec<Rule>,
}

impl RuleBlock {
    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn description(&self) -> &str {
        &self.description
    }

    pub fn rules(&self) -> &[Rule] {
        &self.rules
    }
}

/// The result of one inference, for the (single) output variable.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inference {
    /// The crisp output: the exact centroid, or the fallback if nothing fired.
    pub value: f64,
    /// `false` iff no rule fired (or the fired consequents have no area in the output range).
    pub fired: bool,
}

/// A Mamdani engine with one output variable and one rule block.
#[derive(Clone, Debug, PartialEq)]
pub struct Engine {
    name: String,
    description: String,
    inputs: Vec<InputVariable>,
    outputs: Vec<OutputVariable>,
    rule_block: RuleBlock,
    compiled: Compiled,
}

impl Engine {
    /// Reads an engine from FLL. Errors are [`Error::Fll`] with a 1-based line number.
    pub fn from_fll(text: &str) -> Result<Engine> {
        fll::read(text)
    }

    /// Writes the engine as FLL; `Engine::from_fll(&e.to_fll())` gives back an equal engine.
    pub fn to_fll(&self) -> String {
        fll::write(self)
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn description(&self) -> &str {
        &self.description
    }

    pub fn inputs(&self) -> &[InputVariable] {
        &self.inputs
    }

    /// The output variables (always exactly one).
    pub fn outputs(&self) -> &[OutputVariable] {
        &self.outputs
    }

    /// The (single) output variable.
    pub fn output(&self) -> &OutputVariable {
        &self.outputs[0]
    }

    pub fn input_index(&self, name: &str) -> Option<usize> {
        self.inputs.iter().position(|v| v.name == name)
    }

    pub fn rule_block(&self) -> &RuleBlock {
        &self.rule_block
    }

    /// The rules in file order (`Rule::text()` / `Display` give the FLL text).
    pub fn rules(&self) -> &[Rule] {
        &self.rule_block.rules
    }

    /// The rule texts in file order.
    pub fn rule_texts(&self) -> Vec<&str> {
        self.rule_block.rules.iter().map(|r| r.text()).collect()
    }
}

/// A name FLL can write back and a rule can name: letters, digits and `_`, not starting with
/// a digit, not a rule keyword or hedge.
pub(crate) fn validate_name(name: &str) -> std::result::Result<(), String> {
    let ok = !name.is_empty()
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        && !name.starts_with(|c: char| c.is_ascii_digit());
    if !ok {
        return Err(format!(
            "invalid name `{name}`: use letters, digits and _, not starting with a digit"
        ));
    }
    if RESERVED.contains(&name) {
        return Err(format!("invalid name `{name}`: it is a rule keyword"));
    }
    Ok(())
}

/// An engine name `to_fll` can write and `from_fll` read back unchanged: the `Engine:` line's
/// value is trimmed and ends at a `#` or a line break.
pub(crate) fn validate_engine_name(name: &str) -> std::result::Result<(), String> {
    if name.contains(['#', '\n', '\r']) || name.trim() != name {
        return Err(format!(
            "invalid engine name {name:?}: no `#`, no line break, no leading or trailing \
             whitespace"
        ));
    }
    Ok(())
}

pub(crate) fn validate_range((lo, hi): (f64, f64)) -> std::result::Result<(), String> {
    if !(lo.is_finite() && hi.is_finite()) {
        return Err(format!("range must be finite, got {lo} {hi}"));
    }
    if lo >= hi {
        return Err(format!(
            "range minimum must be below its maximum, got {lo} {hi}"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests;
