//! Branch and bound over small joint boxes of the 7-joint Panda and the 6-joint UR5: the gap
//! reached, the boxes and the wall time for a box budget.
//!
//! `cargo run --release --example box_bound -- [MAX_BOXES]` (default 2 000 000). Cases: the
//! Panda (translation task, gains of specs/panda/gains.json) on ±0.1 rad around the study's
//! IK seed, tolerance 1 %; the UR5 (translation task, Kp = 300 N·m/rad) on ±0.2 rad around
//! (0, −1.2, 1.5, −1.9, −1.57, 0), tolerance 2 %.

use gaincert::analysis::metrics::SensitivityProblem;
use gaincert::analysis::scan::{JointBox, branch_and_bound};
use gaincert::kinematics::TaskSpace;
use gaincert::model::{Chain, urdf};
use std::path::Path;
use std::time::Instant;

fn load(path: &str, base: &str, tip: &str) -> Chain {
    let p = Path::new(path);
    let text = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{path}: {e}"));
    urdf::load(p, &text, base, tip, [0.0; 3]).unwrap_or_else(|e| panic!("{e}"))
}

fn run(name: &str, chain: &Chain, kp: &[f64], centre: &[f64], half_rad: f64, tolerance: f64, max_boxes: usize) {
    let prob = SensitivityProblem {
        task: TaskSpace::Translation,
        compliance: kp.iter().map(|k| 1.0 / k).collect(),
        directions: Vec::new(),
    };
    let bx = JointBox {
        lower: centre.iter().map(|c| c - half_rad).collect(),
        upper: centre.iter().map(|c| c + half_rad).collect(),
    };
    let start = Instant::now();
    let r = branch_and_bound(chain, &prob, &bx, tolerance, max_boxes);
    let gap = (r.best_sample - r.lower_bound) / r.best_sample;
    println!(
        "{name}: ±{half_rad} rad, tolerance {:.0} %: bound {:.6e}, best sample {:.6e}, gap {:.3} %, {} boxes, converged {}, {:.1} s",
        100.0 * tolerance,
        r.lower_bound,
        r.best_sample,
        100.0 * gap,
        r.boxes,
        r.converged,
        start.elapsed().as_secs_f64()
    );
}

fn main() {
    let max_boxes: usize = std::env::args()
        .nth(1)
        .map(|a| a.parse().expect("MAX_BOXES is a whole number"))
        .unwrap_or(2_000_000);
    let panda = load("specs/panda/panda.urdf", "panda_link0", "panda_hand_tcp");
    let kp_panda = [600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0];
    let seed = [-0.25, 0.35, 0.0, -2.0, 0.0, 2.35, 0.8];
    run("panda", &panda, &kp_panda, &seed, 0.1, 0.01, max_boxes);
    let ur5 = load("specs/ur5/ur5_robot.urdf", "base_link", "ee_link");
    let centre = [0.0, -1.2, 1.5, -1.9, -1.57, 0.0];
    run("ur5", &ur5, &[300.0; 6], &centre, 0.2, 0.02, max_boxes);
}
