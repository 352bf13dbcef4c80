//! Runtime benchmarks: a rendezvous negotiation round trip between two sessions on loopback (the
//! real agent's queryable), a whole mission in virtual time in one process, and an idle agent's
//! CPU share and resident memory. Run with `cargo bench -p agcvg-tests`.

use agcvg_agent::ClockSpec;
use agcvg_planner::Method;
use agcvg_shared::{encode, keys, Message, RendezvousQuery};
use agcvg_tests::{client, run_scenario, Agent, Service};
use criterion::{criterion_group, criterion_main, Criterion};
use std::path::PathBuf;
use std::time::{Duration, Instant};

fn scenario(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../scenarios/{name}/scenario.toml"))
}

fn rt() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap()
}

fn negotiation(c: &mut Criterion) {
    let rt = rt();
    // A UGV agent waiting at its first rendezvous answers the queries.
    let (service, ugv, asker, mission) = rt.block_on(async {
        let service = Service::start(&scenario("field-trial-large"), Method::Agcvg, "bench")
            .await
            .unwrap();
        let ugv = Agent::start(&service.locator, "bench", "ugv1", ClockSpec::Virtual)
            .await
            .unwrap();
        let asker = client(&service.locator).await.unwrap();
        let mission = service.plan.scenario.clone();
        (service, ugv, asker, mission)
    });
    let ask = encode(&RendezvousQuery {
        mission,
        from: "bench".into(),
        ask: agcvg_shared::Ask::Rendezvous(0),
    });
    let key = keys::rendezvous("bench", "ugv1");
    let round_trip = || {
        let (asker, key, ask) = (&asker, &key, &ask);
        async move {
            let r = asker
                .get(key)
                .payload(ask.clone())
                .encoding(RendezvousQuery::encoding())
                .await
                .unwrap();
            let mut n = 0;
            while let Ok(reply) = r.recv_async().await {
                n += reply.result().is_ok() as usize;
            }
            n
        }
    };
    // Make sure the agent answers before measuring.
    rt.block_on(async {
        let deadline = Instant::now() + Duration::from_secs(30);
        while round_trip().await == 0 {
            assert!(Instant::now() < deadline, "agent never answered");
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    });
    let mut g = c.benchmark_group("runtime");
    g.bench_function("rendezvous query round trip (loopback, router)", |b| {
        b.iter(|| rt.block_on(round_trip()))
    });
    g.finish();
    // Percentiles over a fixed sample.
    let mut lat: Vec<f64> = (0..2000)
        .map(|_| {
            let t = Instant::now();
            rt.block_on(round_trip());
            t.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    lat.sort_by(f64::total_cmp);
    println!(
        "rendezvous round trip over {} queries: median {:.0} us, p99 {:.0} us, max {:.0} us",
        lat.len(),
        lat[lat.len() / 2],
        lat[lat.len() * 99 / 100],
        lat[lat.len() - 1]
    );
    rt.block_on(async {
        ugv.kill().await;
        drop(service);
        let _ = asker.close().await;
    });
}

fn missions(c: &mut Criterion) {
    let rt = rt();
    let mut g = c.benchmark_group("runtime/virtual-mission");
    g.sample_size(10);
    for name in ["field-trial-small", "satellite"] {
        let mut k = 0;
        g.bench_function(name, |b| {
            b.iter(|| {
                k += 1;
                rt.block_on(run_scenario(
                    &scenario(name),
                    Method::Agcvg,
                    &format!("m{k}"),
                ))
                .unwrap()
            })
        });
    }
    g.finish();
}

/// An agent waiting for its mission: CPU share and resident memory over five seconds.
fn idle_agent(_c: &mut Criterion) {
    let bin = std::env::current_exe()
        .unwrap()
        .parent()
        .and_then(|d| d.parent())
        .map(|d| d.join("agcvg-agent"))
        .unwrap();
    if !bin.is_file() {
        println!(
            "idle agent: {} not built (run `cargo build --release` first)",
            bin.display()
        );
        return;
    }
    let mut child = std::process::Command::new(&bin)
        .args(["--fleet", "idle", "--vehicle", "uav1", "--mode", "peer", "--listen", "tcp/127.0.0.1:0"])
        .env("ZENOH_RUNTIME", "(app: (worker_threads: 1), acc: (worker_threads: 1), tx: (max_blocking_threads: 1), rx: (max_blocking_threads: 1), net: (max_blocking_threads: 1))")
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let pid = child.id();
    let ticks = || -> Option<f64> {
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
        let f: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
        Some(f[11].parse::<f64>().ok()? + f[12].parse::<f64>().ok()?)
    };
    std::thread::sleep(Duration::from_secs(1));
    let (t0, c0) = (Instant::now(), ticks().unwrap_or(0.0));
    std::thread::sleep(Duration::from_secs(5));
    let (dt, c1) = (t0.elapsed().as_secs_f64(), ticks().unwrap_or(0.0));
    let rss = std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .map(String::from)
        })
        .unwrap_or_default();
    let _ = child.kill();
    let _ = child.wait();
    // Clock ticks are 1/100 s on Linux.
    println!(
        "idle agent: CPU {:.2}% of one core over {dt:.1} s, {}",
        (c1 - c0) / 100.0 / dt * 100.0,
        rss.split_whitespace().skip(1).collect::<Vec<_>>().join(" ")
    );
}

criterion_group!(benches, negotiation, missions, idle_agent);
criterion_main!(benches);
