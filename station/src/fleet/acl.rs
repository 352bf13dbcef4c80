//! The access control of a fleet's router and of a team link's listener: default deny, the
//! ground station may do anything under the fleet's keys, each vehicle only what its part needs.

use super::GROUND_STATION;
use serde_json::{json, Value};

/// Every message type zenoh's access control knows.
const ALL: [&str; 9] = [
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "reply",
    "declare_queryable",
    "liveliness_token",
    "liveliness_query",
    "declare_liveliness_subscriber",
];

/// The access control of the ground station's router: `default_permission: deny`; the ground
/// station (by its certificate's common name) may do anything under `agcvg/<fleet>/`; vehicle
/// V (by its common name) may put only its own state, declare only its own rendezvous (and
/// journal) queryable and reply there, hold only its own liveliness token, take in its own
/// segments, read its own stored state, and query its team peers' rendezvous, states and
/// segments; everything the router sends V is limited to the same keys.
pub fn acl(fleet: &str, teams: &[Vec<String>]) -> Value {
    let k = |rest: String| format!("agcvg/{fleet}/{rest}");
    let mut rules = vec![json!({
        "id": "ground-station",
        "messages": ALL,
        "flows": ["ingress", "egress"],
        "permission": "allow",
        "key_exprs": [k("**".into())],
    })];
    let mut subjects = vec![json!({
        "id": "ground-station",
        "cert_common_names": [GROUND_STATION],
    })];
    let mut policies = vec![json!({
        "id": "ground-station",
        "rules": ["ground-station"],
        "subjects": ["ground-station"],
    })];
    for team in teams {
        for v in team {
            let peers: Vec<&String> = team.iter().filter(|p| *p != v).collect();
            let own_segments = k(format!("mission/*/segment/{v}/*"));
            let own_state = k(format!("vehicle/{v}/state"));
            // The operator's commands too: only the ground station may query them.
            let own_answers = vec![
                k(format!("vehicle/{v}/rendezvous")),
                k(format!("vehicle/{v}/journal")),
                k(format!("vehicle/{v}/command")),
            ];
            let mut alive = vec![k(format!("alive/{v}")), k("alive/planner".into())];
            let mut peer_states = Vec::new();
            // Every mission's roster too: an agent for a vehicle no mission names says so.
            let mut asked = vec![
                own_segments.clone(),
                own_state.clone(),
                k("mission/*/vehicles".into()),
            ];
            for p in &peers {
                alive.push(k(format!("alive/{p}")));
                alive.push(k(format!("seen/{p}")));
                peer_states.push(k(format!("vehicle/{p}/state")));
                asked.push(k(format!("mission/*/segment/{p}/*")));
                asked.push(k(format!("vehicle/{p}/state")));
                asked.push(k(format!("vehicle/{p}/rendezvous")));
                asked.push(k(format!("vehicle/{p}/journal")));
            }
            let mut subscribed = vec![own_segments.clone()];
            subscribed.extend(peer_states.iter().cloned());
            let mut delivered = vec![own_segments.clone()];
            delivered.extend(peer_states.iter().cloned());
            let mut replied = asked.clone();
            replied.extend(alive.iter().cloned());
            let groups: Vec<(&str, Vec<&str>, &str, Vec<String>)> = vec![
                ("put", vec!["put"], "ingress", vec![own_state.clone()]),
                (
                    "subscribe",
                    vec!["declare_subscriber"],
                    "ingress",
                    subscribed,
                ),
                ("query", vec!["query"], "ingress", asked.clone()),
                (
                    "answer",
                    vec!["declare_queryable", "reply"],
                    "ingress",
                    own_answers.clone(),
                ),
                (
                    "token",
                    vec!["liveliness_token"],
                    "ingress",
                    vec![k(format!("alive/{v}"))],
                ),
                (
                    "watch",
                    vec!["liveliness_query", "declare_liveliness_subscriber"],
                    "ingress",
                    alive.clone(),
                ),
                ("deliver", vec!["put"], "egress", delivered),
                ("replies", vec!["reply"], "egress", replied),
                (
                    "subscribers",
                    vec!["declare_subscriber"],
                    "egress",
                    vec![own_state.clone()],
                ),
                ("queryables", vec!["declare_queryable"], "egress", asked),
                ("queries", vec!["query"], "egress", own_answers),
                ("tokens", vec!["liveliness_token"], "egress", alive),
            ];
            let mut ids = Vec::new();
            for (name, messages, flow, keys) in groups {
                let id = format!("{v}-{name}");
                rules.push(json!({
                    "id": id,
                    "messages": messages,
                    "flows": [flow],
                    "permission": "allow",
                    "key_exprs": keys,
                }));
                ids.push(id);
            }
            subjects.push(json!({ "id": v, "cert_common_names": [v] }));
            policies.push(json!({ "id": v, "rules": ids, "subjects": [v] }));
        }
    }
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_vehicle_may_only_put_its_own_state() {
        let acl = acl("f1", &[vec!["uav1".into(), "ugv1".into()]]);
        assert_eq!(acl["default_permission"], "deny");
        let rule = acl["rules"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["id"] == "uav1-put")
            .unwrap();
        assert_eq!(rule["key_exprs"], json!(["agcvg/f1/vehicle/uav1/state"]));
        assert_eq!(rule["flows"], json!(["ingress"]));
    }
}
