//! What the service asks and answers on zenoh: the store's queryable (`answer`) and the read of
//! a vehicle's journal.

use super::store::Stored;
use super::DROPPED;
use agcvg_shared::{decode, VehicleState};
use std::collections::BTreeMap;
use zenoh::key_expr::KeyExpr;
use zenoh::Session;

/// How long a journal read waits for the agent's answer: below the agent's linger (10 s), above
/// what a router with hundreds of clients on two cores takes to pass a query on.
pub(super) const JOURNAL_READ: std::time::Duration = std::time::Duration::from_secs(8);

/// Every state a vehicle's journal queryable returns (none when no agent answers), at most
/// `limit` (the vehicle's state budget: a journal longer than what the vehicle may send is cut
/// there, said once).
pub(super) async fn read_journal(session: &Session, key: &str, limit: usize) -> Vec<VehicleState> {
    let replies = match session
        .get(key)
        .consolidation(zenoh::query::ConsolidationMode::None)
        .timeout(JOURNAL_READ)
        .await
    {
        Ok(r) => r,
        Err(e) => {
            tracing::warn!(key, error = %e, "journal not read");
            return Vec::new();
        }
    };
    let mut out = Vec::new();
    while let Ok(reply) = replies.recv_async().await {
        let Ok(s) = reply.result() else { continue };
        if out.len() >= limit {
            tracing::warn!(
                key,
                limit,
                "the journal is longer than the vehicle's state budget: the rest is not read"
            );
            break;
        }
        match decode::<VehicleState>(&s.encoding().to_string(), &s.payload().to_bytes()) {
            Ok(st) => out.push(st),
            Err(e) => {
                if let Some(held) = DROPPED.allow() {
                    tracing::warn!(key, error = %e, held_back = held, "malformed journal entry dropped");
                }
            }
        }
    }
    out
}

/// Replies with every stored sample whose key the query's key expression intersects. A query
/// the store cannot answer gets an error reply that says why: one with a payload or selector
/// parameters (the store takes none), or one that matches nothing stored (yet).
pub(super) async fn answer(
    q: &zenoh::query::Query,
    store: &BTreeMap<String, Stored>,
    signatures: &BTreeMap<String, Vec<u8>>,
) {
    let payload = q.payload().map(|p| p.to_bytes().into_owned());
    let answers = match answers(
        q.key_expr(),
        payload.as_deref(),
        q.parameters().as_str(),
        store,
    ) {
        Ok(a) => a,
        Err(why) => {
            if let Err(e) = q.reply_err(why).await {
                tracing::warn!(error = %e, "error reply failed");
            }
            return;
        }
    };
    for (key, (bytes, enc)) in answers {
        let signature = signatures.get(key.as_str()).cloned();
        if let Err(e) = q
            .reply(key, bytes.clone())
            .encoding(enc.as_str())
            .attachment(signature)
            .await
        {
            tracing::warn!(error = %e, "reply failed");
        }
    }
}

/// What the store answers to a query on `asked` with `payload` and selector `parameters`:
/// every stored sample whose key intersects it, or why it answers nothing (a payload or
/// parameters given, nothing stored there).
pub(super) fn answers<'s>(
    asked: &KeyExpr<'_>,
    payload: Option<&[u8]>,
    parameters: &str,
    store: &'s BTreeMap<String, Stored>,
) -> Result<Vec<(KeyExpr<'static>, &'s Stored)>, String> {
    if payload.is_some_and(|p| !p.is_empty()) {
        return Err(format!(
            "`{asked}`: the planner service's store takes no payload (a plain get)"
        ));
    }
    if !parameters.is_empty() {
        return Err(format!(
            "`{asked}`: the planner service's store takes no selector parameters, got `{parameters}`"
        ));
    }
    let out: Vec<_> = store
        .iter()
        .filter_map(|(k, v)| {
            let key = KeyExpr::try_from(k.clone()).ok()?;
            asked.intersects(&key).then_some((key, v))
        })
        .collect();
    if out.is_empty() {
        return Err(format!("`{asked}`: nothing stored there (yet)"));
    }
    Ok(out)
}
