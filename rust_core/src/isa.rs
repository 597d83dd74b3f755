//! Which SIMD build of the vectorised code this CPU runs: the batch kernel's vectorised pass
//! and the fuzzy engines' lanes (`fuzzy::fast::Block`) pick theirs from one detection.

/// The builds of the vectorised pass. They round every lane as scalar code does (IEEE
/// operations, no contraction into FMA), so they give the same bits on every x86-64 CPU
/// (tested); the bench prints which one ran beside its figures.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KernelIsa {
    /// The target's baseline: SSE2 on x86-64, 2 lanes of f64.
    Baseline,
    /// AVX2, 4 lanes.
    Avx2,
    /// AVX-512 (F, DQ, VL and BW), 8 lanes.
    Avx512,
}

impl KernelIsa {
    /// Every build, from the baseline up.
    pub const ALL: [KernelIsa; 3] = [KernelIsa::Baseline, KernelIsa::Avx2, KernelIsa::Avx512];

    /// `"baseline"`, `"avx2"` or `"avx512"`.
    pub fn name(self) -> &'static str {
        match self {
            KernelIsa::Baseline => "baseline",
            KernelIsa::Avx2 => "avx2",
            KernelIsa::Avx512 => "avx512",
        }
    }

    /// Whether this CPU runs this build (std caches the detection).
    pub fn supported(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            match self {
                KernelIsa::Baseline => true,
                KernelIsa::Avx2 => has!("avx2"),
                KernelIsa::Avx512 => {
                    has!("avx2")
                        && has!("avx512f")
                        && has!("avx512dq")
                        && has!("avx512vl")
                        && has!("avx512bw")
                }
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            self == KernelIsa::Baseline
        }
    }

    /// The widest build this CPU runs: what a `Batch` steps with unless told otherwise.
    pub fn detect() -> KernelIsa {
        *KernelIsa::ALL
            .iter()
            .rev()
            .find(|k| k.supported())
            .unwrap_or(&KernelIsa::Baseline)
    }
}

/// The name of the build this CPU runs by default ([`KernelIsa::detect`]).
pub fn kernel_isa() -> &'static str {
    KernelIsa::detect().name()
}
