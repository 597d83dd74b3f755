//! The rule grammar: `if v1 is T1 and v2 is T2 ... then out is T`, parsed and compiled against
//! the engine's variables, for the FLL reader's `rule:` lines and [`Engine::new`]'s rule texts
//! alike.
//!
//! [`Engine::new`]: crate::fuzzy::Engine::new

use crate::fuzzy::{InputVariable, OutputVariable, Rule};

/// Words fuzzylite treats as hedges; a rule using one is rejected.
const HEDGES: [&str; 6] = ["not", "very", "somewhat", "seldom", "extremely", "any"];

/// Parses and compiles `if v1 is T1 and v2 is T2 ... then out is T`.
pub(in crate::fuzzy) fn parse_rule(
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
