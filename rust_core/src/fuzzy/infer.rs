//! The inference entry points: [`Engine::infer`] (checked), [`Engine::infer_unchecked`] (the
//! hot path every caller takes), [`Engine::infer_block`] (a block of rows, the same bits),
//! and the general path (every membership, every rule) with the firing strengths and clip
//! levels it computes, for the tests, the tools and the bindings. The fast paths they dispatch
//! to are in `super::fast`.

use super::{
    centroid, membership, Engine, Inference, BLOCK_ROWS, MAX_INPUT_TERMS, MAX_OUTPUT_TERMS,
};
use crate::error::{Error, Result};

impl Engine {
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
    /// Three paths, chosen by the engine's structure when it is built:
    /// - the direct path (`fast::Direct`), for an engine of any size whose every input is
    ///   sparse (its terms overlap at most three at a time), whose output terms overlap at
    ///   most two at a time and whose tables stay small (at most four inputs): a table by
    ///   the inputs' cells gives the terms that can be positive, the rules that can fire and
    ///   their consequents, and the centroid is taken in closed form over those consequents;
    /// - else, for engines of at most 8 output terms and 32 input terms (the paper's
    ///   controllers and most hand-written ones, and a row the direct path gives no value),
    ///   the small-scratch path: only the terms that can be positive (a lookup by cell, for
    ///   the sparse inputs) and only the rules that can fire (those on a firing term of the
    ///   first input, plus the rules not on the first input) evaluated; a rule that cannot
    ///   fire has strength 0 and changes no clip level. Up to there the arithmetic is the
    ///   general path's, so are the clip levels' bits. The centroid is then the closed form
    ///   where the output has it (`fast::FastOutput`), else the general path's;
    /// - else the general path ([`Engine::infer_general`]).
    ///
    /// The closed form is the same exact centroid with other rounding: **not** the general
    /// path's bits, but within 1e-12 of the output range of them; every other step gives
    /// the general path's bits. Every caller (`FlcC`, `FlcT`, `Episode`, `Batch`, the fused
    /// runs) takes this function or [`Engine::infer_block`], which gives its bits row by
    /// row, so they agree bit for bit.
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

    /// [`Engine::infer_unchecked`] without the closed-form centroid (so without the direct
    /// path too): the small-scratch path where the engine is small, with the general path's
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

    /// The general path: every membership, every rule, scratch for the largest engine, the
    /// exact centroid of [`centroid::centroid`]. [`Engine::infer_same_bits`] gives the same
    /// bits; [`Engine::infer_unchecked`] too on engines without the closed-form centroid, and
    /// on those with it (the shipped FLC_C and FLC_T) values within 1e-12 of the output
    /// range, rounded differently. Kept for the tests and benchmarks that compare with it.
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
    /// [`OutputVariable::aggregate_at`](super::OutputVariable::aggregate_at)).
    pub fn clip_levels(&self, inputs: &[f64]) -> Result<Vec<f64>> {
        self.check_inputs(inputs)?;
        let mut heights = [0.0f64; MAX_OUTPUT_TERMS];
        let n = self.clip_levels_into(inputs, &mut heights, None);
        Ok(heights[..n].to_vec())
    }
}
