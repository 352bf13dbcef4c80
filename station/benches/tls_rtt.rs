//! What mutual TLS and access control cost a rendezvous: the round trip of a rendezvous query
//! (the UAV's client session to the UGV's queryable through the ground station's router),
//! over plain TCP and over the secure deployment `fleet init` writes (mutual TLS, the access
//! control with `default_permission: deny`, the sessions authenticated as uav1 and ugv1).
//! Run with `cargo bench -p agcvg-station --bench tls_rtt`.

use agcvg_shared::{encode, keys, Ask, Message, RendezvousQuery};
use agcvg_station::fleet::{fleet_files, FleetSpec};
mod common;

use criterion::{criterion_group, criterion_main, Criterion};
use std::time::Duration;

const FLEET: &str = "bench";

struct Sessions {
    _router: zenoh::Session,
    _ugv: zenoh::Session,
    uav: zenoh::Session,
    _queryable: zenoh::query::Queryable<()>,
}

/// The configurations of the router, ugv1 and uav1: plain, or from `fleet init`.
fn configs(secure: bool) -> (zenoh::Config, Box<dyn Fn(&str, &str) -> zenoh::Config>) {
    if !secure {
        return (
            common::config("router", Some("tcp/127.0.0.1:0"), None),
            Box::new(|_, locator| common::config("client", None, Some(locator))),
        );
    }
    let files = fleet_files(&FleetSpec {
        fleet: FLEET.into(),
        teams: vec![vec!["uav1".into(), "ugv1".into()]],
        hosts: vec!["127.0.0.1".into()],
        port: 7447,
        days: 2,
        team_hosts: vec![],
        team_port: 7448,
        lease_ms: agcvg_station::fleet::DEFAULT_LEASE_MS,
    })
    .unwrap();
    let of = move |path: &str| {
        files
            .iter()
            .find(|f| f.path == std::path::Path::new(path))
            .unwrap()
            .contents
            .clone()
    };
    let mut router = zenoh::Config::from_json5(&of("ground-station/zenoh.json5")).unwrap();
    router
        .insert_json5("listen/endpoints", "[\"quic/127.0.0.1:0\"]")
        .unwrap();
    let uav = of("uav1/zenoh.json5");
    let ugv = of("ugv1/zenoh.json5");
    (
        router,
        Box::new(move |who, locator| {
            let mut c = zenoh::Config::from_json5(if who == "uav1" { &uav } else { &ugv }).unwrap();
            c.insert_json5("connect/endpoints", &format!("[\"{locator}\"]"))
                .unwrap();
            c
        }),
    )
}

fn open(rt: &tokio::runtime::Runtime, secure: bool) -> Sessions {
    rt.block_on(async {
        let (router, client) = configs(secure);
        let router = zenoh::open(router).await.unwrap();
        let locator = common::loopback_locator(&router).await;
        let ugv = zenoh::open(client("ugv1", &locator)).await.unwrap();
        let uav = zenoh::open(client("uav1", &locator)).await.unwrap();
        let q = common::ugv_answering(&ugv, FLEET).await;
        tokio::time::sleep(Duration::from_millis(200)).await;
        Sessions {
            _router: router,
            _ugv: ugv,
            uav,
            _queryable: q,
        }
    })
}

fn rendezvous(c: &mut Criterion) {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let query = encode(&RendezvousQuery {
        mission: "bench".into(),
        from: "uav1".into(),
        ask: Ask::Rendezvous(0),
    });
    let mut g = c.benchmark_group("rendezvous_round_trip_security");
    g.measurement_time(Duration::from_secs(8));
    for (name, secure) in [("tcp", false), ("mtls_acl", true)] {
        let s = open(&rt, secure);
        g.bench_function(name, |b| {
            b.iter(|| {
                rt.block_on(async {
                    let replies = s
                        .uav
                        .get(keys::rendezvous(FLEET, "ugv1"))
                        .payload(query.clone())
                        .encoding(RendezvousQuery::encoding())
                        .timeout(Duration::from_secs(5))
                        .await
                        .unwrap();
                    let r = replies.recv_async().await.unwrap();
                    assert!(r.result().is_ok(), "the UGV's answer went through");
                })
            })
        });
    }
    g.finish();
}

criterion_group!(benches, rendezvous);
criterion_main!(benches);
