//! Closed-loop simulation speed: one UMN run (1.408 s simulated, 207 controller periods of 68
//! RK4 steps = 14 076 steps, general n-link dynamics) single-threaded, and a 100-point H0 × k_e
//! sweep on the rayon pool (RAYON_NUM_THREADS to choose the cores); and the sampled-data
//! section of the UMN study (`certify`'s: ρ along the path for the four H0 values, the
//! predicted boundary, the Lyapunov certificates and the bisection to the largest certified H0,
//! the region checks).

use criterion::{Criterion, criterion_group, criterion_main};
use gaincert::kinematics::TaskSpace;
use gaincert::model::Compensator;
use gaincert::model::{gains, robot_json};
use gaincert::sim::{Environment, SimOptions, SimSetup, simulate, sweep};
use gaincert::trajectory::CommandedPath;
use nalgebra::Vector3;
use std::f64::consts::PI;
use std::hint::black_box;
use std::path::Path;

/// The UMN arc (closed-form planar 2R inverse kinematics, elbow q2 < 0).
struct Arc;

const L1: f64 = 0.388;
const L2: f64 = 0.398;
const R: f64 = 0.565;
const V: f64 = 0.42;

impl CommandedPath for Arc {
    fn dof(&self) -> usize {
        2
    }
    fn t_start_s(&self) -> f64 {
        0.0
    }
    fn t_end_s(&self) -> f64 {
        (PI / 3.0) * R / V
    }
    fn eval(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        let s = t.clamp(0.0, self.t_end_s());
        let phi = -PI / 6.0 + V / R * s;
        let q2 = -((R * R - L1 * L1 - L2 * L2) / (2.0 * L1 * L2)).acos();
        q[0] = phi - (L2 * q2.sin()).atan2(L1 + L2 * q2.cos());
        q[1] = q2;
        qd[0] = if (0.0..self.t_end_s()).contains(&t) { V / R } else { 0.0 };
        qd[1] = 0.0;
        qdd[0] = 0.0;
        qdd[1] = 0.0;
    }
}

fn bench(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let rp = root.join("specs/umn/robot.json");
    let chain = robot_json::load(&rp, &std::fs::read_to_string(&rp).unwrap()).unwrap();
    let gp = root.join("specs/umn/gains.json");
    let gains = gains::load_json(&gp, &std::fs::read_to_string(&gp).unwrap(), &chain).unwrap();
    let env = Environment {
        point_world_m: Vector3::new(0.53, 0.0, 0.0),
        normal_world: Vector3::new(-1.0, 0.0, 0.0),
        stiffness_n_per_m: 80_000.0,
        damping_n_s_per_m: 0.0,
        friction_coefficient: 0.4,
        friction_velocity_scale_m_per_s: 1e-3,
        contact_radius_m: 0.0,
        surface_velocity_world_m_per_s: Vector3::zeros(),
    };
    let comp = Compensator::new(0.05, &[vec![1.0, 0.0]], 2).unwrap();
    let setup = SimSetup::new(
        &chain,
        &gains,
        TaskSpace::PlanarXy,
        &Arc,
        env,
        comp,
        SimOptions::paper(0.0068, 0.0001, [0.0; 3]),
    )
    .unwrap();
    let mut g = c.benchmark_group("sim");
    g.sample_size(30);
    g.bench_function("umn_run_h0_0.0003", |b| {
        b.iter(|| black_box(simulate(&setup, black_box(0.0003))))
    });
    let h0s: Vec<f64> = (0..10).map(|i| 0.0002 * i as f64).collect();
    let kes: Vec<f64> = (0..10).map(|i| 20_000.0 + 20_000.0 * i as f64).collect();
    g.sample_size(10);
    g.bench_function("umn_sweep_100", |b| {
        b.iter(|| black_box(sweep(&setup, &h0s, &kes).unwrap()))
    });
    let study = gaincert::study::Study::load(&root.join("specs/umn/study.json")).unwrap();
    let scenario = study.scenario();
    g.bench_function("umn_sampled_section", |b| {
        b.iter(|| black_box(gaincert::validation::sampled::sampled_section(&scenario).unwrap()))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
