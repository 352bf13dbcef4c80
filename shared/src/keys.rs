//! Key expressions of the fleet runtime (docs/runtime.md). Every id is one chunk: non-empty,
//! without `/`, wildcards (`*`, `$`), `#`, `?` or `@`.

/// Why an id cannot be a key chunk.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("`{id}` cannot be a key chunk ({why})")]
pub struct BadId {
    /// The id.
    pub id: String,
    /// What is wrong with it.
    pub why: &'static str,
}

/// Checks that `id` can stand as one chunk of a key expression.
pub fn check_id(id: &str) -> Result<&str, BadId> {
    let why = if id.is_empty() {
        Some("empty")
    } else if id.contains('/') {
        Some("contains '/'")
    } else if id.contains(['*', '$', '#', '?', '@']) {
        Some("contains one of * $ # ? @")
    } else if id.chars().any(char::is_whitespace) {
        Some("contains white space")
    } else {
        None
    };
    match why {
        Some(why) => Err(BadId { id: id.into(), why }),
        None => Ok(id),
    }
}

/// `agcvg/<fleet>/mission/<mission>/plan`: the whole plan (JSON).
pub fn plan(fleet: &str, mission: &str) -> String {
    format!("agcvg/{fleet}/mission/{mission}/plan")
}

/// `agcvg/<fleet>/mission/<mission>/segment/<vehicle>/<seq>`.
pub fn segment(fleet: &str, mission: &str, vehicle: &str, seq: u32) -> String {
    format!("agcvg/{fleet}/mission/{mission}/segment/{vehicle}/{seq}")
}

/// `agcvg/<fleet>/mission/<mission>/vehicles`: the mission's vehicle ids, comma-separated
/// (`text/plain`), so an agent for a vehicle no mission names can say so; the access control
/// lets every vehicle read these and nothing else of another vehicle's mission.
pub fn roster(fleet: &str, mission: &str) -> String {
    format!("agcvg/{fleet}/mission/{mission}/vehicles")
}

/// Every mission's [`roster`].
pub fn rosters(fleet: &str) -> String {
    format!("agcvg/{fleet}/mission/*/vehicles")
}

/// Every segment of `vehicle` in `mission` (the key of [`segment`] with any seq).
pub fn segments_in(fleet: &str, mission: &str, vehicle: &str) -> String {
    format!("agcvg/{fleet}/mission/{mission}/segment/{vehicle}/*")
}

/// `agcvg/<fleet>/json/mission/<mission>/segment/<vehicle>/<seq>`: the same segment as JSON
/// (schema `docs/schemas/segment.v4.json`), answered by the planner service's store for tools.
pub fn json_segment(fleet: &str, mission: &str, vehicle: &str, seq: u32) -> String {
    format!("agcvg/{fleet}/json/mission/{mission}/segment/{vehicle}/{seq}")
}

/// Every segment of `vehicle` in any mission of the fleet.
pub fn segments_of(fleet: &str, vehicle: &str) -> String {
    format!("agcvg/{fleet}/mission/*/segment/{vehicle}/*")
}

/// Everything of a mission (the planner's storage answers it).
pub fn mission_all(fleet: &str, mission: &str) -> String {
    format!("agcvg/{fleet}/mission/{mission}/**")
}

/// Everything of every mission of a fleet.
pub fn missions_all(fleet: &str) -> String {
    format!("agcvg/{fleet}/mission/**")
}

/// `agcvg/<fleet>/vehicle/<vehicle>/state`: progress, published by the agent.
pub fn state(fleet: &str, vehicle: &str) -> String {
    format!("agcvg/{fleet}/vehicle/{vehicle}/state")
}

/// The state of every vehicle of the fleet.
pub fn states(fleet: &str) -> String {
    format!("agcvg/{fleet}/vehicle/*/state")
}

/// `agcvg/<fleet>/json/vehicle/<vehicle>/state`: the vehicle's last state as JSON (schema
/// `docs/schemas/state.v8.json`), republished by the planner service for dashboards.
pub fn json_state(fleet: &str, vehicle: &str) -> String {
    format!("agcvg/{fleet}/json/vehicle/{vehicle}/state")
}

/// Everything the planner service republishes as JSON.
pub fn json_all(fleet: &str) -> String {
    format!("agcvg/{fleet}/json/**")
}

/// `agcvg/<fleet>/vehicle/<vehicle>/rendezvous`: the agent's queryable.
pub fn rendezvous(fleet: &str, vehicle: &str) -> String {
    format!("agcvg/{fleet}/vehicle/{vehicle}/rendezvous")
}

/// `agcvg/<fleet>/vehicle/<vehicle>/command`: the agent's queryable for the operator's
/// commands (`Command`, answered with a `CommandReply`).
pub fn command(fleet: &str, vehicle: &str) -> String {
    format!("agcvg/{fleet}/vehicle/{vehicle}/command")
}

/// `agcvg/<fleet>/vehicle/<vehicle>/journal`: the agent's queryable serving its onboard
/// journal (every state it published in the mission, in order, one reply each).
pub fn journal(fleet: &str, vehicle: &str) -> String {
    format!("agcvg/{fleet}/vehicle/{vehicle}/journal")
}

/// `agcvg/<fleet>/alive/<id>`: liveliness token.
pub fn alive(fleet: &str, id: &str) -> String {
    format!("agcvg/{fleet}/alive/{id}")
}

/// Every liveliness token of the fleet.
pub fn alive_all(fleet: &str) -> String {
    format!("agcvg/{fleet}/alive/*")
}

/// `agcvg/<fleet>/seen/<vehicle>`: the planner service's liveliness token saying it sees
/// `vehicle`'s agent (its `alive` token) up. An agent whose direct link to its peer is cut sees
/// the peer's own token no longer, but still this one, through the ground station.
pub fn seen(fleet: &str, vehicle: &str) -> String {
    format!("agcvg/{fleet}/seen/{vehicle}")
}

/// The vehicle id in a `.../vehicle/<vehicle>/...` or `.../segment/<vehicle>/<seq>` key.
pub fn vehicle_of(key: &str) -> Option<&str> {
    let parts: Vec<&str> = key.split('/').collect();
    parts
        .iter()
        .position(|p| *p == "vehicle" || *p == "segment")
        .and_then(|i| parts.get(i + 1).copied())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_with_separators_or_wildcards_are_refused() {
        assert!(check_id("uav1").is_ok());
        for bad in ["", "a/b", "a*", "@x", "a b", "x$"] {
            assert!(check_id(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn keys_follow_the_design_table() {
        assert_eq!(
            segment("f", "m", "uav1", 3),
            "agcvg/f/mission/m/segment/uav1/3"
        );
        assert_eq!(state("f", "ugv1"), "agcvg/f/vehicle/ugv1/state");
        assert_eq!(vehicle_of("agcvg/f/vehicle/ugv1/state"), Some("ugv1"));
        assert_eq!(vehicle_of("agcvg/f/mission/m/segment/uav1/3"), Some("uav1"));
    }
}
