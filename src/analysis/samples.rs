//! `samples.csv` of `gaincert certify`: the metrics at every sample of a path certificate.

use super::certify::PathCertificate;
use crate::model::Chain;
use crate::output::CsvTable;
use crate::trajectory::JointTrajectory;

/// The samples of `pc`, a certificate of `trajectory` for `chain`: t, the commanded joint values
/// θ(t) by joint name, the world tip position and the metrics of eqs. (14)–(19).
pub fn samples_table(chain: &Chain, trajectory: &JointTrajectory, pc: &PathCertificate) -> CsvTable {
    let mut t = CsvTable::with_capacity(pc.samples.len() * 200);
    t.cell("t_s").cells(chain.joints.iter().map(|j| j.name.as_str()));
    t.cells([
        "x_m",
        "y_m",
        "z_m",
        "sigma_min_s",
        "sigma_max_s",
        "sigma_min_j",
        "manipulability",
        "structured_gain_n_per_m",
    ]);
    t.end_row();
    let mut q = vec![0.0; chain.dof()];
    for s in &pc.samples {
        trajectory.position(s.t_s, &mut q);
        let m = &s.m;
        t.number(s.t_s).numbers(&q).numbers(&m.world_tip_m);
        t.numbers(&[
            m.sigma_min_s,
            m.sigma_max_s,
            m.sigma_min_j,
            m.manipulability,
            m.structured_gain_n_per_m,
        ]);
        t.end_row();
    }
    t
}
