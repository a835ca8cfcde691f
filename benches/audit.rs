//! Cost of a batch audit on the Panda study (specs/panda/study.json): generating a trajectory
//! (FK + IK + spline), certifying it (the audit defaults of `gaincert::settings`), and
//! the whole `audit::run` over 1000 generated trajectories with row appends and the final
//! sorted rewrite. Prints the generator's kind mix and retry counts once.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use gaincert::analysis::certify_path;
use gaincert::audit::generate::{GeneratedKind, Generator};
use gaincert::audit::{self, AuditConfig, Shard, Source};
use gaincert::study::Study;
use std::hint::black_box;
use std::path::Path;

fn bench(c: &mut Criterion) {
    let study = Study::load(Path::new("specs/panda/study.json")).expect("the Panda study loads");
    let settings = audit::validate_settings(
        gaincert::settings::AUDIT_TOLERANCE,
        gaincert::settings::AUDIT_INITIAL_SAMPLES,
        gaincert::settings::AUDIT_MAX_SAMPLES,
    )
    .expect("default settings are valid");
    let generator = Generator::new(&study.chain, study.task, 1);

    // Kind mix and retries over 2000 trajectories.
    let mut stats = std::collections::BTreeMap::new();
    for i in 0..2000 {
        let g = generator.generate(i);
        let e = stats
            .entry(format!("{:?} -> {:?}", g.drawn, g.kind))
            .or_insert((0u32, 0u64));
        e.0 += 1;
        e.1 += g.attempts;
    }
    for (k, (n, attempts)) in &stats {
        eprintln!(
            "generator: {k}: {n} trajectories, {:.2} attempts each",
            *attempts as f64 / f64::from(*n)
        );
    }

    let mut g = c.benchmark_group("audit");
    const N: u64 = 64;
    g.throughput(Throughput::Elements(N));
    g.sample_size(10);
    g.bench_function("panda/generate", |b| {
        b.iter(|| {
            for i in 0..N {
                black_box(generator.generate(black_box(i)));
            }
        })
    });
    let trajs: Vec<_> = (0..N).map(|i| generator.generate(i)).collect();
    let lines = trajs.iter().filter(|t| t.kind != GeneratedKind::Joint).count();
    eprintln!("certify benchmark: {lines} of {N} are lines or arcs");
    let prob = study.scenario().problem();
    g.bench_function("panda/certify", |b| {
        b.iter(|| {
            for t in &trajs {
                black_box(certify_path(&study.chain, &prob, &t.trajectory.trajectory, &settings));
            }
        })
    });
    const RUN: u64 = 1000;
    g.throughput(Throughput::Elements(RUN));
    let dir = tempfile::tempdir().expect("temporary folder");
    for (name, gate) in [
        ("panda/run_1000", gaincert::validation::sampled::Criterion::Eq19),
        (
            "panda/run_1000_sampled",
            gaincert::validation::sampled::Criterion::Sampled,
        ),
    ] {
        g.bench_function(name, |b| {
            b.iter(|| {
                let cfg = AuditConfig {
                    source: Source::Generate { count: RUN, seed: 1 },
                    h0_m_per_n: 2e-4,
                    settings,
                    criterion: gate,
                    out: dir.path().join("audit.csv"),
                    resume: false,
                    max_audit_file_bytes: gaincert::settings::MAX_AUDIT_FILE_BYTES,
                    shard: Shard::ALL,
                    jobs: None,
                    progress: false,
                };
                let _ = std::fs::remove_file(&cfg.out);
                black_box(audit::run(&study, &cfg).expect("the audit runs"));
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
