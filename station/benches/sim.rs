//! Criterion benchmark of whole multi-process simulations: `agcvg-planner sim` with 1, 4, 8 and
//! 16 teams of field-trial-large in virtual time (1 + 2N processes on this machine), end to end:
//! planning, the planner service, every agent process started, run and stopped. Run with
//! `cargo bench -p agcvg-planner --bench sim`; `sim --json` reports the same run's wall time and
//! peak memory.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::path::PathBuf;
use std::process::Command;

fn sim(c: &mut Criterion) {
    let scenario = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios/field-trial-large/scenario.toml");
    let mut g = c.benchmark_group("sim/field-trial-large");
    g.sample_size(10);
    for teams in [1usize, 4, 8, 16] {
        g.bench_with_input(BenchmarkId::new("teams", teams), &teams, |b, &n| {
            b.iter(|| {
                let out = Command::new(env!("CARGO_BIN_EXE_agcvg-planner"))
                    .arg("sim")
                    .args(std::iter::repeat_n(&scenario, n))
                    .args(["--progress", "off"])
                    .output()
                    .expect("agcvg-planner sim");
                assert!(
                    out.status.success(),
                    "{}",
                    String::from_utf8_lossy(&out.stderr)
                );
            })
        });
    }
    g.finish();
}

criterion_group!(benches, sim);
criterion_main!(benches);
