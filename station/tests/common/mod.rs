//! What the process tests share: the binaries, a reaper that kills what a failed test leaves
//! running, an agent process, `serve` with the locator it reports, a zenoh client session of
//! the test's own, and whether python3 has the tools a test runs.

#![allow(dead_code)]

pub mod fleet;
pub mod proxy;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

/// The agent binary (built into the same target folder as this crate's binary).
pub fn agent_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_agcvg-planner")).with_file_name("agcvg-agent")
}

/// The planner binary (`agcvg-planner`) as a command.
pub fn planner() -> Command {
    Command::new(env!("CARGO_BIN_EXE_agcvg-planner"))
}

/// A shipped scenario file.
pub fn scenario(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../scenarios/{name}/scenario.toml"))
}

/// Kills and reaps every child on drop.
pub struct Reaper(pub Vec<Child>);
impl Drop for Reaper {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// An agent process in virtual time with a 60 s patience, its output discarded.
pub fn agent(locator: &str, fleet: &str, vehicle: &str) -> Child {
    agent_cmd(locator, fleet, vehicle, "virtual")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("agcvg-agent")
}

/// The command of an agent process on `clock` with a 60 s patience.
pub fn agent_cmd(locator: &str, fleet: &str, vehicle: &str, clock: &str) -> Command {
    let mut c = Command::new(agent_bin());
    // Plain loopback TCP, as the tests ask (a secure test adds its vehicle's --config, which
    // then speaks mutual TLS).
    c.arg("--insecure");
    c.args([
        "--fleet",
        fleet,
        "--vehicle",
        vehicle,
        "--clock",
        clock,
        "--patience",
        "60",
        "--connect",
        locator,
    ]);
    // A journal of the test's own (a restarted agent, given the same flags, appends to it).
    c.arg("--journal").arg(journal_path(fleet, vehicle));
    c
}

/// The execution the onboard journals of `fleet`'s agents (as [`agent_cmd`] keeps them) hold
/// for the shipped scenario `name`, planned as `serve` plans it, and checked: both vehicles
/// said they are done, every track starts at t = 0, every rendezvous is there, and the record
/// validates.
pub fn check_journals(fleet: &str, name: &str) {
    check_journals_at(name, |v| journal_path(fleet, v));
}

/// [`check_journals`] with each vehicle's journal where `journal` says.
pub fn check_journals_at(name: &str, journal: impl Fn(&str) -> PathBuf) {
    let (world, plan) = agcvg_station::plan_mission(
        &scenario(name),
        None,
        agcvg_planner::Method::Agcvg,
        &agcvg_planner::PlanOptions::default(),
    )
    .unwrap();
    let mut rec = agcvg_station::Recorder::new(&plan);
    for v in &plan.vehicles {
        let states = agcvg_agent::journal::Journal::read(&journal(&v.id)).unwrap();
        let of_mission: Vec<_> = states
            .into_iter()
            .filter(|s| s.mission == world.file.name)
            .collect();
        // What a vehicle says of its mission time never goes back (docs/runtime.md), across
        // its agent's restarts too.
        let back: Vec<(f64, f64)> = of_mission
            .windows(2)
            .filter(|w| w[1].t < w[0].t)
            .map(|w| (w[0].t, w[1].t))
            .collect();
        assert!(
            back.is_empty(),
            "{}: mission time goes back: {back:?}",
            v.id
        );
        rec.rebuild(&v.id, &of_mission);
    }
    assert!(rec.complete(), "every vehicle said it is done");
    let exec = rec.execution(&world, &plan);
    for v in &exec.vehicles {
        assert_eq!(v.track.first().map(|p| p.t), Some(0.0), "{}", v.id);
    }
    assert_eq!(exec.rendezvous.len(), plan.rendezvous.len());
    let report = agcvg_planner::validate(&exec, &world, agcvg_planner::ValidateOptions::default());
    assert!(report.is_valid(), "{:?}", report.violations);
}

/// The onboard journal [`agent_cmd`] gives `vehicle` of `fleet`.
pub fn journal_path(fleet: &str, vehicle: &str) -> PathBuf {
    std::env::temp_dir()
        .join(format!("agcvg-test-journals-{}", std::process::id()))
        .join(format!("{fleet}-{vehicle}.journal"))
}

/// Removes the journals [`agent_cmd`] gives `vehicles` of `fleet` (a run from the mission's
/// beginning).
pub fn forget_journals(fleet: &str, vehicles: &[&str]) {
    for v in vehicles {
        let _ = std::fs::remove_file(journal_path(fleet, v));
    }
}

/// Sends signal `sig` (`-TERM`, `-STOP`, ...) to process `pid` with `kill`, which must succeed.
pub fn signal(pid: u32, sig: &str) {
    let st = Command::new("kill")
        .args([sig, &pid.to_string()])
        .status()
        .expect("kill");
    assert!(st.success(), "kill {sig} {pid}: {st}");
}

/// `serve --exit-when-done` of `scenario` listening on `listen`, recording to `record`, with
/// `extra` flags; returns the child and the loopback locator it says it listens on.
pub fn serve(
    scenario: &Path,
    fleet: &str,
    listen: &str,
    record: &Path,
    extra: &[&str],
) -> (Child, String) {
    let (child, locator, _) = serve_with_log(scenario, fleet, listen, record, extra);
    (child, locator)
}

/// As [`serve`], with the rest of its standard error (collected until it exits).
pub fn serve_with_log(
    scenario: &Path,
    fleet: &str,
    listen: &str,
    record: &Path,
    extra: &[&str],
) -> (Child, String, std::thread::JoinHandle<String>) {
    serve_via(&[], scenario, fleet, listen, record, extra)
}

/// As [`serve_with_log`], run by the command `via` (a wrapper that execs its last arguments,
/// such as `unshare ... sh -c '...; exec "$@"'`); `via` empty runs it directly.
pub fn serve_via(
    via: &[&str],
    scenario: &Path,
    fleet: &str,
    listen: &str,
    record: &Path,
    extra: &[&str],
) -> (Child, String, std::thread::JoinHandle<String>) {
    let bin = env!("CARGO_BIN_EXE_agcvg-planner");
    let mut cmd = match via.split_first() {
        Some((first, rest)) => {
            let mut c = Command::new(first);
            c.args(rest).arg(bin);
            c
        }
        None => Command::new(bin),
    };
    let mut serve = cmd
        .arg("serve")
        .arg("--mission")
        .arg(scenario)
        .args([
            "--fleet",
            fleet,
            "--listen",
            listen,
            "--exit-when-done",
            "--record",
        ])
        .arg(record)
        // Plain loopback TCP unless the test gives a configuration (a secure fleet's).
        .args((!extra.contains(&"--config")).then_some("--insecure"))
        .args(extra)
        .stderr(Stdio::piped())
        .spawn()
        .expect("agcvg-planner serve");
    let stderr = serve.stderr.take().unwrap();
    // The service says where it listens.
    let mut lines = BufReader::new(stderr).lines();
    let locator = loop {
        let line = lines.next().expect("service output").unwrap();
        if let Some(rest) = line.strip_prefix("planner service listening on ") {
            break rest
                .split(", ")
                .find(|l| l.starts_with("tcp/127.0.0.1:") || l.starts_with("quic/127.0.0.1:"))
                .expect("a loopback locator")
                .to_string();
        }
    };
    let rest =
        std::thread::spawn(move || lines.map_while(Result::ok).collect::<Vec<_>>().join("\n"));
    (serve, locator, rest)
}

/// A multi-thread runtime for a test's own zenoh session (zenoh refuses `current_thread`).
pub fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap()
}

/// A zenoh client session connected to `locator`, as any tool of the field would open one.
pub async fn client(locator: &str) -> zenoh::Session {
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", "\"client\"").unwrap();
    c.insert_json5("connect/endpoints", &format!("[\"{locator}\"]"))
        .unwrap();
    c.insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    zenoh::open(c).await.unwrap()
}

/// Whether python3 imports every one of `modules`. The CI machine installs them and sets
/// `AGCVG_REQUIRE_PYTHON_TOOLS`, so there their absence is a failure, not a skip.
pub fn python_has(modules: &[&str]) -> bool {
    let has = Command::new("python3")
        .args(["-c", &format!("import {}", modules.join(", "))])
        .output()
        .is_ok_and(|o| o.status.success());
    if !has {
        assert!(
            std::env::var_os("AGCVG_REQUIRE_PYTHON_TOOLS").is_none(),
            "python3 cannot import {modules:?}, and AGCVG_REQUIRE_PYTHON_TOOLS says it must"
        );
        eprintln!("python3 cannot import {modules:?}: skipped");
    }
    has
}

/// Runs `cmd` (a command that prints a JSON report with `--json`), asserts it succeeded, and
/// returns the report and the standard error. A failure shows stderr's last 80 lines (under
/// load zenoh's warnings run to megabytes: the end says what failed), without the service's
/// "marked partial" line for each mission it stopped before its end (300 of them hid why it
/// stopped).
pub fn json_report(cmd: &mut Command) -> (serde_json::Value, String) {
    let out = cmd.output().expect("the command runs");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let lines: Vec<&str> = stderr
        .lines()
        .filter(|l| !l.contains("marked partial"))
        .collect();
    let tail = lines[lines.len().saturating_sub(80)..].join("\n");
    assert!(out.status.success(), "{cmd:?} failed:\n{tail}");
    let report = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{cmd:?}: no JSON report ({e}):\n{tail}"));
    (report, stderr)
}

/// A free loopback TCP port, below the ephemeral range (`agcvg_station::ports`).
pub fn free_port() -> u16 {
    agcvg_station::ports::loopback_port().unwrap()
}

/// [`agent_cmd`] for one vehicle of a team with the team link (docs/runtime.md): a zenoh peer,
/// `ugv1` listening on `team`, any other vehicle connecting to it; its journal emptied first,
/// its standard error in `dir/<vehicle>.log`, on `clock`. The caller adds its own flags and
/// spawns.
pub fn team_agent(
    via: &str,
    fleet: &str,
    vehicle: &str,
    team: &str,
    dir: &Path,
    clock: &str,
) -> Command {
    let _ = std::fs::remove_file(journal_path(fleet, vehicle));
    let flag = if vehicle == "ugv1" {
        "--listen"
    } else {
        "--connect"
    };
    let mut c = agent_cmd(via, fleet, vehicle, clock);
    c.args(["--mode", "peer", flag, team])
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(dir.join(format!("{vehicle}.log"))).unwrap());
    c
}

/// Lets a scaled:20 mission (about 20 s of wall time) run 4 s, then SIGKILLs `serve`.
pub fn kill_mid_mission(serve: &mut Child) {
    std::thread::sleep(std::time::Duration::from_secs(4));
    assert!(
        serve.try_wait().unwrap().is_none(),
        "the mission lasts longer than 4 s"
    );
    serve.kill().unwrap();
    serve.wait().unwrap();
}

/// Waits (at most 90 s) for each agent `(child, vehicle)` to end: it must exit 0 having said
/// "mission complete" (its log from `dir/<vehicle>.log` otherwise).
pub fn agents_complete(agents: &mut [Child], vehicles: &[&str], dir: &Path) {
    for (c, v) in agents.iter_mut().zip(vehicles) {
        let log = || std::fs::read_to_string(dir.join(format!("{v}.log"))).unwrap_or_default();
        let start = std::time::Instant::now();
        let st = loop {
            if let Some(st) = c.try_wait().unwrap() {
                break st;
            }
            assert!(
                start.elapsed() < std::time::Duration::from_secs(90),
                "{v} still running after 90 s: {}",
                log()
            );
            std::thread::sleep(std::time::Duration::from_millis(50));
        };
        assert!(st.success(), "{v}: {st}: {}", log());
        assert!(log().contains("mission complete"), "{v}: {}", log());
    }
}

/// A process's resident memory, KiB (Linux; 0 when it cannot be read).
pub fn rss_kib(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
        .unwrap_or(0)
}

/// Into a scaled:20 or scaled:10 mission (3 s), then 0.3 s into the next sortie of `uav` of `fleet` (its
/// journal, as [`agent_cmd`] keeps it, says when it takes off; within 20 s).
pub fn into_a_sortie(fleet: &str, uav: &str) {
    use std::time::{Duration, Instant};
    std::thread::sleep(Duration::from_secs(3));
    let journal = journal_path(fleet, uav);
    let read = || agcvg_agent::journal::Journal::read(&journal).unwrap_or_default();
    let seen = read().len();
    let start = Instant::now();
    while !read()
        .get(seen..)
        .is_some_and(|s| s.iter().any(|st| st.mode == agcvg_shared::Mode::Takeoff))
    {
        assert!(start.elapsed() < Duration::from_secs(20), "no take-off");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
}

/// A folder of the test's own under the target's temporary folder, emptied.
pub fn dir(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Waits for a child to end within `limit`, then returns its status.
pub fn wait_within(
    c: &mut Child,
    limit: std::time::Duration,
    what: &str,
) -> std::process::ExitStatus {
    let start = std::time::Instant::now();
    loop {
        if let Some(s) = c.try_wait().unwrap() {
            return s;
        }
        assert!(
            start.elapsed() < limit,
            "{what} still running after {limit:?}"
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
}

/// Checks each `(schema file under docs/schemas/, document)` with Python's `jsonschema`
/// (Draft 2020-12, the schemas' own): `None` where python3 has no jsonschema (a skip, unless
/// `AGCVG_REQUIRE_PYTHON_TOOLS`), else the errors, one line each, naming the document.
pub fn jsonschema_errors(docs: &[(&str, serde_json::Value)]) -> Option<Vec<String>> {
    if !python_has(&["jsonschema"]) {
        return None;
    }
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../docs/schemas");
    let input: Vec<serde_json::Value> = docs
        .iter()
        .map(|(schema, doc)| serde_json::json!([root.join(schema), doc]))
        .collect();
    const CHECK: &str = r#"
import json, sys, jsonschema
for k, (schema, doc) in enumerate(json.load(sys.stdin)):
    v = jsonschema.Draft202012Validator(json.load(open(schema)))
    v.check_schema(v.schema)
    for e in v.iter_errors(doc):
        print(f"document {k} ({schema.split('/')[-1]}): at {list(e.absolute_path)}: {e.message[:300]}")
"#;
    let mut child = Command::new("python3")
        .args(["-c", CHECK])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python3");
    use std::io::Write;
    child
        .stdin
        .take()
        .unwrap()
        .write_all(serde_json::to_string(&input).unwrap().as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "the schema check failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .map(String::from)
            .collect(),
    )
}

/// A plain HTTP/1.1 GET: status and body.
pub fn http_get(addr: &str, path: &str) -> (u16, String) {
    use std::io::{Read, Write};
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(std::time::Duration::from_secs(10)))
        .unwrap();
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut text = String::new();
    s.read_to_string(&mut text).unwrap();
    let (head, body) = text.split_once("\r\n\r\n").expect("an HTTP response");
    let status = head.split(' ').nth(1).unwrap().parse().unwrap();
    (status, body.to_string())
}

pub fn http_get_json(addr: &str, path: &str) -> serde_json::Value {
    let (status, body) = http_get(addr, path);
    assert_eq!(status, 200, "{path}: {body}");
    serde_json::from_str(&body).unwrap_or_else(|e| panic!("{path}: {e}: {body}"))
}

/// Whether the browser tests can run here (Chromium, node and playwright-core in `dir`);
/// without them a test is skipped with a note, unless `AGCVG_REQUIRE_BROWSER` says it must run.
pub fn browser_ready(dir: &Path) -> bool {
    let chromium = std::env::var_os("CHROMIUM")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/usr/bin/chromium"));
    let node = Command::new("node")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    let ready = chromium.exists() && node && dir.join("node_modules/playwright-core").exists();
    if !ready {
        assert!(
            std::env::var_os("AGCVG_REQUIRE_BROWSER").is_none(),
            "no Chromium, node or playwright-core (npm ci --prefix station/tests/browser), and AGCVG_REQUIRE_BROWSER says the browser test must run"
        );
        eprintln!("no Chromium, node or playwright-core: browser test skipped");
    }
    ready
}

/// The states `v`'s agent (of `fleet`) has journalled so far.
pub fn journal(fleet: &str, v: &str) -> Vec<agcvg_shared::VehicleState> {
    agcvg_agent::journal::Journal::read(&journal_path(fleet, v)).unwrap_or_default()
}

/// Waits (at most `limit`) until `what` holds, polling every 20 ms.
pub fn wait_until(limit: std::time::Duration, why: &str, mut what: impl FnMut() -> bool) {
    let start = std::time::Instant::now();
    while !what() {
        assert!(start.elapsed() < limit, "{why}: not within {limit:?}");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}
