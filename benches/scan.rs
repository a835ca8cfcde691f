//! Per-configuration cost of the scan hot path (Jacobian + S + σmin/σmax(S) + σmin(J) +
//! manipulability) on the 7-DOF Panda and the UMN planar arm, single-threaded, and the local
//! Lipschitz data a path certificate adds per sample and per segment.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use gaincert::analysis::bounds::{centre_data, lipschitz_over_box};
use gaincert::analysis::metrics::{SensitivityProblem, evaluate};
use gaincert::analysis::scan::{JointBox, random_config};
use gaincert::kinematics::{Jacobian, TaskSpace, jacobian};
use gaincert::model::{robot_json, urdf};
use std::hint::black_box;
use std::path::Path;

fn bench(c: &mut Criterion) {
    let p = Path::new("specs/panda/panda.urdf");
    let panda = urdf::load(
        p,
        &std::fs::read_to_string(p).unwrap(),
        "panda_link0",
        "panda_hand_tcp",
        [0.0; 3],
    )
    .unwrap();
    let p = Path::new("specs/umn/robot.json");
    let umn = robot_json::load(p, &std::fs::read_to_string(p).unwrap()).unwrap();
    const N: u64 = 4096;
    let mut g = c.benchmark_group("scan");
    g.throughput(Throughput::Elements(N));
    for (name, chain, task) in [
        ("panda_translation", &panda, TaskSpace::Translation),
        ("umn_planar_xy", &umn, TaskSpace::PlanarXy),
    ] {
        let prob = SensitivityProblem {
            task,
            compliance: vec![1.0 / 300.0; chain.dof()],
            directions: Vec::new(),
        };
        let bx = JointBox::from_limits(chain);
        let n = chain.dof();
        let qs: Vec<Vec<f64>> = (0..N)
            .map(|i| {
                let mut q = vec![0.0; n];
                random_config(&bx, 1, i, &mut q);
                q
            })
            .collect();
        gaincert::with_task_dim!(task, M => {
            let proj = prob.projector::<M>();
            g.bench_function(format!("{name}/metrics"), |b| {
                let mut jac = Jacobian::default();
                b.iter(|| {
                    let mut acc = 0.0;
                    for q in &qs {
                        acc += evaluate::<M>(chain, &prob, &proj, black_box(q), &mut jac).sigma_min_s;
                    }
                    acc
                })
            });
        });
        g.bench_function(format!("{name}/jacobian"), |b| {
            let mut jac = Jacobian::default();
            b.iter(|| {
                let mut acc = 0.0;
                for q in &qs {
                    jacobian(chain, black_box(q), &mut jac);
                    acc += jac.lin[0].x;
                }
                acc
            })
        });
        // The exact data at a box centre and the local constants over a box of ±0.01 rad: the
        // per-sample and per-segment overheads of the path certificate.
        g.bench_function(format!("{name}/centre_data"), |b| {
            let mut jac = Jacobian::default();
            b.iter(|| {
                let mut acc = 0.0;
                for q in &qs {
                    jacobian(chain, black_box(q), &mut jac);
                    acc += centre_data(&prob.task, &prob.compliance, &jac).ds[0];
                }
                acc
            })
        });
        let centres: Vec<_> = qs
            .iter()
            .map(|q| {
                let mut jac = Jacobian::default();
                jacobian(chain, q, &mut jac);
                centre_data(&prob.task, &prob.compliance, &jac)
            })
            .collect();
        let h = vec![0.01; n];
        g.bench_function(format!("{name}/lipschitz_over_box"), |b| {
            b.iter(|| {
                let mut acc = 0.0;
                for c in &centres {
                    acc += lipschitz_over_box(chain, &prob.task, &prob.compliance, black_box(c), &h).s[0];
                }
                acc
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
