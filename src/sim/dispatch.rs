//! Specialisation of the simulator's kernels: per chain size at compile time
//! ([`dispatch_n!`]) and per instruction set at run time ([`with_avx2_fma!`]).
//!
//! The run-time choice goes through `pulp`'s x86-64-v3 token (AVX2, FMA and the rest of that
//! level), so this crate has no `unsafe` for it: `pulp` checks the CPU once and calls the body
//! in a function compiled with those features enabled.
//!
//! **Why a second instruction set, and why it does not change results.** The baseline x86-64
//! target has no fused multiply-add instruction, so there every `f64::mul_add` of the dynamics
//! is a call to libm's `fma`; compiled for AVX2/FMA it is one instruction, and the three-operand
//! vector instructions remove most register copies of the 3-vector algebra. `mul_add` is
//! correctly rounded by definition and LLVM neither contracts nor reassociates other floating
//! point, so both copies perform the same IEEE operations and give bit-identical results
//! (tested over a whole UMN run in `monodromy::tests`).

// The arms of `dispatch_n!` list the sizes 0..MAX_JOINTS literally; keep them in step.
const _: () = assert!(crate::model::MAX_JOINTS == 16, "dispatch_n! lists the sizes 0..=15");

/// Calls `$body` with `$N` bound to the chain's dof as a constant (0..=MAX_JOINTS), so that the
/// hot recursions are compiled per size: loops unroll and bounds checks vanish. Sizes are
/// 0..=MAX_JOINTS by construction (a [`crate::model::Chain`] has 1..=MAX_JOINTS joints, a task
/// ≤ 6 rows); the last arm serves MAX_JOINTS.
macro_rules! dispatch_n {
    ($n:expr, $N:ident => $body:expr) => {
        dispatch_n!(@sizes $n, $N => $body; 0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15)
    };
    (@sizes $n:expr, $N:ident => $body:expr; $($k:literal)*) => {
        match $n {
            $($k => {
                const $N: usize = $k;
                $body
            })*
            _ => {
                const $N: usize = crate::model::MAX_JOINTS;
                $body
            }
        }
    };
}

/// Evaluates `$body` compiled with AVX2 and FMA enabled when the CPU has them, and as compiled
/// for the baseline target otherwise (see the module doc: the same bits either way).
///
/// `$body` is expanded twice, once per instruction set, so each copy is inlined into its own
/// caller; it should be a call of an `#[inline(always)]` function, whose code then takes the
/// caller's instruction set.
macro_rules! with_avx2_fma {
    ($body:expr) => {
        match $crate::sim::dispatch::Avx2Fma::try_new() {
            Some(simd) => simd.vectorize(
                #[inline(always)]
                || $body,
            ),
            None => $body,
        }
    };
}

/// The run-time token of the AVX2/FMA instruction set (x86-64-v3).
#[cfg(target_arch = "x86_64")]
pub(crate) type Avx2Fma = pulp::x86::V3;

/// The run-time token of the AVX2/FMA instruction set: never available off x86-64.
#[cfg(not(target_arch = "x86_64"))]
#[derive(Debug, Clone, Copy)]
pub(crate) struct Avx2Fma;

#[cfg(not(target_arch = "x86_64"))]
impl Avx2Fma {
    /// Never available.
    pub(crate) fn try_new() -> Option<Self> {
        None
    }

    /// Calls `f`.
    pub(crate) fn vectorize<R>(self, f: impl FnOnce() -> R) -> R {
        f()
    }
}
