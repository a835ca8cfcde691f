//! The seeded generator of random contact studies: planar 2R and 3R arms (random link lengths,
//! masses, gains) sliding along a wall on an arc about the base, with a random controller period,
//! wall stiffness (a single value or a range), friction, compensator time constant and modelling
//! options (the Kv Δθ̇ term, the sensor low-pass, a one-sample computation delay).
//!
//! Study i is drawn from a SplitMix64 stream keyed by (seed, i) only, so the corpus is the same
//! whatever the thread count or the number of studies asked for. Every value is drawn, none is
//! chosen per study after seeing a result: the corpus is not tuned to the certificate.

use crate::analysis::scan::{SplitMixStream, splitmix64};
use serde_json::{Value, json};
use std::f64::consts::PI;

/// RK4 step of every generated study (s); controller periods are multiples of it.
pub const INTEGRATION_STEP_S: f64 = 1e-4;
/// Controller period range (s), log-uniform.
pub const PERIOD_RANGE_S: [f64; 2] = [5e-4, 1e-2];
/// Wall stiffness range (N/m), log-uniform.
pub const STIFFNESS_RANGE_N_PER_M: [f64; 2] = [5e3, 2e5];
/// Friction coefficient range, uniform.
pub const FRICTION_RANGE: [f64; 2] = [0.0, 0.5];
/// Every joint's travel (rad): one turn either way, as on a direct-drive arm without cable
/// stops, so that the IK's continuous solution along the arc (which may pass θ = ±π on the base
/// joint of a folded 3R arm) is never cut by a limit the corpus did not mean to test.
pub const JOINT_LIMIT_RAD: f64 = 2.0 * PI;

/// One generated study: its three files' contents and a one-line description.
#[derive(Debug, Clone, PartialEq)]
pub struct GeneratedStudy {
    /// `study-NNN`.
    pub name: String,
    /// robot.json.
    pub robot: Value,
    /// gains.json.
    pub gains: Value,
    /// study.json (names robot.json and gains.json beside it).
    pub study: Value,
    /// What was drawn, for tables: arm, T, k_e, μ, options.
    pub summary: StudySummary,
}

/// The drawn parameters a corpus table shows.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StudySummary {
    /// "2R" or "3R".
    pub arm: &'static str,
    /// Controller period (s).
    pub controller_period_s: f64,
    /// Wall stiffness range (N/m); equal ends: a single value.
    pub stiffness_range_n_per_m: [f64; 2],
    /// Friction coefficient.
    pub friction_coefficient: f64,
    /// Compensator time constant (s).
    pub tau_h_s: f64,
    /// The Kv Δθ̇ term is in the controller.
    pub kv_dtheta_dot: bool,
    /// Sensor low-pass cut-off (Hz), if any.
    pub sensor_lowpass_hz: Option<f64>,
    /// One-sample computation delay.
    pub delay: bool,
}

/// Study `index`'s stream of the corpus `seed`.
fn stream(seed: u64, index: u64) -> SplitMixStream {
    SplitMixStream::new(splitmix64(seed ^ splitmix64(index ^ 0x636f_7270_7573_0001)))
}

/// Rounds to 4 significant digits so that the files read as chosen numbers.
fn sig4(x: f64) -> f64 {
    if x == 0.0 {
        return 0.0;
    }
    let e = 10f64.powi(3 - x.abs().log10().floor() as i32);
    (x * e).round() / e
}

/// Study `index` of the corpus `seed`.
pub fn generate(seed: u64, index: u64) -> GeneratedStudy {
    let mut s = stream(seed, index);
    let three = s.chance(0.35);
    let lengths: Vec<f64> = if three {
        (0..3).map(|_| sig4(s.uniform(0.15, 0.35))).collect()
    } else {
        (0..2).map(|_| sig4(s.uniform(0.25, 0.5))).collect()
    };
    let n = lengths.len();
    let masses: Vec<f64> = (0..n).map(|_| sig4(s.uniform(0.5, 4.0))).collect();
    let armatures: Vec<f64> = (0..n).map(|_| sig4(s.uniform(0.0, 0.03))).collect();
    let kp: Vec<f64> = (0..n).map(|_| sig4(s.log_uniform([40.0, 600.0]))).collect();
    let kv: Vec<f64> = kp.iter().map(|k| sig4(k * s.uniform(0.05, 0.15))).collect();
    let period_steps = (s.log_uniform(PERIOD_RANGE_S) / INTEGRATION_STEP_S).round().max(5.0);
    let period_s = period_steps * INTEGRATION_STEP_S;
    let k_lo = sig4(s.log_uniform(STIFFNESS_RANGE_N_PER_M));
    let k_hi = if s.chance(0.3) {
        sig4((k_lo * s.uniform(1.5, 4.0)).min(STIFFNESS_RANGE_N_PER_M[1]))
    } else {
        k_lo
    };
    let mu = sig4(s.uniform(FRICTION_RANGE[0], FRICTION_RANGE[1]));
    let tau_h = sig4(s.uniform(0.02, 0.08));
    let kv_dtheta_dot = s.chance(0.5);
    let sensor = s.chance(0.6).then(|| sig4(s.uniform(30.0, 150.0)));
    let delay = s.chance(0.25);

    // The arc about the base: radius inside the reach, the wall cutting it at a penetration
    // depth p, commanded contact lasting `contact_s` after a 0.1 s approach.
    let reach: f64 = lengths.iter().sum();
    let inner = if three { 0.0 } else { (lengths[0] - lengths[1]).abs() };
    let radius = sig4(inner + (reach - inner) * s.uniform(0.45, 0.8));
    let depth = sig4(s.uniform(0.005, 0.03).min(0.15 * radius));
    let wall_x = radius - depth;
    let half_contact = (wall_x / radius).acos();
    let contact_s = s.uniform(1.5, 2.5);
    let speed = sig4((2.0 * radius * half_contact / contact_s).min(0.5));
    let approach = 0.1 * speed / radius;
    let start_deg = sig4(-(half_contact + approach).to_degrees());
    let end_deg = sig4((half_contact + 0.5 * approach).to_degrees());
    let elbow_positive = s.chance(0.5);

    let names: Vec<String> = (1..=n).map(|i| format!("joint{i}")).collect();
    let robot = robot_json(&names, &lengths, &masses, &armatures);
    let gains = json!({
        "comment": "Drawn by the corpus generator.",
        "kp": by_joint(&names, &kp),
        "kv": by_joint(&names, &kv),
    });
    let mut trajectory = json!({
        "kind": "arc",
        "center_m": [0.0, 0.0],
        "radius_m": radius,
        "start_angle_deg": start_deg,
        "end_angle_deg": end_deg,
        "speed_m_per_s": speed,
    });
    if three {
        trajectory["ik_seed_rad"] = ik_seed(&lengths, radius, start_deg.to_radians(), elbow_positive, &names);
    } else {
        trajectory["elbow"] = json!(if elbow_positive { "positive" } else { "negative" });
    }
    let mut environment = json!({
        "wall": { "point_world_m": [wall_x, 0.0, 0.0], "normal_world": [-1.0, 0.0, 0.0] },
        "stiffness_n_per_m": k_lo,
        "friction_coefficient": mu,
    });
    if k_hi > k_lo {
        environment["stiffness_range_n_per_m"] = json!([k_lo, k_hi]);
    }
    let mut simulation = json!({
        "controller_period_s": period_s,
        "integration_step_s": INTEGRATION_STEP_S,
        "gravity_world_m_per_s2": [0.0, 0.0, 0.0],
        "include_kv_dtheta_dot": kv_dtheta_dot,
        "sensor_lowpass_hz": sensor,
    });
    if delay {
        simulation["torque_delay_s"] = json!(period_s);
    }
    let name = format!("study-{index:03}");
    let study = json!({
        "schema": "gaincert.study.v1",
        "name": name,
        "comment": format!("Corpus study {index} of seed {seed}: every value drawn by the corpus generator."),
        "robot": { "file": "robot.json" },
        "gains": "gains.json",
        "task_space": { "kind": "planar_xy" },
        "trajectory": trajectory,
        "compensator": {
            "proposed_h0_m_per_n": 0.0,
            "tau_h_s": tau_h,
            "directions": [[1.0, 0.0]]
        },
        "environment": environment,
        "simulation": simulation,
    });
    GeneratedStudy {
        name,
        robot,
        gains,
        study,
        summary: StudySummary {
            arm: if three { "3R" } else { "2R" },
            controller_period_s: period_s,
            stiffness_range_n_per_m: [k_lo, k_hi],
            friction_coefficient: mu,
            tau_h_s: tau_h,
            kv_dtheta_dot,
            sensor_lowpass_hz: sensor,
            delay,
        },
    }
}

/// A planar chain about z: slender links (izz = m l²/12 about the centre of mass).
fn robot_json(names: &[String], lengths: &[f64], masses: &[f64], armatures: &[f64]) -> Value {
    let joints: Vec<Value> = (0..names.len())
        .map(|i| {
            let origin_x = if i == 0 { 0.0 } else { lengths[i - 1] };
            let (l, m) = (lengths[i], masses[i]);
            let izz = sig4(m * l * l / 12.0);
            json!({
                "name": names[i],
                "type": "revolute",
                "origin": { "xyz_m": [origin_x, 0.0, 0.0], "rpy_rad": [0.0, 0.0, 0.0] },
                "axis": [0.0, 0.0, 1.0],
                "limits": { "lower_rad": -JOINT_LIMIT_RAD, "upper_rad": JOINT_LIMIT_RAD },
                "armature_kg_m2": armatures[i],
                "link": {
                    "name": format!("link{}", i + 1),
                    "mass_kg": m,
                    "com_m": [sig4(0.5 * l), 0.0, 0.0],
                    "inertia_kg_m2": { "ixx": 0.0, "iyy": izz, "izz": izz }
                }
            })
        })
        .collect();
    json!({
        "schema": "gaincert.robot.v1",
        "name": "corpus_planar_arm",
        "comment": "Drawn by the corpus generator.",
        "base_link": "base",
        "joints": joints,
        "tip": { "offset_m": [lengths[lengths.len() - 1], 0.0, 0.0] }
    })
}

/// A 3R configuration with its tip at the arc's start: the elbow bent by ±0.6 rad folded into a
/// 2R problem with the equivalent second link, solved in closed form.
fn ik_seed(lengths: &[f64], radius: f64, start_rad: f64, elbow_positive: bool, names: &[String]) -> Value {
    let q3: f64 = if elbow_positive { 0.6 } else { -0.6 };
    let (l1, l2, l3) = (lengths[0], lengths[1], lengths[2]);
    let (ex, ey) = (l2 + l3 * q3.cos(), l3 * q3.sin());
    let le = ex.hypot(ey);
    let offset = ey.atan2(ex);
    let c = ((radius * radius - l1 * l1 - le * le) / (2.0 * l1 * le)).clamp(-1.0, 1.0);
    let q2e = if elbow_positive { c.acos() } else { -c.acos() };
    let q1 = start_rad - (le * q2e.sin()).atan2(l1 + le * q2e.cos());
    let wrap = |a: f64| sig4((a + PI).rem_euclid(2.0 * PI) - PI);
    by_joint(names, &[wrap(q1), wrap(q2e - offset), q3])
}

/// `{ name: value }` in joint order.
fn by_joint(names: &[String], values: &[f64]) -> Value {
    names
        .iter()
        .zip(values)
        .map(|(k, v)| (k.clone(), json!(v)))
        .collect::<serde_json::Map<_, _>>()
        .into()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::Study;

    /// The same (seed, index) gives the same files; the next index gives another study; every
    /// drawn value lies in its documented range; the files load as a study; the 3R seed
    /// configuration puts the tip on the arc's start (forward kinematics, not the generator's
    /// closed form).
    #[test]
    fn studies_are_reproducible_in_range_and_load() {
        let dir = tempfile::tempdir().unwrap();
        let mut seen_3r = false;
        for i in 0..12 {
            let g = generate(7, i);
            assert_eq!(g, generate(7, i));
            assert_ne!(g.study, generate(7, i + 1).study);
            let s = &g.summary;
            let [lo, hi] = s.stiffness_range_n_per_m;
            assert!(
                STIFFNESS_RANGE_N_PER_M[0] <= lo && lo <= hi && hi <= STIFFNESS_RANGE_N_PER_M[1],
                "{s:?}"
            );
            assert!((FRICTION_RANGE[0]..=FRICTION_RANGE[1]).contains(&s.friction_coefficient));
            let steps = s.controller_period_s / INTEGRATION_STEP_S;
            assert!((steps - steps.round()).abs() < 1e-9 && steps >= 5.0, "{s:?}");
            assert!(s.controller_period_s <= PERIOD_RANGE_S[1] * 1.01);
            let folder = dir.path().join(&g.name);
            std::fs::create_dir_all(&folder).unwrap();
            for (f, v) in [
                ("robot.json", &g.robot),
                ("gains.json", &g.gains),
                ("study.json", &g.study),
            ] {
                std::fs::write(folder.join(f), serde_json::to_string(v).unwrap()).unwrap();
            }
            let study = Study::load(&folder.join("study.json")).unwrap_or_else(|e| panic!("{}: {e}", g.name));
            assert_eq!(study.wall_ranges.stiffness_n_per_m.is_some(), hi > lo);
            if s.arm == "3R" {
                seen_3r = true;
                let t = &g.study["trajectory"];
                let seed = &t["ik_seed_rad"];
                let q: Vec<f64> = (1..=3).map(|j| seed[format!("joint{j}")].as_f64().unwrap()).collect();
                let tip = crate::kinematics::tip_position(&study.chain, &q);
                let (r, a) = (
                    t["radius_m"].as_f64().unwrap(),
                    t["start_angle_deg"].as_f64().unwrap().to_radians(),
                );
                assert!(
                    (tip.x - r * a.cos()).hypot(tip.y - r * a.sin()) < 2e-3 * r,
                    "{}: tip {tip:?}",
                    g.name
                );
            }
        }
        assert!(seen_3r, "12 draws include a 3R arm");
    }
}
