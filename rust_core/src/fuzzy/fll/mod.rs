//! Reader and writer for the subset of FLL (fuzzylite's language) the engine supports.
//!
//! Accepted, one `key: value` per line, `#` starting a comment anywhere:
//!
//! ```text
//! Engine: NAME
//!   description: free text
//! InputVariable: NAME
//!   description: ...            enabled: true         range: MIN MAX
//!   lock-range: true|false      term: NAME Triangle a b c | term: NAME Trapezoid a b c d
//! OutputVariable: NAME          (exactly one)
//!   ... as above, plus  aggregation: Maximum   defuzzifier: Centroid [resolution]
//!   default: VALUE|nan          lock-previous: false
//! RuleBlock: [NAME]             (exactly one)
//!   description: ...            enabled: true         conjunction: Minimum|none
//!   disjunction: Maximum|none   implication: Minimum  activation: General
//!   rule: if V is T [and V is T ...] then OUT is T
//! ```
//!
//! Absent `aggregation`, `defuzzifier`, `conjunction` and `implication` mean the only ones we
//! implement (Maximum, Centroid, Minimum, Minimum). Anything else is rejected with its line.
//! The Centroid resolution is accepted and ignored: our centroid is exact.
//!
//! The rule grammar (`rule:` lines here, and the rule texts of [`Engine::new`]) is in `rule`.

mod rule;

pub(super) use rule::parse_rule;

use super::{
    validate_name, validate_range, Engine, InputVariable, OutputVariable, RuleBlock, Shape, Term,
    MAX_INPUTS, MAX_INPUT_TERMS, MAX_OUTPUT_TERMS, MAX_RULES,
};
use crate::error::{Error, Result};
use std::fmt::Write;

fn err(line: usize, message: impl Into<String>) -> Error {
    Error::Fll {
        line,
        message: message.into(),
    }
}

struct VarDraft {
    line: usize,
    name: String,
    description: String,
    range: Option<(f64, f64)>,
    lock_range: bool,
    default: Option<f64>,
    terms: Vec<Term>,
}

impl VarDraft {
    fn new(line: usize, name: String) -> Self {
        VarDraft {
            line,
            name,
            description: String::new(),
            range: None,
            lock_range: false,
            default: None,
            terms: Vec::new(),
        }
    }

    fn finish(&self, kind: &str) -> Result<(f64, f64)> {
        let range = self
            .range
            .ok_or_else(|| err(self.line, format!("{kind} `{}` has no range", self.name)))?;
        if self.terms.is_empty() {
            return Err(err(
                self.line,
                format!("{kind} `{}` has no terms", self.name),
            ));
        }
        Ok(range)
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Section {
    None,
    Engine,
    Input,
    Output,
    Rules,
}

impl Section {
    fn label(self) -> &'static str {
        match self {
            Section::None => "the file's start",
            Section::Engine => "Engine",
            Section::Input => "InputVariable",
            Section::Output => "OutputVariable",
            Section::Rules => "RuleBlock",
        }
    }
}

fn number(line: usize, tok: &str, what: &str) -> Result<f64> {
    let v: f64 = tok
        .parse()
        .map_err(|_| err(line, format!("{what}: `{tok}` is not a number")))?;
    if !v.is_finite() {
        return Err(err(
            line,
            format!("{what}: `{tok}` must be a finite number"),
        ));
    }
    Ok(v)
}

fn boolean(line: usize, key: &str, value: &str) -> Result<bool> {
    match value {
        "true" => Ok(true),
        "false" => Ok(false),
        other => Err(err(
            line,
            format!("{key}: expected true or false, got `{other}`"),
        )),
    }
}

fn parse_term(line: usize, value: &str) -> Result<Term> {
    let toks: Vec<&str> = value.split_whitespace().collect();
    if toks.len() < 2 {
        return Err(err(line, "term: expected `NAME Type numbers...`"));
    }
    let name = toks[0];
    validate_name(name).map_err(|m| err(line, format!("term: {m}")))?;
    let kind = toks[1];
    let want = match kind {
        "Triangle" => 3,
        "Trapezoid" => 4,
        other => {
            return Err(err(
                line,
                format!(
                "term `{name}`: term type `{other}` is not supported (only Triangle and Trapezoid)"
            ),
            ))
        }
    };
    let nums = &toks[2..];
    if nums.len() != want {
        return Err(err(
            line,
            format!(
                "term `{name}`: {kind} takes {want} numbers, got {} (a height parameter is not supported)",
                nums.len()
            ),
        ));
    }
    let mut v = [0.0; 4];
    for (slot, tok) in v.iter_mut().zip(nums) {
        *slot = number(line, tok, &format!("term `{name}`"))?;
    }
    let shape = if want == 3 {
        Shape::Triangle {
            a: v[0],
            b: v[1],
            c: v[2],
        }
    } else {
        Shape::Trapezoid {
            a: v[0],
            b: v[1],
            c: v[2],
            d: v[3],
        }
    };
    shape
        .validate()
        .map_err(|m| err(line, format!("term `{name}`: {m}")))?;
    Ok(Term {
        name: name.to_string(),
        shape,
    })
}

/// Reads FLL text into an engine.
pub(super) fn read(text: &str) -> Result<Engine> {
    let mut section = Section::None;
    let mut engine_name: Option<String> = None;
    let mut engine_description = String::new();
    let mut inputs: Vec<VarDraft> = Vec::new();
    let mut output: Option<VarDraft> = None;
    let mut block: Option<(usize, String, String)> = None;
    let mut conjunction_none: Option<usize> = None;
    let mut rules: Vec<(usize, String)> = Vec::new();
    let mut last_line = 1;

    for (idx, raw) in text.lines().enumerate() {
        let line = idx + 1;
        let content = raw.split('#').next().unwrap_or("").trim();
        if content.is_empty() {
            continue;
        }
        last_line = line;
        let Some((key, value)) = content.split_once(':') else {
            return Err(err(line, format!("expected `key: value`, got `{content}`")));
        };
        let key = key.trim();
        let value = value.trim();
        if section == Section::None && key != "Engine" {
            return Err(err(line, format!("expected `Engine:` first, got `{key}:`")));
        }
        let misplaced = || {
            err(
                line,
                format!("`{key}` is not allowed in {}", section.label()),
            )
        };
        match key {
            "Engine" => {
                if engine_name.is_some() {
                    return Err(err(line, "a second `Engine:` (one engine per file)"));
                }
                engine_name = Some(value.to_string());
                section = Section::Engine;
            }
            "InputVariable" | "OutputVariable" => {
                validate_name(value).map_err(|m| err(line, format!("{key}: {m}")))?;
                if inputs.iter().any(|v| v.name == value)
                    || output.as_ref().is_some_and(|v| v.name == value)
                {
                    return Err(err(line, format!("variable `{value}` is defined twice")));
                }
                if key == "InputVariable" {
                    if inputs.len() == MAX_INPUTS {
                        return Err(err(
                            line,
                            format!("too many input variables (at most {MAX_INPUTS})"),
                        ));
                    }
                    inputs.push(VarDraft::new(line, value.to_string()));
                    section = Section::Input;
                } else {
                    if output.is_some() {
                        return Err(err(
                            line,
                            "only one OutputVariable is supported (single-output engines)",
                        ));
                    }
                    output = Some(VarDraft::new(line, value.to_string()));
                    section = Section::Output;
                }
            }
            "RuleBlock" => {
                if block.is_some() {
                    return Err(err(line, "only one RuleBlock is supported"));
                }
                block = Some((line, value.to_string(), String::new()));
                section = Section::Rules;
            }
            "description" => {
                let d = value.to_string();
                match section {
                    Section::Engine => engine_description = d,
                    Section::Input => inputs.last_mut().unwrap().description = d,
                    Section::Output => output.as_mut().unwrap().description = d,
                    Section::Rules => block.as_mut().unwrap().2 = d,
                    Section::None => unreachable!(),
                }
            }
            "enabled" => {
                if !matches!(section, Section::Input | Section::Output | Section::Rules) {
                    return Err(misplaced());
                }
                if !boolean(line, key, value)? {
                    return Err(err(line, "enabled: false is not supported"));
                }
            }
            "range" | "lock-range" | "term" => {
                let var = match section {
                    Section::Input => inputs.last_mut().unwrap(),
                    Section::Output => output.as_mut().unwrap(),
                    _ => return Err(misplaced()),
                };
                match key {
                    "range" => {
                        let toks: Vec<&str> = value.split_whitespace().collect();
                        if toks.len() != 2 {
                            return Err(err(
                                line,
                                format!("range: expected two numbers, got `{value}`"),
                            ));
                        }
                        let r = (
                            number(line, toks[0], "range")?,
                            number(line, toks[1], "range")?,
                        );
                        validate_range(r).map_err(|m| err(line, m))?;
                        var.range = Some(r);
                    }
                    "lock-range" => var.lock_range = boolean(line, key, value)?,
                    _ => {
                        let t = parse_term(line, value)?;
                        if var.terms.iter().any(|u| u.name == t.name) {
                            return Err(err(
                                line,
                                format!("variable `{}` defines term `{}` twice", var.name, t.name),
                            ));
                        }
                        var.terms.push(t);
                        let total: usize = inputs.iter().map(|v| v.terms.len()).sum();
                        if section == Section::Input && total > MAX_INPUT_TERMS {
                            return Err(err(
                                line,
                                format!("too many input terms (at most {MAX_INPUT_TERMS} in all)"),
                            ));
                        }
                        if let (Section::Output, Some(o)) = (section, &output) {
                            if o.terms.len() > MAX_OUTPUT_TERMS {
                                return Err(err(
                                    line,
                                    format!("too many output terms (at most {MAX_OUTPUT_TERMS})"),
                                ));
                            }
                        }
                    }
                }
            }
            "aggregation" | "defuzzifier" | "default" | "lock-previous" => {
                let Some(var) = output.as_mut().filter(|_| section == Section::Output) else {
                    return Err(misplaced());
                };
                match key {
                    "aggregation" => {
                        if value != "Maximum" {
                            return Err(err(
                                line,
                                format!("aggregation `{value}` is not supported (only Maximum)"),
                            ));
                        }
                    }
                    "defuzzifier" => {
                        let toks: Vec<&str> = value.split_whitespace().collect();
                        if toks.first() != Some(&"Centroid") {
                            return Err(err(
                                line,
                                format!("defuzzifier `{value}` is not supported (only Centroid)"),
                            ));
                        }
                        match toks.len() {
                            1 => {}
                            2 => {
                                number(line, toks[1], "defuzzifier resolution")?;
                            }
                            _ => {
                                return Err(err(
                                    line,
                                    format!(
                                    "defuzzifier: expected `Centroid [resolution]`, got `{value}`"
                                ),
                                ))
                            }
                        }
                    }
                    "default" => {
                        var.default = if value.eq_ignore_ascii_case("nan") {
                            None
                        } else {
                            Some(number(line, value, "default")?)
                        };
                    }
                    _ => {
                        if boolean(line, key, value)? {
                            return Err(err(
                                line,
                                "lock-previous: true is not supported (the engine is stateless)",
                            ));
                        }
                    }
                }
            }
            "conjunction" | "disjunction" | "implication" | "activation" | "rule" => {
                if section != Section::Rules {
                    return Err(misplaced());
                }
                let ok = match key {
                    "conjunction" => {
                        if value == "none" {
                            conjunction_none = Some(line);
                        } else {
                            conjunction_none = None;
                        }
                        value == "Minimum" || value == "none"
                    }
                    "disjunction" => value == "Maximum" || value == "none",
                    "implication" => value == "Minimum",
                    "activation" => value == "General",
                    _ => {
                        if rules.len() == MAX_RULES {
                            return Err(err(line, format!("too many rules (at most {MAX_RULES})")));
                        }
                        rules.push((line, value.to_string()));
                        true
                    }
                };
                if !ok {
                    let allowed = match key {
                        "conjunction" => "Minimum or none",
                        "disjunction" => "Maximum or none",
                        "implication" => "Minimum",
                        _ => "General",
                    };
                    return Err(err(
                        line,
                        format!("{key} `{value}` is not supported (only {allowed})"),
                    ));
                }
            }
            other => return Err(err(line, format!("unknown key `{other}`"))),
        }
    }

    let Some(name) = engine_name else {
        return Err(err(1, "expected `Engine:` first: the text is empty"));
    };
    if inputs.is_empty() {
        return Err(err(last_line, "the engine has no InputVariable"));
    }
    let mut vars = Vec::with_capacity(inputs.len());
    for d in &inputs {
        let range = d.finish("InputVariable")?;
        vars.push(InputVariable {
            name: d.name.clone(),
            description: d.description.clone(),
            range,
            lock_range: d.lock_range,
            terms: d.terms.clone(),
        });
    }
    let Some(od) = output else {
        return Err(err(last_line, "the engine has no OutputVariable"));
    };
    let out = OutputVariable {
        range: od.finish("OutputVariable")?,
        name: od.name,
        description: od.description,
        lock_range: od.lock_range,
        default: od.default,
        terms: od.terms,
    };
    let Some((block_line, block_name, block_description)) = block else {
        return Err(err(
            last_line,
            "the engine has no RuleBlock (and so no rules)",
        ));
    };
    if rules.is_empty() {
        return Err(err(block_line, "the engine has no rules"));
    }
    let mut compiled = Vec::with_capacity(rules.len());
    for (line, text) in &rules {
        let r = parse_rule(text, &vars, &out).map_err(|m| err(*line, m))?;
        if r.antecedents.len() > 1 {
            if let Some(cl) = conjunction_none {
                return Err(err(
                    *line,
                    format!("the rule uses `and` but line {cl} sets `conjunction: none`"),
                ));
            }
        }
        compiled.push(r);
    }
    Engine::assemble(
        name,
        engine_description,
        vars,
        out,
        RuleBlock {
            name: block_name,
            description: block_description,
            rules: compiled,
        },
    )
    .map_err(|m| err(block_line, m))
}

/// Writes an engine as FLL (fuzzylite 6 layout). Numbers use Rust's shortest round-trip form.
pub(super) fn write(e: &Engine) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "Engine: {}", e.name);
    if !e.description.is_empty() {
        let _ = writeln!(s, "description: {}", e.description);
    }
    let terms = |s: &mut String, ts: &[Term]| {
        for t in ts {
            let p = t.shape.points();
            let _ = match t.shape {
                Shape::Triangle { a, b, c } => {
                    writeln!(s, "  term: {} Triangle {a} {b} {c}", t.name)
                }
                Shape::Trapezoid { .. } => writeln!(
                    s,
                    "  term: {} Trapezoid {} {} {} {}",
                    t.name, p[0], p[1], p[2], p[3]
                ),
            };
        }
    };
    for v in &e.inputs {
        let _ = writeln!(s, "InputVariable: {}", v.name);
        if !v.description.is_empty() {
            let _ = writeln!(s, "  description: {}", v.description);
        }
        let _ = writeln!(s, "  enabled: true");
        let _ = writeln!(s, "  range: {} {}", v.range.0, v.range.1);
        let _ = writeln!(s, "  lock-range: {}", v.lock_range);
        terms(&mut s, &v.terms);
    }
    for o in &e.outputs {
        let _ = writeln!(s, "OutputVariable: {}", o.name);
        if !o.description.is_empty() {
            let _ = writeln!(s, "  description: {}", o.description);
        }
        let _ = writeln!(s, "  enabled: true");
        let _ = writeln!(s, "  range: {} {}", o.range.0, o.range.1);
        let _ = writeln!(s, "  lock-range: {}", o.lock_range);
        let _ = writeln!(s, "  aggregation: Maximum");
        let _ = writeln!(s, "  defuzzifier: Centroid");
        match o.default {
            Some(d) => {
                let _ = writeln!(s, "  default: {d}");
            }
            None => {
                let _ = writeln!(s, "  default: nan");
            }
        }
        let _ = writeln!(s, "  lock-previous: false");
        terms(&mut s, &o.terms);
    }
    let b = &e.rule_block;
    if b.name.is_empty() {
        let _ = writeln!(s, "RuleBlock:");
    } else {
        let _ = writeln!(s, "RuleBlock: {}", b.name);
    }
    if !b.description.is_empty() {
        let _ = writeln!(s, "  description: {}", b.description);
    }
    let _ = writeln!(s, "  enabled: true");
    let _ = writeln!(s, "  conjunction: Minimum");
    let _ = writeln!(s, "  disjunction: none");
    let _ = writeln!(s, "  implication: Minimum");
    let _ = writeln!(s, "  activation: General");
    for r in &b.rules {
        let _ = writeln!(s, "  rule: {}", r.text);
    }
    s
}
