//! `timeseries.csv` of a simulated run.

use super::TimeSeries;
use crate::output::CsvTable;

impl TimeSeries {
    /// A run's time series as a table: t, θ and θ̇ by joint name, the world tip position, the
    /// contact forces (with the largest normal force until the next row, at integration-step
    /// resolution), the compensator output Δx and the joint torques, one row per record.
    pub fn csv_table(&self, joint_names: &[&str]) -> CsvTable {
        let (n, m) = (self.dof, self.task_dim);
        let mut t = CsvTable::with_capacity(self.len() * (20 + 25 * (3 * n + m)));
        t.cell("t_s");
        for j in joint_names {
            t.cell(&format!("q_{j}_rad"));
        }
        for j in joint_names {
            t.cell(&format!("qd_{j}_rad_per_s"));
        }
        t.cells([
            "world_tip_x_m",
            "world_tip_y_m",
            "world_tip_z_m",
            "normal_force_n",
            "tangential_force_n",
            "normal_force_max_n",
        ]);
        for i in 0..m {
            t.cell(&format!("delta_x{i}_m"));
        }
        for j in joint_names {
            t.cell(&format!("tau_{j}_nm"));
        }
        t.end_row();
        for k in 0..self.len() {
            t.number(self.t_s[k]);
            t.numbers(&self.q[k * n..(k + 1) * n]);
            t.numbers(&self.qd[k * n..(k + 1) * n]);
            t.numbers(&self.tip_world_m[k * 3..k * 3 + 3]);
            t.number(self.normal_force_n[k])
                .number(self.tangential_force_n[k])
                .number(self.normal_force_max_n[k]);
            t.numbers(&self.delta_x_task_m[k * m..(k + 1) * m]);
            t.numbers(&self.tau[k * n..(k + 1) * n]);
            t.end_row();
        }
        t
    }
}
