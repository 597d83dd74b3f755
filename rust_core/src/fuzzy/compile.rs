//! Building an engine: [`Engine::new`] from variables and rule texts, and `Engine::assemble`,
//! which every way of making an engine goes through (the builder, the FLL reader,
//! `Engine::with_term_points`): it checks the whole engine (names, limits, at least one rule)
//! and compiles it into [`Compiled`], the flat index form every inference path reads, with the
//! fast path's tables where the engine has the structure for them (`super::fast`).

use super::fll::parse_rule;
use super::{
    check_variable, fast, validate_engine_name, Engine, InputVariable, OutputVariable, RuleBlock,
};
use super::{MAX_INPUTS, MAX_INPUT_TERMS, MAX_OUTPUT_TERMS, MAX_RULES};
use crate::error::{Error, Result};

/// Flat index form of the rules and terms, built once; every inference path reads it (the
/// general path its flat arrays, the fast path its tables too).
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Compiled {
    /// Per input: `(lo, hi, first term, end term)` in `in_points`.
    pub(super) inputs: Vec<(f64, f64, usize, usize)>,
    pub(super) in_points: Vec<[f64; 4]>,
    /// Flattened antecedent membership indices (into `in_points` order).
    pub(super) ante: Vec<u16>,
    /// Per rule: end offset in `ante`.
    pub(super) rule_end: Vec<u32>,
    pub(super) consequent: Vec<u16>,
    pub(super) out_points: Vec<[f64; 4]>,
    pub(super) out_range: (f64, f64),
    pub(super) fallback: f64,
    /// The fast path's rule index. Input 0 is the pivot: `pivot_rules[t]` lists the rules
    /// with an antecedent on input 0's term `t` (only those can fire when `t` does);
    /// `free_rules` those without an antecedent on input 0 (always evaluated).
    pub(super) pivot_rules: Vec<Vec<u16>>,
    pub(super) free_rules: Vec<u16>,
    /// Per rule: its range in `ante`.
    pub(super) rule_start: Vec<u32>,
    /// Per input: the candidate-term table if its terms overlap at most three at a time
    /// (`fast::SparseInput`; same bits), else `None` (every term is evaluated).
    pub(super) sparse: Vec<Option<fast::SparseInput>>,
    /// The closed-form centroid, if the output terms have the structure it needs.
    pub(super) fast_out: Option<fast::FastOutput>,
    /// The direct path (every input sparse, closed-form output, small tables).
    pub(super) direct: Option<fast::Direct>,
    /// The direct path laid out for eight rows at a time (`infer_block`; same bits).
    pub(super) block: Option<fast::Block>,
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
    pub(super) fn assemble(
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
}
