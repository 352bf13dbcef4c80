//! What the runtime benchmarks share: the agents' own session configuration, the loopback
//! locator a router listens on, and a UGV's rendezvous queryable answering every query with a
//! fixed reply.

use agcvg_shared::{encode, keys, Ask, Message, RendezvousReply};

/// The agents' own session configuration (no scouting).
pub fn config(mode: &str, listen: Option<&str>, connect: Option<&str>) -> zenoh::Config {
    let e = agcvg_agent::Endpoints {
        mode: mode.into(),
        connect: connect.into_iter().map(String::from).collect(),
        listen: listen.into_iter().map(String::from).collect(),
    };
    agcvg_agent::zenoh_config(&e, None).unwrap()
}

/// The loopback locator (`tcp/` or `quic/`) `router` listens on.
pub async fn loopback_locator(router: &zenoh::Session) -> String {
    router
        .info()
        .locators()
        .await
        .into_iter()
        .map(|l| l.to_string())
        .find(|l| l.contains("/127.0.0.1:"))
        .expect("a loopback locator")
}

/// ugv1's rendezvous queryable in `fleet` on `ugv`, answering every query at once ("arrived
/// at 10 s").
pub async fn ugv_answering(ugv: &zenoh::Session, fleet: &str) -> zenoh::query::Queryable<()> {
    let reply = RendezvousReply {
        vehicle: "ugv1".into(),
        ask: Ask::Rendezvous(0),
        arrived: Some(10.0),
        eta: None,
        x: 1.0,
        y: 2.0,
        hold: None,
        landed: None,
        resumed: None,
        now: 12.0,
    };
    let handle = tokio::runtime::Handle::current();
    ugv.declare_queryable(keys::rendezvous(fleet, "ugv1"))
        .callback(move |q| {
            let bytes = encode(&reply);
            let key = q.key_expr().clone();
            handle.spawn(async move {
                let _ = q
                    .reply(key, bytes)
                    .encoding(RendezvousReply::encoding())
                    .await;
            });
        })
        .await
        .unwrap()
}
