//! Gain synthesis on the 7-DOF Panda, 1 000 trajectory samples, translation task (issue 4's
//! target: ≤ 2 s): the stiffest gains certifying the study's proposed H0 with 10 % margin,
//! Kp in [50, 2000] N·m/rad, through the working set (default) and as one program with every
//! sample; and the largest certifiable H0. UMN (`gaincert optimize` on specs/umn): the stiffest
//! gains for the paper's H0 = 0.0005 m/N (1 % margin, Kp in [50, 2000]) over the certificate's
//! refined samples, the solve alone and the whole pipeline without the simulation (load, sample,
//! solve, re-certify).

use criterion::{Criterion, criterion_group, criterion_main};
use gaincert::analysis::certify_path;
use gaincert::optimize::pipeline::{self, KvPolicy, PipelineOptions};
use gaincert::optimize::{LAPACK_PROVIDER, Objective, Request, Structure, max_certifiable_h0, optimize};
use gaincert::study::Study;
use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

fn bench(c: &mut Criterion) {
    let study = Study::load(Path::new("specs/panda/study.json")).expect("the Panda study loads");
    let traj = &study.trajectory.trajectory;
    let (t0, t1) = (traj.t_start_s(), traj.t_end_s());
    let k = 1000;
    let samples: Vec<Vec<f64>> = (0..k)
        .map(|i| {
            let mut q = vec![0.0; study.chain.dof()];
            traj.position(t0 + (t1 - t0) * i as f64 / (k - 1) as f64, &mut q);
            q
        })
        .collect();
    let r = Request::stiffest(study.h0.proposed_m_per_n, 0.1, 50.0, 2000.0, study.gains.compliance());
    let mut all = r.clone();
    all.options.working_set = false;
    for (name, req) in [("working_set", &r), ("one_program", &all)] {
        let s = optimize(&study.chain, &study.task, &samples, req).expect("feasible");
        eprintln!(
            "panda_1000/{name}: {} rounds, {} samples in the last program, {} iterations, solve {:.3} s, {} ({LAPACK_PROVIDER})",
            s.rounds, s.working_samples, s.iterations, s.solve_time_s, s.objective_value
        );
    }
    let mut g = c.benchmark_group("optimize");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    g.bench_function("panda_1000_translation/stiffest", |b| {
        b.iter(|| {
            optimize(&study.chain, &study.task, black_box(&samples), &r)
                .expect("feasible")
                .objective_value
        })
    });
    g.bench_function("panda_1000_translation/stiffest_one_program", |b| {
        b.iter(|| {
            optimize(&study.chain, &study.task, black_box(&samples), &all)
                .expect("feasible")
                .objective_value
        })
    });
    g.bench_function("panda_1000_translation/max_certifiable", |b| {
        b.iter(|| {
            max_certifiable_h0(&study.chain, &study.task, black_box(&samples), &r)
                .expect("solves")
                .h0_max_m_per_n
        })
    });
    g.finish();
    umn(c);
}

fn umn(c: &mut Criterion) {
    let path = Path::new("specs/umn/study.json");
    let study = Study::load(path).expect("the UMN study loads");
    let traj = &study.trajectory.trajectory;
    let pc = certify_path(&study.chain, &study.scenario().problem(), traj, &study.settings);
    let samples: Vec<Vec<f64>> = pc
        .samples
        .iter()
        .map(|s| {
            let mut q = vec![0.0; study.chain.dof()];
            traj.position(s.t_s, &mut q);
            q
        })
        .collect();
    let r = Request::stiffest(0.0005, 0.01, 50.0, 2000.0, study.gains.compliance());
    let s = optimize(&study.chain, &study.task, &samples, &r).expect("feasible");
    eprintln!(
        "umn/{}: {} rounds, {} samples in the last program, {} iterations, solve {:.4} s, t = {}",
        samples.len(),
        s.rounds,
        s.working_samples,
        s.iterations,
        s.solve_time_s,
        s.objective_value
    );
    let opts = PipelineOptions {
        h0_req_m_per_n: 0.0005,
        margin: 0.01,
        objective: Objective::Stiffest,
        structure: Structure::Diagonal,
        target: None,
        kp_min_nm_per_rad: vec![50.0; 2],
        kp_max_nm_per_rad: vec![2000.0; 2],
        kv: KvPolicy::Rescale,
        validate: false,
        solver: Default::default(),
    };
    let mut g = c.benchmark_group("optimize_umn");
    g.sample_size(20).measurement_time(Duration::from_secs(10));
    g.bench_function(format!("umn_{}_planar/stiffest", samples.len()), |b| {
        b.iter(|| {
            optimize(&study.chain, &study.task, black_box(&samples), &r)
                .expect("feasible")
                .objective_value
        })
    });
    g.bench_function("umn/pipeline_without_simulation", |b| {
        b.iter(|| {
            let st = Study::load(path).expect("loads");
            pipeline::run(&st, black_box(&opts)).expect("feasible").passed
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
