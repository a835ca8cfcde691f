//! Every default of gaincert in one place, with its unit. The settings types of the layers
//! above (the certificate's refinement settings, the simulation's options and verdict
//! thresholds, the audit configuration) and the study file's optional fields take their
//! defaults from here, and their documentation links here instead of repeating the numbers.
//! This module sits at the bottom of the crate and depends on nothing.
//!
//! The simulation's modelling defaults are the paper as written (Kazerouni & Kim, Part II): a
//! pure-spring wall, regularised Coulomb friction, a 70 Hz force-sensor low-pass, the Kv Δθ̇ term
//! and the J̇ part included, J⁺ at the measured θ, no computation delay, all of Kv sampled, no
//! model mismatch.

/// Relative tolerance of a trajectory certificate's refinement: sampling stops when the
/// guaranteed bound is within this fraction of the best sample.
pub const CERTIFY_TOLERANCE: f64 = 1e-3;
/// Sample budget of a trajectory certificate.
pub const CERTIFY_MAX_SAMPLES: usize = 1 << 20;
/// Uniform samples a trajectory certificate starts from.
pub const CERTIFY_INITIAL_SAMPLES: usize = 256;
/// A path whose guaranteed ℓ∞ joint-space distance to a kinematic singularity is below this is
/// flagged near-singular (rad).
pub const SINGULAR_DISTANCE_RAD: f64 = 0.01;

/// Relative tolerance of an audit's certificates (coarser than `certify`'s: audits run many
/// trajectories).
pub const AUDIT_TOLERANCE: f64 = 0.01;
/// Uniform samples each audited trajectory starts from (besides its knots). Coarse: the
/// second-order segment bound closes most segments of a generated trajectory at this spacing,
/// and refinement adds samples only where a gap stays open.
pub const AUDIT_INITIAL_SAMPLES: usize = 64;
/// Sample budget of each audited trajectory.
pub const AUDIT_MAX_SAMPLES: usize = 16_384;

/// IK knot spacing along Cartesian trajectory primitives (m).
pub const KNOT_SPACING_M: f64 = 1e-3;

/// The paper's force-sensor low-pass cut-off (Hz).
pub const PAPER_SENSOR_LOWPASS_HZ: f64 = 70.0;
/// The paper's friction regularisation velocity scale v_s (m/s).
pub const PAPER_FRICTION_VELOCITY_SCALE_M_PER_S: f64 = 1e-3;

/// Margin before the end of commanded contact excluded from the verdict's steady window (s).
pub const VERDICT_END_MARGIN_S: f64 = 0.1;
/// The steady window keeps the samples where the commanded penetration is at least this fraction
/// of its maximum over the contact interval.
pub const VERDICT_STEADY_PENETRATION_FRACTION: f64 = 0.5;
/// Width of the sliding local detrending window of the force oscillation (s).
pub const VERDICT_DETREND_WINDOW_S: f64 = 0.1;
/// Peak-to-peak force below this fraction of the mean steady force is noise.
pub const VERDICT_OSCILLATION_FLOOR_FRACTION: f64 = 0.02;
/// Growth ratio (last/first third peak-to-peak) at or above which an oscillation is unstable.
pub const VERDICT_GROWTH_RATIO_THRESHOLD: f64 = 1.0;
/// Largest number of contact losses in the steady window still judged stable.
pub const VERDICT_MAX_CONTACT_LOSSES: u32 = 0;
/// Joint tracking error beyond which a run has diverged (rad, or m for a prismatic joint).
pub const VERDICT_DIVERGENCE_JOINT_ERROR_RAD: f64 = 1.0;
/// Wall penetration beyond which a run has diverged (m).
pub const VERDICT_DIVERGENCE_PENETRATION_M: f64 = 0.1;
/// Shortest default impact transient left out of the verdict (s); the default is the larger of
/// this and [`VERDICT_IMPACT_TRANSIENT_TAU_H`] compensator time constants.
pub const VERDICT_MIN_IMPACT_TRANSIENT_S: f64 = 0.1;
/// The default impact transient in compensator time constants τ_h.
pub const VERDICT_IMPACT_TRANSIENT_TAU_H: f64 = 4.0;
/// A sliding start pushes the tip into the wall by this fraction of its steady compression
/// f_n / k_e: exactly on the steady state an unstable mode would grow from rounding and stay
/// under the verdict's oscillation floor for the whole run. 10 % is five times that floor
/// ([`VERDICT_OSCILLATION_FLOOR_FRACTION`] of the mean force), so a growing mode is seen from
/// the first third of the window, and a tenth of what lifts the tip off.
pub const SLIDING_START_PUSH_FRACTION: f64 = 0.1;

/// Path points of the sampled-data certificate's coarsest grid (over every commanded-contact
/// interval; the midpoint check uses twice as many).
pub const SAMPLED_PATH_POINTS: usize = 9;
/// First upper guess (m/N) of the frozen-time predicted boundary (doubled until ρ_max ≥ 1).
pub const SAMPLED_INITIAL_UPPER_M_PER_N: f64 = 1e-4;
/// Stiffness nodes (geometric, both ends) of the sampled-data certificate over a stiffness range.
pub const SAMPLED_STIFFNESS_NODES: usize = 3;
/// Largest input file (bytes) read as a specification or trajectory: 64 MiB, a million-row joint
/// CSV; reading is capped so that a link to `/dev/zero` is refused instead of filling memory.
pub const MAX_INPUT_FILE_BYTES: u64 = 64 << 20;
/// Default largest audit file (bytes) that `merge` and `audit --resume` read (`--max-input-mb`
/// raises it): 64 MiB, about 350 000 rows, whose parsed rows stay under [`MAX_AUDIT_ROWS`]' memory.
pub const MAX_AUDIT_FILE_BYTES: u64 = 64 << 20;
/// Most rows one audit run, resume or merge holds: every row is kept (with its written line)
/// until the summary and the sorted write, about 1.6 KB each as measured on the Panda, so that an
/// audit stays under 1 GB. Larger audits run in shards (`--shard K/N`), each under the limit.
pub const MAX_AUDIT_ROWS: u64 = 500_000;
/// Largest `--generate` count: the input list holds an id per trajectory (about 100 bytes).
pub const MAX_GENERATED_TRAJECTORIES: u64 = 1_000_000;
/// Default largest closed-loop run, in RK4 steps (`simulation.max_rk4_steps`): 40 s at the UMN
/// arm's 2 µs per step (its run takes 14 000), longer on more joints.
pub const MAX_RK4_STEPS: u64 = 20_000_000;
/// Default largest closed-loop run, in controller periods (`simulation.max_controller_periods`):
/// the time series keeps one record per period, about 200 MB at this count.
pub const MAX_CONTROLLER_PERIODS: u64 = 1_000_000;
/// Most H0 values a study or `--h0` compares, the proposed one included: each is a closed-loop
/// run, a table row and a line in the report's figures, which stay readable at this count.
pub const MAX_H0_VALUES: usize = 16;
/// Default most configurations `scan` evaluates (`--max-rows`): about 1.6 GB of CSV rows on a
/// 2-joint arm, and tens of seconds.
pub const MAX_SCAN_ROWS: u64 = 10_000_000;
/// Deepest element nesting read from a URDF (a real one nests 3 or 4 levels).
pub const MAX_XML_DEPTH: usize = 64;
/// Largest |t| (s) a trajectory's times may have: about 11.6 days, far beyond any commanded
/// motion, and small enough that durations, velocities and the certificate's bounds stay finite.
pub const MAX_TRAJECTORY_TIME_S: f64 = 1e6;
/// Shortest step (s) between a trajectory's consecutive times: a nanosecond, far below any
/// controller or sensor period.
pub const MIN_TRAJECTORY_STEP_S: f64 = 1e-9;
/// Wall stiffnesses of the report's ρ_max(k_e) panel (geometric, both ends).
pub const REPORT_STIFFNESS_NODES: usize = 17;
/// The panel spans the certificate's k_e range widened by this factor each way.
pub const REPORT_STIFFNESS_SPAN: f64 = 4.0;
/// Friction nodes of the sampled-data certificate's coarsest grid over a friction range (even,
/// both ends; the refinements add the midpoints).
pub const SAMPLED_FRICTION_NODES: usize = 2;
/// Bound κ on the condition number of each Lyapunov matrix (I ⪯ P_j ⪯ κ I).
pub const SAMPLED_MAX_CONDITION: f64 = 1e6;
/// The sampled-data program's decrease margin t is maximised up to this (in units of the
/// normalisation P_j ⪰ I, i.e. a margin as large as the smallest eigenvalue P_j may have): any
/// positive margin that the independent check verifies certifies, and an uncapped maximisation
/// spends most of its interior-point iterations pushing P_j towards the condition bound.
pub const SAMPLED_MARGIN_CAP: f64 = 1.0;
/// The dwell product γ^{2 N_min} μ of the sampled-data certificate (< 1: V shrinks over a cell).
pub const SAMPLED_DWELL_PRODUCT: f64 = 0.99;
/// Grid refinements after a failed midpoint check.
pub const SAMPLED_MAX_REFINEMENTS: usize = 1;
/// Relative tolerance of the bisection for the largest sampled-certified H0.
pub const SAMPLED_RELATIVE_TOLERANCE: f64 = 0.01;
/// clarabel's tolerance for the Lyapunov program (its default; the solution is re-verified).
pub const SAMPLED_SOLVER_TOLERANCE: f64 = 1e-8;
/// clarabel's iteration limit for the Lyapunov program.
pub const SAMPLED_SOLVER_MAX_ITER: u32 = 200;
/// Instants of the free-motion check of a trajectory without commanded contact (both ends
/// included).
pub const SAMPLED_FREE_MOTION_POINTS: usize = 5;

/// Default interval of a run's full-resolution time series (s): resolves the contact
/// transient (a stiff wall's impact lasts a few ms) at a size a figure can draw.
pub const RECORD_INTERVAL_S: f64 = 1e-3;

/// Most records of one run's full-resolution time series (about 30 MB on the 7-joint Panda);
/// the default interval is coarsened to stay within it, an explicit one is refused.
pub const MAX_RECORDED_ROWS: u64 = 100_000;
/// Most values on one axis of `gaincert sweep` (`A:B:N` with N at most this).
pub const SWEEP_MAX_AXIS_VALUES: usize = 200;
/// Most cells of one `gaincert sweep` (each a closed-loop run and a monodromy matrix: about
/// 10 ms of one core on the UMN arm, so 10 000 cells take under a minute on two cores).
pub const SWEEP_MAX_CELLS: usize = 10_000;
/// `gaincert sweep` computes the sampled-data certificate's H0 boundary once per value of the
/// non-H0 axis when that axis has at most this many values (each costs seconds: about 4.5 s on
/// UMN), and otherwise only at the study's own point.
pub const SWEEP_MAX_SAMPLED_VALUES: usize = 5;
