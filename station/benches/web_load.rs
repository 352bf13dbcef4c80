//! Does the web view slow a rendezvous? The round trip of a rendezvous query (UAV session to
//! the UGV's queryable through the planner service's router), measured with no browser on the
//! stream and with 50 clients reading `/api/events`, while the service feeds the view 100
//! states a second, as `serve --http` does (router, feed and web server in one runtime of two
//! worker threads). Run with `cargo bench -p agcvg-station --bench web_load`; the two medians
//! should be within 10% of each other.

use agcvg_shared::VehicleState;
use agcvg_shared::{encode, keys, Ask, Message, Mode, Phase, RendezvousQuery};
use agcvg_station::{plan_mission, web, Mission};
mod common;

use criterion::{criterion_group, criterion_main, Criterion};
use std::path::PathBuf;
use std::time::Duration;
use tokio::io::AsyncReadExt;
use tokio::io::AsyncWriteExt;

fn rendezvous(c: &mut Criterion) {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let scenario = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios/field-trial-small/scenario.toml");
    let (world, plan) = plan_mission(
        &scenario,
        None,
        agcvg_planner::Method::Agcvg,
        &Default::default(),
    )
    .unwrap();
    let mission = Mission {
        id: "bench".into(),
        world,
        plan,
        record: None,
        epoch: 1,
        tolerance: None,
    };
    let fleet = "bench";
    let (router, uav, _ugv, _queryable, addr, feed) = rt.block_on(async {
        let router = zenoh::open(common::config("router", Some("tcp/127.0.0.1:0"), None))
            .await
            .unwrap();
        let locator = common::loopback_locator(&router).await;
        let ugv = zenoh::open(common::config("client", None, Some(&locator)))
            .await
            .unwrap();
        let uav = zenoh::open(common::config("client", None, Some(&locator)))
            .await
            .unwrap();
        let q = common::ugv_answering(&ugv, fleet).await;
        let feed = web::Feed::new(std::slice::from_ref(&mission));
        let (addr, _task) = web::start("127.0.0.1:0", feed.clone(), None).await.unwrap();
        (router, uav, ugv, q, addr, feed)
    });
    // The service's side: 100 states a second into the feed (50 per vehicle: far more than a
    // team sends, which is one per track point reached).
    let pump = feed.clone();
    rt.spawn(async move {
        let mut t = 0.0;
        let mut tick = tokio::time::interval(Duration::from_millis(20));
        loop {
            tick.tick().await;
            t += 0.5;
            for v in ["uav1", "ugv1"] {
                pump.state(&VehicleState {
                    mission: "bench".into(),
                    vehicle: v.into(),
                    completed: 0,
                    point: Some(1),
                    t,
                    x: (t * 0.1) % 6.0,
                    y: 1.0,
                    mode: Mode::Cover,
                    battery: 40.0,
                    margin: None,
                    phase: Phase::Executing,
                    delay: 0.0,
                    executed: Vec::new(),
                    rendezvous: Vec::new(),
                    start_ms: None,
                    commands: Vec::new(),
                });
            }
        }
    });
    let query = encode(&RendezvousQuery {
        mission: "bench".into(),
        from: "uav1".into(),
        ask: Ask::Rendezvous(0),
    });
    let round_trip = |b: &mut criterion::Bencher| {
        b.iter(|| {
            rt.block_on(async {
                let replies = uav
                    .get(keys::rendezvous(fleet, "ugv1"))
                    .payload(query.clone())
                    .encoding(RendezvousQuery::encoding())
                    .timeout(Duration::from_secs(5))
                    .await
                    .unwrap();
                let r = replies.recv_async().await.unwrap();
                assert!(r.result().is_ok());
            })
        })
    };
    let mut g = c.benchmark_group("rendezvous_round_trip");
    g.measurement_time(Duration::from_secs(8));
    g.bench_function("no_web_clients", round_trip);
    // 50 browsers on the stream, each reading as fast as it can.
    let readers: Vec<_> = (0..50)
        .map(|_| {
            rt.spawn(async move {
                let mut s = tokio::net::TcpStream::connect(addr).await.unwrap();
                s.write_all(b"GET /api/events HTTP/1.1\r\nHost: bench\r\n\r\n")
                    .await
                    .unwrap();
                let mut buf = vec![0u8; 16384];
                let mut total = 0usize;
                while let Ok(n) = s.read(&mut buf).await {
                    if n == 0 {
                        break;
                    }
                    total += n;
                }
                total
            })
        })
        .collect();
    rt.block_on(async { tokio::time::sleep(Duration::from_millis(500)).await });
    g.bench_function("50_sse_clients", round_trip);
    g.finish();
    for r in readers {
        r.abort();
    }
    drop(router);
}

criterion_group!(benches, rendezvous);
criterion_main!(benches);
