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

pub mod centroid;
mod fast;
mod fll;

use crate::error::{Error, Result};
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

/// Words fuzzylite treats as hedges; a rule using one is rejected.
const HEDGES: [&str; 6] = ["not", "very", "somewhat", "seldom", "extremely", "any"];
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

/// Flat index form of the rules and terms, built once; drives the allocation-free fast path.
#[derive(Clone, Debug, PartialEq)]
struct Compiled {
    /// Per input: `(lo, hi, first term, end term)` in `in_points`.
    inputs: Vec<(f64, f64, usize, usize)>,
    in_points: Vec<[f64; 4]>,
    /// Flattened antecedent membership indices (into `in_points` order).
    ante: Vec<u16>,
    /// Per rule: end offset in `ante`.
    rule_end: Vec<u32>,
    consequent: Vec<u16>,
    out_points: Vec<[f64; 4]>,
    out_range: (f64, f64),
    fallback: f64,
    /// The fast path's rule index. Input 0 is the pivot: `pivot_rules[t]` lists the rules
    /// with an antecedent on input 0's term `t` (only those can fire when `t` does);
    /// `free_rules` those without an antecedent on input 0 (always evaluated).
    pivot_rules: Vec<Vec<u16>>,
    free_rules: Vec<u16>,
    /// Per rule: its range in `ante`.
    rule_start: Vec<u32>,
    /// Per input: the candidate-term table if its terms overlap at most three at a time
    /// (`fast::SparseInput`; same bits), else `None` (every term is evaluated).
    sparse: Vec<Option<fast::SparseInput>>,
    /// The closed-form centroid, if the output terms have the structure it needs.
    fast_out: Option<fast::FastOutput>,
    /// The direct path (every input sparse, closed-form output, small tables).
    direct: Option<fast::Direct>,
    /// The direct path laid out for eight rows at a time (`infer_block`; same bits).
    block: Option<fast::Block>,
}

/// Engines with at most this many output terms and input terms take the small-scratch path
/// (same arithmetic, so the same bits as the general one; see `Engine::infer_unchecked`).
const SMALL_OUT: usize = 8;
const SMALL_IN: usize = 32;
const SMALL_BREAKS: usize = 4 * SMALL_OUT + 2;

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
    /// Builds an engine from variables and rule texts (`if x is A and y is B then out is C`).
    /// The engine's name is free text that FLL can carry on its `Engine:` line: no `#`, no
    /// line break, no leading or trailing whitespace (it may be empty).
    pub fn new(
        name: &str,
        inputs: Vec<InputVariable>,
        output: OutputVariable,
        rules: &[&str],
    ) -> Result<Engine> {
        validate_engine_name(name).map_err(Error::Engine)?;
        let mut compiled_rules = Vec::with_capacity(rules.len());
        for (i, text) in rules.iter().enumerate() {
            let rule = parse_rule(text, &inputs, &output)
                .map_err(|m| Error::Engine(format!("rule {}: {m}", i + 1)))?;
            compiled_rules.push(rule);
        }
        Engine::assemble(
            name.to_string(),
            String::new(),
            inputs,
            output,
            RuleBlock {
                name: String::new(),
                description: String::new(),
                rules: compiled_rules,
            },
        )
        .map_err(Error::Engine)
    }

    /// Checks the whole engine (names, limits, at least one rule) and compiles it.
    fn assemble(
        name: String,
        description: String,
        inputs: Vec<InputVariable>,
        output: OutputVariable,
        rule_block: RuleBlock,
    ) -> std::result::Result<Engine, String> {
        if inputs.is_empty() {
            return Err("the engine has no InputVariable".into());
        }
        if inputs.len() > MAX_INPUTS {
            return Err(format!(
                "too many input variables: {} (at most {MAX_INPUTS})",
                inputs.len()
            ));
        }
        for (i, v) in inputs.iter().enumerate() {
            check_variable("InputVariable", &v.name, v.range, &v.terms)?;
            if inputs[..i].iter().any(|u| u.name == v.name) || v.name == output.name {
                return Err(format!("variable `{}` is defined twice", v.name));
            }
        }
        check_variable("OutputVariable", &output.name, output.range, &output.terms)?;
        let n_in_terms: usize = inputs.iter().map(|v| v.terms.len()).sum();
        if n_in_terms > MAX_INPUT_TERMS {
            return Err(format!(
                "too many input terms: {n_in_terms} (at most {MAX_INPUT_TERMS})"
            ));
        }
        if output.terms.len() > MAX_OUTPUT_TERMS {
            return Err(format!(
                "too many output terms: {} (at most {MAX_OUTPUT_TERMS})",
                output.terms.len()
            ));
        }
        if rule_block.rules.is_empty() {
            return Err("the engine has no rules".into());
        }
        if rule_block.rules.len() > MAX_RULES {
            return Err(format!(
                "too many rules: {} (at most {MAX_RULES})",
                rule_block.rules.len()
            ));
        }

        let mut in_points = Vec::with_capacity(n_in_terms);
        let mut cin = Vec::with_capacity(inputs.len());
        let mut first_term = Vec::with_capacity(inputs.len());
        for v in &inputs {
            let start = in_points.len();
            first_term.push(start);
            in_points.extend(v.terms.iter().map(|t| t.shape.points()));
            cin.push((v.range.0, v.range.1, start, in_points.len()));
        }
        let mut ante = Vec::new();
        let mut rule_end = Vec::with_capacity(rule_block.rules.len());
        let mut consequent = Vec::with_capacity(rule_block.rules.len());
        for r in &rule_block.rules {
            for &(vi, ti) in &r.antecedents {
                if vi >= inputs.len() || ti >= inputs[vi].terms.len() {
                    return Err(format!("rule `{}` refers to a missing term", r.text));
                }
                ante.push((first_term[vi] + ti) as u16);
            }
            if r.consequent >= output.terms.len() {
                return Err(format!("rule `{}` refers to a missing term", r.text));
            }
            rule_end.push(ante.len() as u32);
            consequent.push(r.consequent as u16);
        }
        let mut pivot_rules = vec![Vec::new(); inputs[0].terms.len()];
        let mut free_rules = Vec::new();
        let mut rule_start = Vec::with_capacity(rule_block.rules.len());
        for (r, rule) in rule_block.rules.iter().enumerate() {
            rule_start.push(if r == 0 { 0 } else { rule_end[r - 1] });
            let mut on_pivot = false;
            for &(vi, ti) in &rule.antecedents {
                if vi == 0 && !pivot_rules[ti].contains(&(r as u16)) {
                    pivot_rules[ti].push(r as u16);
                }
                on_pivot |= vi == 0;
            }
            if !on_pivot {
                free_rules.push(r as u16);
            }
        }
        let sparse: Vec<Option<fast::SparseInput>> = cin
            .iter()
            .map(|&(_, _, start, end)| fast::SparseInput::new(&in_points[start..end], start))
            .collect();
        let out_points: Vec<[f64; 4]> = output.terms.iter().map(|t| t.shape.points()).collect();
        let fast_out = fast::FastOutput::new(&out_points, output.range.0, output.range.1);
        let direct = fast_out.as_ref().and_then(|fo| {
            let rules: Vec<(Vec<(usize, usize)>, usize)> = rule_block
                .rules
                .iter()
                .map(|r| {
                    let ante = r
                        .antecedents
                        .iter()
                        .map(|&(vi, ti)| (vi, first_term[vi] + ti))
                        .collect();
                    (ante, r.consequent)
                })
                .collect();
            fast::Direct::new(&sparse, &rules, fo)
        });
        let block = match (&direct, &fast_out) {
            (Some(d), Some(fo)) => sparse
                .iter()
                .map(Option::as_ref)
                .collect::<Option<Vec<_>>>()
                .and_then(|sp| fast::Block::new(&sp, &cin, &in_points, d, fo)),
            _ => None,
        };
        let compiled = Compiled {
            sparse,
            fast_out,
            direct,
            block,
            inputs: cin,
            in_points,
            ante,
            rule_end,
            consequent,
            pivot_rules,
            free_rules,
            rule_start,
            out_points,
            out_range: output.range,
            fallback: output.fallback(),
        };
        Ok(Engine {
            name,
            description,
            inputs,
            outputs: vec![output],
            rule_block,
            compiled,
        })
    }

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

    fn check_inputs(&self, inputs: &[f64]) -> Result<()> {
        if inputs.len() != self.inputs.len() {
            return Err(Error::Engine(format!(
                "engine `{}` takes {} inputs, got {}",
                self.name,
                self.inputs.len(),
                inputs.len()
            )));
        }
        if let Some(i) = inputs.iter().position(|v| v.is_nan()) {
            return Err(Error::Engine(format!(
                "input `{}` is NaN",
                self.inputs[i].name
            )));
        }
        Ok(())
    }

    /// Runs the engine: inputs in the order of [`Engine::inputs`], clamped to their ranges.
    /// Errors if the number of inputs is wrong or one is NaN.
    pub fn infer(&self, inputs: &[f64]) -> Result<Inference> {
        self.check_inputs(inputs)?;
        Ok(self.infer_unchecked(inputs))
    }

    /// The hot-path inference: no checks, no allocation. `inputs` must hold one value per
    /// input variable (extra values are ignored; a shorter slice panics); a NaN input has
    /// membership 0 in every term.
    ///
    /// Engines of at most 8 output terms and 32 input terms (the paper's controllers and
    /// most hand-written ones) take a fast path: small scratch arrays, only the terms that
    /// can be positive (a lookup by cell, for inputs whose terms overlap at most three at a
    /// time) and only the rules that can fire (those on a firing term of the first input,
    /// plus the rules not on the first input) evaluated; a rule that cannot fire has
    /// strength 0 and changes no clip level. Up to there the arithmetic is the general
    /// path's, so are the clip levels' bits. If the output terms overlap at most two at a
    /// time, the centroid is then taken in closed form (`fast::FastOutput`): the same
    /// exact centroid with other rounding, within 1e-12 of the output range of the general
    /// path's; with every input sparse too, a table by input cells gives the rules and the
    /// consequents directly (`fast::Direct`). Every caller (`FlcC`, `FlcT`, `Episode`,
    /// `Batch`, the fused runs, `infer_block`) goes through here, so they agree bit for
    /// bit.
    #[inline]
    pub fn infer_unchecked(&self, inputs: &[f64]) -> Inference {
        if let Some(value) = self.infer_direct(inputs) {
            return Inference { value, fired: true };
        }
        if self.is_small() {
            self.infer_small::<true>(inputs)
        } else {
            self.infer_general(inputs)
        }
    }

    /// [`Engine::infer_unchecked`] for a block of `out.len()` rows: `inputs` is `n x k`
    /// row-major (`k` = the number of input variables, `n = out.len()`); `out[r]` gets row
    /// `r`'s value (the fallback if nothing fired, as [`Inference::value`]). The same bits
    /// as `infer_unchecked` row by row; the path is chosen once per block. No allocation.
    ///
    /// # Panics
    /// If `inputs.len() != out.len() * k`.
    pub fn infer_block(&self, inputs: &[f64], out: &mut [f64]) {
        let k = self.inputs.len();
        assert_eq!(
            inputs.len(),
            out.len() * k,
            "infer_block: {} inputs for {} rows of {k}",
            inputs.len(),
            out.len()
        );
        if let Some(b) = &self.compiled.block {
            // The rows grouped by their inputs' cells, eight lanes at a time (`fast::Block`);
            // the rows of small groups and those without a direct value (nothing fired, a
            // tiny area) row by row, as `infer_unchecked` does them.
            const CHUNK: usize = BLOCK_ROWS;
            for (xs, os) in inputs.chunks(CHUNK * k).zip(out.chunks_mut(CHUNK)) {
                let mut redo = [false; CHUNK];
                b.infer_rows(xs, os, &mut redo[..os.len()]);
                for (r, o) in os.iter_mut().enumerate() {
                    if redo[r] {
                        *o = self.infer_direct_row(&xs[r * k..(r + 1) * k]);
                    }
                }
            }
        } else if self.compiled.direct.is_some() {
            for (row, o) in inputs.chunks_exact(k).zip(out.iter_mut()) {
                *o = self.infer_direct_row(row);
            }
        } else if self.is_small() {
            for (row, o) in inputs.chunks_exact(k).zip(out.iter_mut()) {
                *o = self.infer_small::<true>(row).value;
            }
        } else {
            for (row, o) in inputs.chunks_exact(k).zip(out.iter_mut()) {
                *o = self.infer_general(row).value;
            }
        }
    }

    /// One row of `infer_block` on an engine with the direct path: its centroid, else the
    /// small path's value (as `infer_unchecked`).
    #[inline(always)]
    fn infer_direct_row(&self, row: &[f64]) -> f64 {
        match self.infer_direct(row) {
            Some(v) => v,
            None => self.infer_small::<true>(row).value,
        }
    }

    /// The direct path's centroid, if the engine has it and the row's aggregate has an area
    /// (see `fast::Direct`).
    #[inline(always)]
    fn infer_direct(&self, inputs: &[f64]) -> Option<f64> {
        let c = &self.compiled;
        let d = c.direct.as_ref()?;
        let fo = c.fast_out.as_ref()?;
        d.infer(&c.sparse, &c.inputs, &c.in_points, fo, inputs)
    }

    #[inline(always)]
    fn is_small(&self) -> bool {
        let c = &self.compiled;
        c.out_points.len() <= SMALL_OUT && c.in_points.len() <= SMALL_IN
    }

    /// The fast path of [`Engine::infer_unchecked`] (see there).
    #[inline]
    fn infer_small<const CLOSED: bool>(&self, inputs: &[f64]) -> Inference {
        let c = &self.compiled;
        let mut mu = [0.0f64; SMALL_IN];
        // Input 0's candidate terms (local indices), or all of them.
        let mut pivot = [fast::NONE; SMALL_IN];
        let mut n_pivot = 0usize;
        for (i, &(lo, hi, start, end)) in c.inputs.iter().enumerate() {
            let x = inputs[i].clamp(lo, hi);
            match &c.sparse[i] {
                Some(sp) => {
                    for &t in sp.cands(x) {
                        if t != fast::NONE {
                            let t = t as usize;
                            mu[t] = membership(&c.in_points[t], x);
                            if i == 0 {
                                pivot[n_pivot] = t as u16;
                                n_pivot += 1;
                            }
                        }
                    }
                }
                None => {
                    for (m, p) in mu[start..end].iter_mut().zip(&c.in_points[start..end]) {
                        *m = membership(p, x);
                    }
                    if i == 0 {
                        for t in start..end {
                            pivot[n_pivot] = t as u16;
                            n_pivot += 1;
                        }
                    }
                }
            }
        }
        let mut heights = [0.0f64; SMALL_OUT];
        let mut fire = |r: u16| {
            let r = r as usize;
            let mut s = 1.0f64;
            for &a in &c.ante[c.rule_start[r] as usize..c.rule_end[r] as usize] {
                s = s.min(mu[a as usize]);
            }
            let t = c.consequent[r] as usize;
            if s > heights[t] {
                heights[t] = s;
            }
        };
        // Input 0 starts at global term 0: its candidates index `pivot_rules` directly.
        for &t in &pivot[..n_pivot] {
            let t = t as usize;
            if mu[t] > 0.0 {
                for &r in &c.pivot_rules[t] {
                    fire(r);
                }
            }
        }
        for &r in &c.free_rules {
            fire(r);
        }
        if let (true, Some(fo)) = (CLOSED, &c.fast_out) {
            if let Some(value) = fo.centroid(&heights[..c.out_points.len()]) {
                return Inference { value, fired: true };
            }
        }
        // Only the terms with a positive clip level, in order: the centroid skips the others
        // anyway, so this is the same arithmetic, with scratch sized for what fired.
        let mut pts = [[0.0f64; 4]; SMALL_OUT];
        let mut hts = [0.0f64; SMALL_OUT];
        let mut n = 0usize;
        for (p, &h) in c.out_points.iter().zip(&heights) {
            if h > 0.0 {
                pts[n] = *p;
                hts[n] = h;
                n += 1;
            }
        }
        let (lo, hi) = c.out_range;
        let (pts, hts) = (&pts[..n], &hts[..n]);
        let value = match n {
            0 => None,
            1 | 2 => centroid::centroid_cap::<2, 10>(pts, hts, lo, hi),
            3 | 4 => centroid::centroid_cap::<4, 18>(pts, hts, lo, hi),
            _ => centroid::centroid_cap::<SMALL_OUT, SMALL_BREAKS>(pts, hts, lo, hi),
        };
        match value {
            Some(value) => Inference { value, fired: true },
            None => Inference {
                value: c.fallback,
                fired: false,
            },
        }
    }

    /// [`Engine::infer_unchecked`] without the closed-form centroid: the general path's
    /// bits (for the tests that say so).
    #[inline]
    #[doc(hidden)]
    pub fn infer_same_bits(&self, inputs: &[f64]) -> Inference {
        if self.is_small() {
            self.infer_small::<false>(inputs)
        } else {
            self.infer_general(inputs)
        }
    }

    /// The general path: every membership, every rule, scratch for the largest engine.
    /// [`Engine::infer_unchecked`] gives the same bits; kept for the tests that say so.
    #[inline]
    #[doc(hidden)]
    pub fn infer_general(&self, inputs: &[f64]) -> Inference {
        let mut heights = [0.0f64; MAX_OUTPUT_TERMS];
        let n_out = self.clip_levels_into(inputs, &mut heights, None);
        let (lo, hi) = self.compiled.out_range;
        match centroid::centroid(&self.compiled.out_points, &heights[..n_out], lo, hi) {
            Some(value) => Inference { value, fired: true },
            None => Inference {
                value: self.compiled.fallback,
                fired: false,
            },
        }
    }

    /// Computes memberships and each output term's clip level (max over the rules concluding
    /// it of their firing strengths); optionally records every rule's firing strength.
    #[inline(always)]
    fn clip_levels_into(
        &self,
        inputs: &[f64],
        heights: &mut [f64; MAX_OUTPUT_TERMS],
        mut strengths: Option<&mut Vec<f64>>,
    ) -> usize {
        let c = &self.compiled;
        let mut mu = [0.0f64; MAX_INPUT_TERMS];
        for (i, &(lo, hi, start, end)) in c.inputs.iter().enumerate() {
            let x = inputs[i].clamp(lo, hi);
            for (m, p) in mu[start..end].iter_mut().zip(&c.in_points[start..end]) {
                *m = membership(p, x);
            }
        }
        let mut start = 0usize;
        for (r, &end) in c.rule_end.iter().enumerate() {
            let end = end as usize;
            let mut s = 1.0f64;
            for &a in &c.ante[start..end] {
                s = s.min(mu[a as usize]);
            }
            start = end;
            let t = c.consequent[r] as usize;
            if s > heights[t] {
                heights[t] = s;
            }
            if let Some(v) = strengths.as_deref_mut() {
                v.push(s);
            }
        }
        c.out_points.len()
    }

    /// Each rule's firing strength (min of its antecedents' memberships), in file order.
    pub fn firing_strengths(&self, inputs: &[f64]) -> Result<Vec<f64>> {
        self.check_inputs(inputs)?;
        let mut heights = [0.0f64; MAX_OUTPUT_TERMS];
        let mut v = Vec::with_capacity(self.rules().len());
        self.clip_levels_into(inputs, &mut heights, Some(&mut v));
        Ok(v)
    }

    /// Each output term's clip level: the max of the firing strengths of the rules concluding
    /// it (the aggregate is `max_t min(level_t, mu_t(y))`, see
    /// [`OutputVariable::aggregate_at`]).
    pub fn clip_levels(&self, inputs: &[f64]) -> Result<Vec<f64>> {
        self.check_inputs(inputs)?;
        let mut heights = [0.0f64; MAX_OUTPUT_TERMS];
        let n = self.clip_levels_into(inputs, &mut heights, None);
        Ok(heights[..n].to_vec())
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

/// Parses and compiles `if v1 is T1 and v2 is T2 ... then out is T`.
pub(crate) fn parse_rule(
    text: &str,
    inputs: &[InputVariable],
    output: &OutputVariable,
) -> std::result::Result<Rule, String> {
    let tokens: Vec<&str> = text.split_whitespace().collect();
    if tokens.iter().any(|t| t.contains('(') || t.contains(')')) {
        return Err("parentheses are not supported in rules".into());
    }
    if tokens.contains(&"or") {
        return Err("`or` is not supported: rules are conjunctions joined by `and`".into());
    }
    if tokens.contains(&"with") {
        return Err("rule weights (`with`) are not supported".into());
    }
    if let Some(h) = tokens.iter().find(|t| HEDGES.contains(t)) {
        return Err(format!("hedge `{h}` is not supported"));
    }
    if tokens.first() != Some(&"if") {
        return Err("a rule must start with `if`".into());
    }
    let mut i = 1;
    let mut antecedents = Vec::new();
    // Reads `VAR is TERM` at tokens[i..].
    let prop = |i: usize| -> std::result::Result<(&str, &str), String> {
        let var = tokens
            .get(i)
            .ok_or_else(|| "rule ends where a variable is expected".to_string())?;
        match tokens.get(i + 1) {
            Some(&"is") => {}
            Some(t) => return Err(format!("expected `is` after `{var}`, got `{t}`")),
            None => return Err(format!("expected `is` after `{var}`")),
        }
        let term = tokens
            .get(i + 2)
            .ok_or_else(|| format!("expected a term after `{var} is`"))?;
        if ["and", "then", "is", "if"].contains(term) {
            return Err(format!("expected a term after `{var} is`, got `{term}`"));
        }
        Ok((var, term))
    };
    loop {
        let (var, term) = prop(i)?;
        let vi = match inputs.iter().position(|v| v.name == var) {
            Some(vi) => vi,
            None if var == output.name => {
                return Err(format!(
                    "`{var}` is the output variable; antecedents must name input variables"
                ))
            }
            None => return Err(format!("unknown input variable `{var}`")),
        };
        let ti = inputs[vi]
            .term_index(term)
            .ok_or_else(|| format!("input variable `{var}` has no term `{term}`"))?;
        antecedents.push((vi, ti));
        i += 3;
        match tokens.get(i) {
            Some(&"and") => i += 1,
            Some(&"then") => {
                i += 1;
                break;
            }
            Some(t) => return Err(format!("expected `and` or `then`, got `{t}`")),
            None => return Err("expected `then`".into()),
        }
    }
    let (var, term) = prop(i)?;
    if var != output.name {
        if inputs.iter().any(|v| v.name == var) {
            return Err(format!(
                "`{var}` is an input variable; the consequent must name the output variable `{}`",
                output.name
            ));
        }
        return Err(format!("unknown output variable `{var}`"));
    }
    let consequent = output
        .term_index(term)
        .ok_or_else(|| format!("output variable `{var}` has no term `{term}`"))?;
    match tokens.get(i + 3) {
        None => {}
        Some(&"and") => return Err("only one consequent is supported".into()),
        Some(t) => return Err(format!("unexpected `{t}` after the consequent")),
    }
    let mut canonical = String::from("if");
    for (k, &(vi, ti)) in antecedents.iter().enumerate() {
        if k > 0 {
            canonical.push_str(" and");
        }
        canonical.push_str(&format!(
            " {} is {}",
            inputs[vi].name, inputs[vi].terms[ti].name
        ));
    }
    canonical.push_str(&format!(
        " then {} is {}",
        output.name, output.terms[consequent].name
    ));
    Ok(Rule {
        text: canonical,
        antecedents,
        consequent,
    })
}

/// One term's points as an FLL file lists them: its variable (name and range), its name and
/// its 3 (Triangle) or 4 (Trapezoid) points.
#[derive(Clone, Debug, PartialEq)]
pub struct TermPoints {
    pub variable: String,
    pub range: (f64, f64),
    pub term: String,
    pub points: Vec<f64>,
}

impl Shape {
    /// The points as FLL writes them: `a b c` for a Triangle, `a b c d` for a Trapezoid.
    pub fn fll_points(&self) -> Vec<f64> {
        match *self {
            Shape::Triangle { a, b, c } => vec![a, b, c],
            Shape::Trapezoid { a, b, c, d } => vec![a, b, c, d],
        }
    }

    /// The same kind of shape with other points (as many as `fll_points` gives).
    fn with_fll_points(&self, p: &[f64]) -> std::result::Result<Shape, String> {
        match (*self, p) {
            (Shape::Triangle { .. }, &[a, b, c]) => Ok(Shape::Triangle { a, b, c }),
            (Shape::Trapezoid { .. }, &[a, b, c, d]) => Ok(Shape::Trapezoid { a, b, c, d }),
            _ => Err(format!(
                "a {} needs {} points, got {}",
                self.type_name(),
                self.fll_points().len(),
                p.len()
            )),
        }
    }
}

impl Engine {
    /// Every term's points: the inputs' terms in order, then the output's.
    pub fn term_points(&self) -> Vec<TermPoints> {
        let inputs = self.inputs.iter().map(|v| (&v.name, v.range, &v.terms));
        let outputs = self.outputs.iter().map(|v| (&v.name, v.range, &v.terms));
        inputs
            .chain(outputs)
            .flat_map(|(name, range, terms)| {
                terms.iter().map(move |t| TermPoints {
                    variable: name.clone(),
                    range,
                    term: t.name.clone(),
                    points: t.shape.fll_points(),
                })
            })
            .collect()
    }

    /// The same engine (names, ranges, rules) with every term's points replaced, in
    /// `term_points` order; checked and compiled as any new engine is.
    pub fn with_term_points(&self, points: &[Vec<f64>]) -> Result<Engine> {
        let n = self.term_points().len();
        if points.len() != n {
            return Err(Error::Engine(format!(
                "expected the points of {n} terms, got {}",
                points.len()
            )));
        }
        let mut next = points.iter();
        let mut reshape = |var: &str, terms: &[Term]| -> Result<Vec<Term>> {
            terms
                .iter()
                .map(|t| {
                    let p = next.next().expect("counted above");
                    let shape = t
                        .shape
                        .with_fll_points(p)
                        .map_err(|m| Error::Engine(format!("term `{}` of `{var}`: {m}", t.name)))?;
                    Term::new(&t.name, shape).map_err(|e| Error::Engine(format!("`{var}`: {e}")))
                })
                .collect()
        };
        let mut inputs = self.inputs.clone();
        for v in &mut inputs {
            v.terms = reshape(&v.name, &v.terms)?;
        }
        let mut output = self.outputs[0].clone();
        output.terms = reshape(&output.name, &output.terms)?;
        Engine::assemble(
            self.name.clone(),
            self.description.clone(),
            inputs,
            output,
            self.rule_block.clone(),
        )
        .map_err(Error::Engine)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> Engine {
        let a = InputVariable::new(
            "a",
            (0.0, 10.0),
            vec![
                Term::trapezoid("lo", 0.0, 0.0, 2.0, 6.0).unwrap(),
                Term::triangle("hi", 4.0, 10.0, 10.0).unwrap(),
            ],
        )
        .unwrap();
        let out = OutputVariable::new(
            "o",
            (-1.0, 1.0),
            vec![
                Term::triangle("n", -1.0, -1.0, 0.0).unwrap(),
                Term::triangle("p", 0.0, 1.0, 1.0).unwrap(),
            ],
        )
        .unwrap();
        Engine::new(
            "small",
            vec![a],
            out,
            &["if a is lo then o is n", "if a is hi then o is p"],
        )
        .unwrap()
    }

    #[test]
    fn memberships_follow_fuzzylite() {
        let t = Term::triangle("t", 0.0, 1.0, 3.0).unwrap();
        assert_eq!(t.membership(-0.1), 0.0);
        assert_eq!(t.membership(0.0), 0.0);
        assert_eq!(t.membership(0.5), 0.5);
        assert_eq!(t.membership(1.0), 1.0);
        assert_eq!(t.membership(2.0), 0.5);
        assert_eq!(t.membership(3.0), 0.0);
        let s = Term::trapezoid("s", 0.0, 0.0, 1.0, 2.0).unwrap();
        assert_eq!(s.membership(0.0), 1.0);
        assert_eq!(s.membership(-1e-9), 0.0);
        assert_eq!(s.membership(1.5), 0.5);
        let r = Term::trapezoid("r", 0.0, 1.0, 2.0, 2.0).unwrap();
        assert_eq!(r.membership(2.0), 1.0);
        assert_eq!(r.membership(2.0 + 1e-9), 0.0);
    }

    #[test]
    fn single_rule_centroid_is_exact() {
        let e = small();
        // a = 0: only `lo` (mu 1) fires: the triangle (-1,-1,0) has centroid -2/3.
        let r = e.infer(&[0.0]).unwrap();
        assert!(r.fired);
        assert!((r.value + 2.0 / 3.0).abs() < 1e-14, "{}", r.value);
        // Clamping: a = -5 is a = 0.
        assert_eq!(e.infer(&[-5.0]).unwrap(), r);
        // a = 5: lo 0.25, hi 1/6. Symmetric shapes with different clips; check by hand:
        // n clipped at 0.25 over [-1, 0]: area = 0.25*(1 + 0.75)/2, etc. Compare with a grid.
        let h = e.clip_levels(&[5.0]).unwrap();
        assert!((h[0] - 0.25).abs() < 1e-15 && (h[1] - 1.0 / 6.0).abs() < 1e-15);
        let v = e.infer(&[5.0]).unwrap().value;
        let g = centroid::grid_centroid(e.output(), &h, 200_001).unwrap();
        assert!((v - g).abs() < 1e-8, "{v} vs {g}");
    }

    #[test]
    fn errors_never_panic() {
        let e = small();
        assert!(matches!(e.infer(&[]), Err(Error::Engine(_))));
        assert!(matches!(e.infer(&[1.0, 2.0]), Err(Error::Engine(_))));
        let err = e.infer(&[f64::NAN]).unwrap_err();
        assert!(err.to_string().contains("NaN"), "{err}");
        assert!(e.firing_strengths(&[f64::NAN]).is_err());
        assert!(e.infer(&[f64::INFINITY]).unwrap().fired);
    }

    #[test]
    fn nothing_fires_gives_midpoint_or_default() {
        let a = InputVariable::new(
            "a",
            (0.0, 10.0),
            vec![Term::triangle("mid", 4.0, 5.0, 6.0).unwrap()],
        )
        .unwrap();
        let out = OutputVariable::new(
            "o",
            (0.0, 4.0),
            vec![Term::triangle("t", 0.0, 1.0, 2.0).unwrap()],
        )
        .unwrap();
        let e = Engine::new(
            "e",
            vec![a.clone()],
            out.clone(),
            &["if a is mid then o is t"],
        )
        .unwrap();
        assert_eq!(
            e.infer(&[0.0]).unwrap(),
            Inference {
                value: 2.0,
                fired: false
            }
        );
        assert_eq!(e.firing_strengths(&[0.0]).unwrap(), vec![0.0]);
        let e = Engine::new(
            "e",
            vec![a],
            out.with_default(Some(3.5)),
            &["if a is mid then o is t"],
        )
        .unwrap();
        assert_eq!(
            e.infer(&[9.0]).unwrap(),
            Inference {
                value: 3.5,
                fired: false
            }
        );
        assert!(e.infer(&[5.0]).unwrap().fired);
    }

    #[test]
    fn builder_rejects_bad_rules() {
        let e = small();
        let (a, o) = (e.inputs()[0].clone(), e.output().clone());
        for (rule, msg) in [
            ("if a is lo or a is hi then o is n", "`or`"),
            ("if a is very lo then o is n", "hedge `very`"),
            ("if a is lo then o is n with 0.5", "weights"),
            ("if b is lo then o is n", "unknown input variable `b`"),
            ("if a is mid then o is n", "has no term `mid`"),
            ("if a is lo then o is z", "has no term `z`"),
            ("if a is lo then q is n", "unknown output variable `q`"),
            ("if a is lo", "expected `then`"),
        ] {
            let err = Engine::new("e", vec![a.clone()], o.clone(), &[rule]).unwrap_err();
            assert!(err.to_string().contains(msg), "{rule}: {err}");
        }
        assert!(Engine::new("e", vec![a], o, &[]).is_err());
    }

    /// The same-bits fast path (small scratch, sparse memberships, only the rules that can
    /// fire) gives the general path's bits, and `infer_unchecked` (the closed-form centroid
    /// where the output has the structure, else that same path) is within 1e-12 of the
    /// output range: the shipped controllers (hand and tuned), an engine with rules
    /// off the first input and a repeated antecedent, inputs past the ranges, on the term
    /// corners, and NaN.
    #[test]
    fn fast_paths_match_the_general_path() {
        // The Python package's tuned preset, when the crate sits in the repository.
        let preset = |f: &str| {
            let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../truck_env/presets/tuned/");
            std::fs::read_to_string(format!("{dir}{f}"))
                .ok()
                .and_then(|t| Engine::from_fll(&t).ok())
        };
        let odd = {
            let a = InputVariable::new(
                "a",
                (-5.0, 5.0),
                vec![
                    Term::trapezoid("lo", -5.0, -5.0, -1.0, 0.5).unwrap(),
                    Term::triangle("mid", -2.0, 0.0, 2.0).unwrap(),
                    Term::trapezoid("hi", -0.5, 1.0, 5.0, 5.0).unwrap(),
                ],
            )
            .unwrap();
            let b = InputVariable::new(
                "b",
                (0.0, 1.0),
                vec![
                    Term::triangle("s", 0.0, 0.0, 0.7).unwrap(),
                    Term::triangle("l", 0.2, 1.0, 1.0).unwrap(),
                ],
            )
            .unwrap();
            let o = OutputVariable::new(
                "o",
                (-2.0, 2.0),
                vec![
                    Term::triangle("n", -3.0, -1.0, 0.5).unwrap(),
                    Term::trapezoid("z", -1.0, -0.2, 0.2, 1.0).unwrap(),
                    Term::triangle("p", -0.5, 1.0, 3.0).unwrap(),
                ],
            )
            .unwrap();
            Engine::new(
                "odd",
                vec![a, b],
                o,
                &[
                    "if a is lo and b is s then o is n",
                    "if b is l then o is p",
                    "if a is mid and a is hi then o is z",
                    "if b is s and a is mid then o is z",
                    "if a is hi then o is p",
                ],
            )
            .unwrap()
        };
        let mut engines = vec![
            crate::control::default_flc_t(),
            crate::control::default_flc_c(),
            odd,
        ];
        engines.extend(preset("flc_t.fll"));
        engines.extend(preset("flc_c.fll"));
        let mut state = 0x5851_f42d_4c95_7f2du64;
        let mut rnd = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for e in &engines {
            let corners: Vec<Vec<f64>> = e
                .inputs()
                .iter()
                .map(|v| {
                    v.terms()
                        .iter()
                        .flat_map(|t| t.shape().points())
                        .chain([v.range().0, v.range().1, f64::NAN, 1e300, -1e300])
                        .collect()
                })
                .collect();
            let mut checked = 0;
            for k in 0..40_000 {
                let x: Vec<f64> = e
                    .inputs()
                    .iter()
                    .enumerate()
                    .map(|(i, v)| {
                        let (lo, hi) = v.range();
                        if k % 5 == 0 {
                            corners[i][(rnd() * corners[i].len() as f64) as usize]
                        } else {
                            lo - 0.1 * (hi - lo) + 1.2 * (hi - lo) * rnd()
                        }
                    })
                    .collect();
                let (f, g) = (e.infer_same_bits(&x), e.infer_general(&x));
                assert_eq!(f.fired, g.fired, "{} at {x:?}", e.name());
                assert_eq!(
                    f.value.to_bits(),
                    g.value.to_bits(),
                    "{} at {x:?}",
                    e.name()
                );
                // The closed-form centroid (engines with the structure): within 1e-12 of the
                // output range; without it, infer_unchecked is the same-bits path.
                let u = e.infer_unchecked(&x);
                assert_eq!(u.fired, g.fired, "{} at {x:?}", e.name());
                if e.compiled.fast_out.is_some() {
                    let (lo, hi) = e.output().range();
                    assert!(
                        (u.value - g.value).abs() <= 1e-12 * (hi - lo),
                        "{} at {x:?}: {} vs {}",
                        e.name(),
                        u.value,
                        g.value
                    );
                } else {
                    assert_eq!(
                        u.value.to_bits(),
                        g.value.to_bits(),
                        "{} at {x:?}",
                        e.name()
                    );
                }
                checked += 1;
            }
            assert_eq!(checked, 40_000);
        }
    }

    #[test]
    fn engine_is_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<Engine>();
    }

    #[test]
    fn term_points_round_trip_and_are_checked() {
        let files = [
            include_str!("../../controllers/flc_t.fll"),
            include_str!("../../controllers/flc_c.fll"),
        ];
        for text in files {
            let e = Engine::from_fll(text).unwrap();
            let tp = e.term_points();
            let pts: Vec<Vec<f64>> = tp.iter().map(|t| t.points.clone()).collect();
            assert_eq!(e.with_term_points(&pts).unwrap(), e);
            let mut moved = pts.clone();
            moved[0] = moved[0].iter().map(|v| v + 0.5).collect();
            let m = e.with_term_points(&moved).unwrap();
            assert_eq!(m.term_points()[0].points, moved[0]);
            assert_eq!(m.rules(), e.rules());
            let mut bad = pts.clone();
            bad[1].reverse();
            assert!(matches!(e.with_term_points(&bad), Err(Error::Engine(_))));
            assert!(e.with_term_points(&pts[1..]).is_err());
            let mut short = pts.clone();
            short[0].pop();
            assert!(e.with_term_points(&short).is_err());
        }
    }
}
