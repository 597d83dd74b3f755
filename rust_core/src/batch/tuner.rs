//! Threaded or serial: a large batch is split across rayon's threads, or, auto-tuned, times
//! both now and then and keeps the faster.

use super::kernel::{Lanes, Shared};

/// Smallest number of envs one thread gets.
const MIN_CHUNK: usize = 256;

/// Auto-tuning: every `RETUNE` large steps, `PROBE` of them alternate between threaded and
/// serial stepping, and the faster is kept (the results are identical either way).
const RETUNE: u32 = 4096;
const PROBE: u32 = 8;

/// Chooses between threaded and serial stepping by timing both now and then: on machines
/// whose cores share one physical core (or are busy), threads only add overhead.
#[derive(Clone, Debug, Default)]
pub(super) struct Tuner {
    calls: u32,
    best_par: u64,
    best_ser: u64,
    use_par: bool,
}

impl Tuner {
    /// Whether this call should run threaded, and whether it is a timed probe.
    pub(super) fn choose(&mut self) -> (bool, bool) {
        let k = self.calls % RETUNE;
        if k == 0 {
            self.best_par = u64::MAX;
            self.best_ser = u64::MAX;
        }
        if k < PROBE {
            (k.is_multiple_of(2), true)
        } else {
            (self.use_par, false)
        }
    }

    pub(super) fn record(&mut self, par: bool, probe: bool, ns: u64) {
        if probe {
            let b = if par {
                &mut self.best_par
            } else {
                &mut self.best_ser
            };
            *b = (*b).min(ns);
            if self.calls % RETUNE == PROBE - 1 {
                self.use_par = self.best_par < self.best_ser;
            }
        }
        self.calls = self.calls.wrapping_add(1);
    }
}

/// Steps every env of `lanes`: on rayon's threads when there are at least `threshold` envs
/// (and enough for two threads, and more than one thread), serially otherwise. With a `tuner`
/// (auto-tuning on), a large batch runs threaded or serially as the tuner chooses; without
/// one, always threaded.
pub(super) fn run(
    shared: &Shared<'_>,
    mut lanes: Lanes<'_>,
    threshold: usize,
    mut tuner: Option<&mut Tuner>,
) {
    let n = lanes.len();
    let threads = rayon::current_num_threads().max(1);
    if n >= threshold && n >= 2 * MIN_CHUNK && threads > 1 {
        let (par, probe) = match tuner.as_deref_mut() {
            Some(t) => t.choose(),
            None => (true, false),
        };
        let t0 = probe.then(std::time::Instant::now);
        if par {
            let chunk = n.div_ceil(threads).max(MIN_CHUNK);
            shared.run_parallel(lanes, chunk);
        } else {
            shared.run(&mut lanes);
        }
        if let Some(tuner) = tuner {
            let ns = t0.map_or(0, |t| t.elapsed().as_nanos() as u64);
            tuner.record(par, probe, ns);
        }
    } else {
        shared.run(&mut lanes);
    }
}
