//! The rendezvous queryable's answers: a peer's query decoded and answered from this agent's
//! rendezvous book (`book`), a malformed one refused with a reason.

use super::book::Book;
use crate::clock::Clock;
use agcvg_shared::{decode, encode, Message, RendezvousQuery, RendezvousReply};
use std::sync::Mutex;

/// Warnings about malformed queries: at most one a second (the rest counted).
static MALFORMED: crate::session::Throttle = crate::session::Throttle::new();

/// Answers one rendezvous query from the book; malformed queries are dropped with a warning.
pub(super) async fn answer(
    q: &zenoh::query::Query,
    book: &Mutex<Book>,
    clock: &dyn Clock,
    me: &str,
) {
    let Some(payload) = q.payload() else {
        tracing::debug!(vehicle = %me, "rendezvous query without payload refused");
        let _ = q
            .reply_err(format!(
                "a rendezvous query carries a {}",
                RendezvousQuery::encoding()
            ))
            .await;
        return;
    };
    let enc = q.encoding().map(|e| e.to_string()).unwrap_or_default();
    let reply = {
        let book = book.lock().unwrap_or_else(|e| e.into_inner());
        handle_query(&book, &enc, &payload.to_bytes(), me, clock.now())
    };
    let reply = match reply {
        Ok(r) => r,
        Err(e) => {
            if let Some(held) = MALFORMED.allow() {
                tracing::warn!(vehicle = %me, error = %e, held_back = held, "malformed rendezvous query refused");
            }
            let _ = q
                .reply_err(format!("malformed rendezvous query: {e}"))
                .await;
            return;
        }
    };
    if let Err(e) = q
        .reply(q.key_expr().clone(), encode(&reply))
        .encoding(RendezvousReply::encoding())
        .await
    {
        tracing::warn!(vehicle = %me, error = %e, "rendezvous reply failed");
    }
}

/// The answer of vehicle `me` (mission time `now`) to one rendezvous query's bytes, from its
/// book; an error for bytes that are not a plausible query.
pub fn handle_query(
    book: &Book,
    encoding: &str,
    bytes: &[u8],
    me: &str,
    now: f64,
) -> Result<RendezvousReply, agcvg_shared::WireError> {
    let ask = decode::<RendezvousQuery>(encoding, bytes)?;
    Ok(book.reply(&ask, me, now))
}
