//! The flood bench: one vehicle's certificate sending states as fast as it can for 60 s
//! (`FLOOD_SECONDS` to change it) at a secure ground station with a durable store, every state
//! different and plausible (what the access control lets through). It prints the service's
//! resident memory idle and after, its store's size and the states sent, and fails if the
//! memory grew past twice idle or the store past 10 MB (`station/src/intake.rs` is what holds
//! them). Run with `cargo bench -p agcvg-station --bench flood`.

#[path = "../tests/common/mod.rs"]
#[allow(dead_code)]
mod tcommon;

use agcvg_shared::{encode, Message, VehicleState};
use std::time::{Duration, Instant};
use tcommon::fleet::{config_of, fleet_init_with, replies, secure_serve};

fn main() {
    let seconds: u64 = std::env::var("FLOOD_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(60);
    const FLEET: &str = "flood";
    let d = std::env::temp_dir().join(format!("agcvg-flood-bench-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    fleet_init_with(&d, FLEET, &[]);
    let state = d.join("state");
    let (mut serve, locator, log) =
        secure_serve(&d, FLEET, "field-trial-small", state.to_str().unwrap(), &[]);
    let pid = serve.id();
    let rt = tcommon::runtime();
    let (idle, after, sent) = rt.block_on(async {
        let uav = zenoh::open(config_of(&d.join("uav1/zenoh.json5"), &locator))
            .await
            .unwrap();
        let own = format!("agcvg/{FLEET}/mission/*/segment/uav1/0");
        while replies(&uav, &own).await.is_empty() {}
        tokio::time::sleep(Duration::from_secs(1)).await;
        let idle = tcommon::rss_kib(pid);
        let key = format!("agcvg/{FLEET}/vehicle/uav1/state");
        let end = Instant::now() + Duration::from_secs(seconds);
        let mut sent = 0u64;
        while Instant::now() < end {
            let st = tcommon::fleet::flood_state(sent, 1e-4);
            uav.put(key.as_str(), encode(&st))
                .encoding(VehicleState::encoding())
                .await
                .unwrap();
            sent += 1;
        }
        tokio::time::sleep(Duration::from_secs(2)).await;
        let after = tcommon::rss_kib(pid);
        uav.close().await.unwrap();
        (idle, after, sent)
    });
    let _ = std::process::Command::new("kill")
        .args(["-TERM", &pid.to_string()])
        .status();
    let _ = serve.wait();
    let log = log.join().unwrap();
    let store = std::fs::metadata(state.join("agcvg.redb")).unwrap().len();
    let warnings = log.lines().filter(|l| l.contains("budget")).count();
    println!(
        "flood of {seconds} s: {sent} states ({:.0}/s) from uav1's certificate; serve {idle} KiB idle, {after} KiB after ({:.2}x); store {:.2} MB; {warnings} budget warnings",
        sent as f64 / seconds as f64,
        after as f64 / idle as f64,
        store as f64 / 1e6
    );
    let _ = std::fs::remove_dir_all(&d);
    assert!(after <= 2 * idle, "memory grew past twice idle");
    assert!(store <= 10_000_000, "the store grew past 10 MB");
}
