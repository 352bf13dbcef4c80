//! The record is never worse than what arrived: a damaged onboard journal, with the real
//! binaries on loopback.

mod common;

use agcvg_shared::Plan;
use common::{
    agent_cmd, dir, forget_journals, journal_path, scenario, serve_with_log, wait_within, Reaper,
};
use std::process::Stdio;
use std::time::Duration;

/// The UGV's agent killed 3 s into a `scaled:10` mission (about 30 s of mission time, the UAV
/// on board), its journal then cut to half and
/// patched with 333 bytes of junk (a card that lost power mid-write, then garbage), the agent
/// started again on it: the agent keeps the journal's trusted part (the frame that fails its
/// checksum ends it) and resumes from the store's state, which is further on; the journal it
/// serves then lacks the points between the cut and the restart, which the service received
/// live. The service does not merge it over them, says so in its log and in the record's
/// provenance, and the record, from what came in live, is valid.
#[test]
fn a_damaged_journal_is_not_merged_over_what_came_in_live() {
    const FLEET: &str = "damagedjournal";
    forget_journals(FLEET, &["uav1", "ugv1"]);
    let d = dir(FLEET);
    let record = d.join("executed.json");
    let sc = scenario("field-trial-small");
    let (s, locator, tail) =
        // Planned with 8 s of battery in reserve: without one, the first sortie uses the
        // battery to its last second, and the UGV's downtime (0.3-0.6 s of mission time) with
        // the decision lag at the landing on a loaded machine (2.7 s once) made the record
        // honestly invalid, which is not what this test is about.
        serve_with_log(
            &sc,
            FLEET,
            "tcp/127.0.0.1:0",
            &record,
            &["--state", "none", "--reserve", "8"],
        );
    let mut reaper = Reaper(vec![s]);
    let start = |v: &str, run: u32| {
        agent_cmd(&locator, FLEET, v, "scaled:10")
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(d.join(format!("{v}-{run}.log"))).unwrap())
            .spawn()
            .unwrap()
    };
    reaper.0.push(start("ugv1", 1));
    reaper.0.push(start("uav1", 1));
    std::thread::sleep(Duration::from_secs(3));
    reaper.0[1].kill().unwrap();
    let _ = reaper.0[1].wait();
    let path = journal_path(FLEET, "ugv1");
    let whole = std::fs::read(&path).unwrap();
    let mut damaged = whole[..whole.len() / 2].to_vec();
    damaged.extend((0..333u32).map(|i| (i * 37 % 251) as u8));
    std::fs::write(&path, &damaged).unwrap();
    reaper.0[1] = start("ugv1", 2);
    let st = wait_within(&mut reaper.0[0], Duration::from_secs(120), "serve");
    let out = tail.join().unwrap();
    let ugv_log = std::fs::read_to_string(d.join("ugv1-2.log")).unwrap();
    assert_eq!(
        st.code(),
        Some(0),
        "{out}\n--- ugv1 after the restart:\n{ugv_log}"
    );
    assert!(out.contains("not merged"), "{out}");
    let exec: Plan = serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    let world = agcvg_planner::World::load(&sc).unwrap();
    let r = agcvg_planner::validate(&exec, &world, agcvg_planner::ValidateOptions::default());
    assert!(r.is_valid(), "{:?}", r.violations);
    let ugv = exec
        .provenance
        .iter()
        .find(|p| p.vehicle == "ugv1")
        .expect("the UGV's provenance");
    assert!(
        !ugv.journals_refused.is_empty() && ugv.live_points > 0,
        "{ugv:?}"
    );
    assert!(ugv.journals_refused[0].contains("reported live"), "{ugv:?}");
    let uav = exec
        .provenance
        .iter()
        .find(|p| p.vehicle == "uav1")
        .unwrap();
    assert!(uav.journals_refused.is_empty(), "{uav:?}");
    dump_reads_the_journals(&journal_path(FLEET, "uav1"), &path, &d);
}

/// `journal dump` on what that run left: the UAV's journal whole, every state of the mission in
/// order and its mission time never going back; the restarted UGV's journal the same, its
/// damaged part set aside (which is not a journal); a copy of the UAV's with a byte flipped:
/// the frames before the damage, and exit 1.
fn dump_reads_the_journals(uav: &std::path::Path, ugv: &std::path::Path, d: &std::path::Path) {
    let dump = |path: &std::path::Path| {
        let out = common::planner()
            .args(["journal", "dump", "--json"])
            .arg(path)
            .output()
            .unwrap();
        let doc: serde_json::Value =
            serde_json::from_slice(&out.stdout).unwrap_or(serde_json::Value::Null);
        (
            out.status.code(),
            doc,
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    for path in [uav, ugv] {
        let (code, doc, err) = dump(path);
        assert_eq!(code, Some(0), "{err}");
        assert_eq!(doc["end"]["kind"], "whole", "{err}");
        assert_eq!(doc["time_reversals"], serde_json::json!([]), "{err}");
        let frames = doc["frames"].as_array().unwrap();
        assert!(frames.len() > 3, "{err}");
        let ts: Vec<f64> = frames
            .iter()
            .map(|f| f["state"]["t"].as_f64().unwrap())
            .collect();
        assert!(ts.windows(2).all(|w| w[1] >= w[0]), "{ts:?}");
        assert!(frames
            .iter()
            .all(|f| f["state"]["mission"] == "field-trial-small" && f["wall_ms"].is_u64()));
        assert_eq!(frames.last().unwrap()["state"]["phase"], "Done", "{err}");
    }
    let aside = std::fs::read_dir(ugv.parent().unwrap())
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| {
            let name = p.file_name().unwrap().to_string_lossy();
            name.starts_with(&*ugv.file_name().unwrap().to_string_lossy())
                && name.ends_with(".damaged")
        })
        .expect("the damaged part set aside");
    let (code, _, err) = dump(&aside);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("not an agcvg journal"), "{err}");
    let mut bytes = std::fs::read(uav).unwrap();
    let at = bytes.len() / 2;
    bytes[at] ^= 0x55;
    let copy = d.join("uav1-flipped.journal");
    std::fs::write(&copy, &bytes).unwrap();
    let (code, doc, err) = dump(&copy);
    assert_eq!(code, Some(1), "{err}");
    assert_eq!(doc["end"]["kind"], "checksum", "{err}");
    let kept = doc["frames"].as_array().unwrap().len();
    assert!(
        kept > 0 && doc["trusted"].as_u64().unwrap() <= at as u64,
        "{err}"
    );
    assert!(
        err.contains("fails its checksum") && err.contains("damaged after"),
        "{err}"
    );
    // The table: a header and a line per state kept.
    let out = common::planner()
        .args(["journal", "dump"])
        .arg(&copy)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.starts_with(" frame") && text.lines().count() == kept + 1,
        "{text}"
    );
}
