//! The live view in the browser, on real processes: `serve --http` with two agents, its JSON
//! answers against the service's store (read over zenoh), the event stream; and a `sim --http`
//! in scaled time driven in headless Chromium (Debian's `chromium`, through playwright-core):
//! markers appear and move, the battery reading changes, an agent killed mid-run shows as down
//! and as up again once `sim` has started it again; with the link cut (by a proxy of our own)
//! the page says the stream is lost and keeps its data, and reconnects once the link is back; a
//! new alert beeps (counted) and the mute button turns the sound off and is remembered; zoom
//! and pan keep the markers' size on screen; a
//! tablet-sized screen fits; no console error (but the browser's own failed requests while the
//! link is cut); a screenshot is saved.
//! The browser test is skipped where Chromium or playwright-core is missing, unless
//! `AGCVG_REQUIRE_BROWSER` is set (CI).

mod common;

use common::{
    agent_cmd, client, http_get as get, http_get_json as get_json, runtime, scenario, Reaper,
};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// `agcvg-planner serve --http 127.0.0.1:0`: the child, its zenoh locator, its web address,
/// and the rest of its log.
fn serve_http(scenario: &Path, fleet: &str) -> (std::process::Child, String, String) {
    let mut serve = Command::new(env!("CARGO_BIN_EXE_agcvg-planner"))
        .arg("serve")
        .arg("--mission")
        .arg(scenario)
        .args([
            "--insecure",
            "--fleet",
            fleet,
            "--listen",
            "tcp/127.0.0.1:0",
        ])
        .args(["--http", "127.0.0.1:0"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(serve.stderr.take().unwrap()).lines();
    let (mut locator, mut web) = (None, None);
    while locator.is_none() || web.is_none() {
        let line = lines.next().expect("service output").unwrap();
        if let Some(rest) = line.strip_prefix("planner service listening on ") {
            locator = rest
                .split(", ")
                .find(|l| l.starts_with("tcp/127.0.0.1:"))
                .map(String::from);
        }
        if let Some(rest) = line.strip_prefix("web view on http://") {
            web = Some(rest.trim_end_matches('/').to_string());
        }
    }
    std::thread::spawn(move || lines.map_while(Result::ok).for_each(drop));
    (serve, locator.unwrap(), web.unwrap())
}

/// The service's stored JSON states, read over zenoh as any client would.
fn stored_states(locator: &str, fleet: &str) -> Vec<serde_json::Value> {
    runtime().block_on(async {
        let s = client(locator).await;
        let replies = s
            .get(agcvg_shared::keys::json_state(fleet, "*"))
            .await
            .unwrap();
        let mut out = Vec::new();
        while let Ok(r) = replies.recv_async().await {
            if let Ok(sample) = r.result() {
                out.push(serde_json::from_slice(&sample.payload().to_bytes()).unwrap());
            }
        }
        let _ = s.close().await;
        out
    })
}

/// Every segment the service stores, by its key: as the wire has it (postcard, decoded) and
/// from the JSON key beside it, each as JSON with the key in the wire's form.
type Segments = std::collections::BTreeMap<String, serde_json::Value>;
fn stored_segments(locator: &str, fleet: &str, mission: &str) -> (Segments, Segments) {
    runtime().block_on(async {
        let s = client(locator).await;
        let mut both = (Segments::new(), Segments::new());
        for json in [false, true] {
            let key = match json {
                false => format!("agcvg/{fleet}/mission/{mission}/segment/*/*"),
                true => format!("agcvg/{fleet}/json/mission/{mission}/segment/*/*"),
            };
            let replies = s.get(&key).await.unwrap();
            while let Ok(r) = replies.recv_async().await {
                let sample = r.result().expect("a segment");
                let bytes = sample.payload().to_bytes();
                let enc = sample.encoding().to_string();
                let (k, v) = match json {
                    false => {
                        let seg: agcvg_shared::Segment =
                            agcvg_shared::decode(&enc, &bytes).unwrap();
                        let k = sample.key_expr().as_str().to_string();
                        (k, serde_json::to_value(seg).unwrap())
                    }
                    true => {
                        assert_eq!(enc, "application/json");
                        let k = sample.key_expr().as_str().replace("/json/", "/");
                        (k, serde_json::from_slice(&bytes).unwrap())
                    }
                };
                match json {
                    false => both.0.insert(k, v),
                    true => both.1.insert(k, v),
                };
            }
        }
        let _ = s.close().await;
        both
    })
}

/// The API answers what the service stores: each vehicle's state is the stored JSON state,
/// `/api/vehicles/<id>` is its row of `/api/vehicles`, the missions are the plan's; unknown
/// ids and pages are 404 with a JSON error; the stream opens with every vehicle.
#[test]
fn web_api_matches_the_service_store() {
    let fleet = "webapi";
    let (serve, locator, web) = serve_http(&scenario("field-trial-small"), fleet);
    let mut reaper = Reaper(vec![serve]);
    let page = get(&web, "/");
    assert_eq!(page.0, 200);
    assert!(page.1.contains("<title>agcvg ground station</title>"));
    let missions = get_json(&web, "/api/missions");
    assert_eq!(missions[0]["id"], "field-trial-small");
    let before = get_json(&web, "/api/vehicles");
    assert!(before
        .as_array()
        .unwrap()
        .iter()
        .all(|v| v["up"] == false && v["state"].is_null()));
    for v in ["uav1", "ugv1"] {
        let c = agent_cmd(&locator, fleet, v, "virtual")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        reaper.0.push(c);
    }
    // Until both are done (the service keeps serving: no --exit-when-done).
    let started = Instant::now();
    let vehicles = loop {
        assert!(
            started.elapsed() < Duration::from_secs(60),
            "mission not done"
        );
        let v = get_json(&web, "/api/vehicles");
        if v.as_array()
            .unwrap()
            .iter()
            .all(|v| v["state"]["phase"] == "Done")
        {
            break v;
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    // The mission's end, with the service's verdict (the page shows it; before, it showed
    // two agents down).
    let end = loop {
        let m = get_json(&web, "/api/missions");
        if !m[0]["end"].is_null() {
            break m[0]["end"].clone();
        }
        assert!(
            started.elapsed() < Duration::from_secs(60),
            "no verdict for the mission: {m}"
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    assert_eq!(end["valid"], true, "{end}");
    assert_eq!(end["violations"], 0, "{end}");
    assert!(end["makespan"].as_f64().unwrap() > 0.0, "{end}");
    let stored = stored_states(&locator, fleet);
    assert_eq!(stored.len(), 2);
    for v in vehicles.as_array().unwrap() {
        let id = v["id"].as_str().unwrap();
        let s = stored
            .iter()
            .find(|s| s["vehicle"] == id)
            .expect("a stored state");
        assert_eq!(&v["state"], s, "{id}: the page's state is the stored one");
        assert_eq!(&get_json(&web, &format!("/api/vehicles/{id}")), v);
        assert!(v["trail"].as_array().unwrap().len() > 2, "{id}: a trail");
        // Every rendezvous done, as planned.
        assert_eq!(
            v["rendezvous_done"].as_array().unwrap().len(),
            missions[0]["rendezvous"].as_array().unwrap().len()
        );
    }
    // The missions are the plan the service stores.
    let plan: serde_json::Value = {
        runtime().block_on(async {
            let s = client(&locator).await;
            let r = s
                .get(agcvg_shared::keys::plan(fleet, "field-trial-small"))
                .await
                .unwrap();
            let sample = r.recv_async().await.unwrap().into_result().unwrap();
            serde_json::from_slice(&sample.payload().to_bytes()).unwrap()
        })
    };
    assert_eq!(missions[0]["rendezvous"], plan["rendezvous"]);
    assert_eq!(missions[0]["planned_makespan"], plan["metrics"]["makespan"]);
    let (status, body) = get(&web, "/api/missions/field-trial-small/map.svg");
    assert_eq!(status, 200);
    assert!(body.starts_with("<svg"));
    for path in [
        "/api/vehicles/nope",
        "/api/missions/nope/map.svg",
        "/nowhere",
    ] {
        let (status, body) = get(&web, path);
        assert_eq!(status, 404, "{path}");
        let e: serde_json::Value = serde_json::from_str(&body).unwrap();
        assert!(
            e["error"].as_str().unwrap().contains("no"),
            "{path}: {body}"
        );
    }
    // The stream: its first event holds every vehicle.
    let mut s = std::net::TcpStream::connect(&web).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    write!(s, "GET /api/events HTTP/1.1\r\nHost: {web}\r\n\r\n").unwrap();
    let mut r = BufReader::new(s);
    let mut line = String::new();
    let mut seen = String::new();
    while !seen.contains("\ndata: ") || !seen.ends_with("\n\n") {
        line.clear();
        if r.read_line(&mut line).unwrap() == 0 {
            break;
        }
        seen.push_str(&line);
    }
    assert!(seen.contains("text/event-stream"), "{seen}");
    assert!(seen.contains("event: vehicles"), "{seen}");
    let data = seen.lines().find_map(|l| l.strip_prefix("data: ")).unwrap();
    let first: serde_json::Value = serde_json::from_str(data).unwrap();
    assert_eq!(first["vehicles"].as_array().unwrap().len(), 2);
    // Every answer seen passes its checked-in schema (docs/schemas/api/), the plan the
    // service stores the plan file's; and the schemas can fail: a vehicle without its `up`
    // does not pass.
    let (_, missing) = get(&web, "/nowhere");
    let mut broken = vehicles[0].clone();
    broken.as_object_mut().unwrap().remove("up");
    // Each segment from its JSON key is the one on the wire.
    let (wire, json) = stored_segments(&locator, fleet, "field-trial-small");
    assert!(wire.len() > 2, "{wire:?}");
    assert_eq!(wire, json, "the JSON segments are the wire's");
    let segment = json.values().next().unwrap().clone();
    let docs = [
        ("segment.v4.json", segment),
        ("api/missions.json", missions.clone()),
        ("api/missions.json", get_json(&web, "/api/missions")),
        ("api/vehicles.json", before),
        ("api/vehicles.json", vehicles.clone()),
        ("api/vehicle.json", get_json(&web, "/api/vehicles/uav1")),
        ("api/event.json", first),
        ("api/error.json", serde_json::from_str(&missing).unwrap()),
        ("plan.v1.json", plan),
        ("api/vehicle.json", broken),
    ];
    if let Some(errors) = common::jsonschema_errors(&docs) {
        let last = docs.len() - 1;
        let (bad, good): (Vec<&String>, Vec<&String>) = errors
            .iter()
            .partition(|e| e.starts_with(&format!("document {last} ")));
        assert!(good.is_empty(), "{good:#?}");
        assert!(
            bad.iter()
                .any(|e| e.contains("'up' is a required property")),
            "{bad:?}"
        );
    }
}

/// A TCP proxy of our own between the browser and the web view, that can cut the link: every
/// open connection shut, new ones closed at once, until restored.
struct Proxy {
    addr: String,
    cut: std::sync::Arc<std::sync::atomic::AtomicBool>,
    open: std::sync::Arc<std::sync::Mutex<Vec<std::net::TcpStream>>>,
}

impl Proxy {
    fn start(upstream: String) -> Proxy {
        use std::sync::atomic::Ordering;
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = listener.local_addr().unwrap().to_string();
        let cut = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let open = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let (c, o) = (cut.clone(), open.clone());
        std::thread::spawn(move || {
            for client in listener.incoming() {
                let Ok(client) = client else { continue };
                if c.load(Ordering::SeqCst) {
                    drop(client);
                    continue;
                }
                let Ok(server) = std::net::TcpStream::connect(&upstream) else {
                    continue;
                };
                o.lock().unwrap().push(client.try_clone().unwrap());
                let (mut c1, mut s1) = (client.try_clone().unwrap(), server.try_clone().unwrap());
                let (mut c2, mut s2) = (client, server);
                std::thread::spawn(move || {
                    let _ = std::io::copy(&mut c1, &mut s1);
                    let _ = s1.shutdown(std::net::Shutdown::Both);
                });
                std::thread::spawn(move || {
                    let _ = std::io::copy(&mut s2, &mut c2);
                    let _ = c2.shutdown(std::net::Shutdown::Both);
                });
            }
        });
        Proxy { addr, cut, open }
    }

    fn cut(&self) {
        self.cut.store(true, std::sync::atomic::Ordering::SeqCst);
        for s in self.open.lock().unwrap().drain(..) {
            let _ = s.shutdown(std::net::Shutdown::Both);
        }
    }

    fn restore(&self) {
        self.cut.store(false, std::sync::atomic::Ordering::SeqCst);
    }
}

/// Whether the browser test can run here.

#[test]
fn browser_shows_the_fleet_live_and_an_agent_down_and_up() {
    let browser = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/browser");
    if !common::browser_ready(&browser) {
        return;
    }
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("web");
    std::fs::create_dir_all(&out).unwrap();
    let shot = out.join("web-view.png");
    let _ = std::fs::remove_file(&shot);
    let mut sim = Command::new(env!("CARGO_BIN_EXE_agcvg-planner"))
        .arg("sim")
        .arg(scenario("field-trial-large"))
        .args([
            "--clock",
            "scaled:20",
            "--reserve",
            "10",
            "--progress",
            "off",
        ])
        .args([
            "--http",
            "127.0.0.1:0",
            "--restart-agents",
            "2",
            // A secure run (quic/): the killed agent is seen gone when its lease runs out,
            // and started again a second after that.
            "--lease",
            "2",
            "--fleet",
            "webui",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(sim.stderr.take().unwrap()).lines();
    let victim = "field-trial-large-ugv1";
    let (mut url, mut pid) = (None, None);
    while url.is_none() || pid.is_none() {
        let line = lines.next().expect("sim output").unwrap();
        if let Some(rest) = line.strip_prefix("web view: ") {
            url = Some(rest.to_string());
        }
        if line.contains("agent started") && line.contains(victim) {
            pid = line
                .split("pid=")
                .nth(1)
                .and_then(|p| p.split_whitespace().next())
                .map(String::from);
        }
    }
    let log = std::thread::spawn(move || lines.map_while(Result::ok).collect::<Vec<_>>());
    let _reaper = Reaper(vec![sim]);
    let upstream = url
        .unwrap()
        .trim_start_matches("http://")
        .trim_end_matches('/')
        .to_string();
    let proxy = Proxy::start(upstream);
    let mut node = Command::new("node")
        .current_dir(&browser)
        .arg("drive.mjs")
        .arg(format!("http://{}/", proxy.addr))
        .arg(&shot)
        .arg(victim)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let steps = BufReader::new(node.stdout.take().unwrap()).lines();
    let mut seen = Vec::new();
    for line in steps.map_while(Result::ok) {
        let step: serde_json::Value = serde_json::from_str(&line).unwrap();
        if step["step"] == "kill" {
            assert_eq!(step["badge"], "up", "{step}");
            let ok = Command::new("kill")
                .args(["-KILL", pid.as_deref().unwrap()])
                .status()
                .unwrap();
            assert!(ok.success());
        }
        if step["step"] == "cut" {
            proxy.cut();
        }
        if step["step"] == "restore" {
            proxy.restore();
        }
        seen.push(step);
    }
    assert!(node.wait().unwrap().success(), "{seen:#?}");
    for s in &seen {
        eprintln!("browser: {s}");
    }
    let find = |name: &str| {
        seen.iter()
            .find(|s| s["step"] == name)
            .unwrap_or_else(|| panic!("no step {name}: {seen:#?}"))
    };
    assert_eq!(find("markers")["vehicles"].as_array().unwrap().len(), 2);
    let moving = find("moving");
    assert_eq!(moving["moved"], true, "a marker moves: {moving}");
    assert_eq!(
        moving["battery_changed"], true,
        "the battery reading changes: {moving}"
    );
    let countdowns = find("countdowns");
    assert!(
        !countdowns["countdowns"].as_array().unwrap().is_empty(),
        "a card counts down to its next rendezvous: {countdowns}"
    );
    assert!(
        countdowns["positions"]
            .as_array()
            .unwrap()
            .iter()
            .any(|p| p.as_str().unwrap().starts_with("at (")),
        "{countdowns}"
    );
    let numbering = find("numbering");
    assert!(
        numbering["card"].as_u64().is_some_and(|n| n >= 1),
        "a card names its next rendezvous from 1: {numbering}"
    );
    assert_eq!(
        numbering["card"], numbering["circle"],
        "the card's next rendezvous is the map's circle of that number: {numbering}"
    );
    assert!(
        numbering["off_px"].as_f64().is_some_and(|d| d < 3.0),
        "and that circle is where the card says: {numbering}"
    );
    let down = find("down")["after_s"].as_f64();
    assert!(
        down.is_some_and(|s| s < 5.0),
        "shown down within seconds: {down:?}"
    );
    let up = find("up")["after_s"].as_f64();
    assert!(up.is_some(), "shown up again after the restart");
    let re = find("reconnect");
    assert!(
        re["lost_after_s"].as_f64().is_some(),
        "the page says the stream is lost: {re}"
    );
    assert_eq!(re["markers_kept"], 2, "and keeps what it showed: {re}");
    assert!(
        re["back_after_s"].as_f64().is_some(),
        "and reconnects: {re}"
    );
    let alarm = find("alarm");
    assert!(
        alarm["sounded"].as_u64().is_some_and(|n| n >= 1),
        "the agent down sounded the alarm: {alarm}"
    );
    assert!(
        alarm["last"]
            .as_str()
            .is_some_and(|l| l.contains("agent down")),
        "{alarm}"
    );
    assert_eq!(alarm["after_mute"]["muted"], true, "{alarm}");
    assert_eq!(alarm["after_mute"]["stored"], "1", "remembered: {alarm}");
    assert_eq!(alarm["after_mute"]["label"], "sound off", "{alarm}");
    let zoom = find("zoom");
    let w = |k: &str| zoom[k]["w"].as_f64().unwrap();
    let marker = |k: &str| zoom[k]["marker"].as_f64().unwrap();
    assert!(
        (w("zoomed") - w("before") / 2.25).abs() < 1.0,
        "two zooms in show 1/2.25 of the width: {zoom}"
    );
    assert!(
        (marker("zoomed") - marker("before")).abs() < 1.0,
        "the markers keep their size on screen: {zoom}"
    );
    assert!(
        zoom["panned"]["x"].as_f64().unwrap() > zoom["zoomed"]["x"].as_f64().unwrap() + 1.0,
        "a drag to the left pans the view right: {zoom}"
    );
    assert!((w("fit") - w("before")).abs() < 0.01, "{zoom}");
    let tablet = find("tablet");
    assert_eq!(
        tablet["overflow"], false,
        "nothing wider than a tablet: {tablet}"
    );
    assert!(tablet["map_width"].as_f64().unwrap() > 600.0, "{tablet}");
    let done = find("done");
    assert_eq!(
        done["errors"].as_array().unwrap().len(),
        0,
        "console errors: {done}"
    );
    assert!(shot.exists() && std::fs::metadata(&shot).unwrap().len() > 10_000);
    drop(_reaper);
    let log = log.join().unwrap();
    assert!(
        log.iter().any(|l| l.contains("starting it again")),
        "sim says it restarted the agent"
    );
}

/// The verdict in the browser: `sim --http --http-stay` of field-trial-small in virtual time
/// (done in a second); once it has ended, the page reads `mission ... complete: execution
/// valid` (green), both agents `done` (not down), the picture's title as page text of at least
/// 14 px, the labels of the two vehicles standing together apart, the docked UAV drawn where its UGV is (the
/// UGV moved 3 m on the page), and no console error; its screenshot is docs/img/web-verdict.png's
/// source.
#[test]
fn the_page_shows_a_completed_missions_verdict() {
    let browser = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/browser");
    if !common::browser_ready(&browser) {
        return;
    }
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("web-verdict");
    std::fs::create_dir_all(&out).unwrap();
    let shot = out.join("verdict.png");
    let mut sim = Command::new(env!("CARGO_BIN_EXE_agcvg-planner"))
        .arg("sim")
        .arg(scenario("field-trial-small"))
        .args(["--progress", "off", "--http", "127.0.0.1:0", "--http-stay"])
        .args(["--fleet", "webverdict"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(sim.stderr.take().unwrap()).lines();
    let (mut url, mut stays) = (None, false);
    while !stays {
        let line = lines.next().expect("sim output").unwrap();
        if let Some(rest) = line.strip_prefix("web view: ") {
            url = Some(rest.to_string());
        }
        stays = line.contains("stays up");
    }
    std::thread::spawn(move || lines.map_while(Result::ok).for_each(drop));
    let mut reaper = Reaper(vec![sim]);
    let out = Command::new("node")
        .current_dir(&browser)
        .arg("verdict.mjs")
        .arg(url.unwrap())
        .arg(&shot)
        .output()
        .unwrap();
    let said: serde_json::Value =
        serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {out:?}"));
    assert!(out.status.success(), "{said}");
    assert_eq!(said["class"], "ok", "{said}");
    assert!(
        said["text"]
            .as_str()
            .unwrap()
            .starts_with("mission field-trial-small complete: execution valid"),
        "{said}"
    );
    assert_eq!(
        said["badges"],
        serde_json::json!(["done", "done"]),
        "{said}"
    );
    let legible = &said["legible"];
    assert!(
        legible["title"]
            .as_str()
            .is_some_and(|t| t.starts_with("field-trial-small")),
        "the picture's title is page text: {said}"
    );
    assert!(legible["title_px"].as_f64().unwrap() >= 14.0, "{said}");
    assert_eq!(legible["labels"], 2, "{said}");
    assert_eq!(
        legible["overlap"], false,
        "the labels of two vehicles together: {said}"
    );
    let docked = &said["docked"];
    assert_eq!(docked["mode"], "docked", "{said}");
    assert_eq!(
        docked["drawn_x"], docked["ugv_x"],
        "drawn on its UGV: {said}"
    );
    assert_ne!(docked["drawn_x"], docked["uav_x"], "{said}");
    assert_eq!(said["errors"].as_array().unwrap().len(), 0, "{said}");
    assert!(std::fs::metadata(&shot).unwrap().len() > 10_000);
    common::signal(reaper.0[0].id(), "-TERM");
    let st = common::wait_within(&mut reaper.0[0], Duration::from_secs(30), "sim");
    assert!(st.success(), "{st}");
}
