//! The engine's term points as one flat list, and the same engine rebuilt from new points:
//! what the CMA-ES tuner of the Python package moves (through the bindings).

use super::{Engine, Shape, Term};
use crate::error::{Error, Result};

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
