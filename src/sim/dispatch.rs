//! Specialisation of the simulator's kernels per chain size at compile time ([`dispatch_n!`]);
//! the choice of instruction set at run time is [`super::lanes::with_avx2_fma`].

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
