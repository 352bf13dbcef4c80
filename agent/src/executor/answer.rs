//! The rendezvous queryable's answers: a peer's query decoded and answered from this agent's
//! rendezvous book (`book`), a malformed one refused with a reason. A query in JSON
//! (`application/json`, a tool's: docs/schemas/rendezvous-query.v2.json) is answered in JSON.

use super::book::Book;
use crate::clock::Clock;
use agcvg_shared::{decode, decode_json, encode, Message, RendezvousQuery, RendezvousReply, JSON};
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
                "a rendezvous query carries a {} (or its JSON form, {JSON})",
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
    reply_in_kind(q, enc == JSON, &reply, me, "rendezvous").await;
}

/// Replies `reply` to `q`: in JSON to a query in JSON, else postcard with its tag; a reply
/// that cannot go is logged (`what` names the queryable).
pub(super) async fn reply_in_kind<M: Message>(
    q: &zenoh::query::Query,
    json: bool,
    reply: &M,
    me: &str,
    what: &str,
) {
    let (bytes, encoding) = match json {
        true => (
            serde_json::to_vec(reply).expect("replies serialise"),
            JSON.to_string(),
        ),
        false => (encode(reply), M::encoding()),
    };
    if let Err(e) = q
        .reply(q.key_expr().clone(), bytes)
        .encoding(encoding)
        .await
    {
        tracing::warn!(vehicle = %me, error = %e, "{what} reply failed");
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
    let ask = match encoding == JSON {
        true => decode_json::<RendezvousQuery>(bytes)?,
        false => decode::<RendezvousQuery>(encoding, bytes)?,
    };
    Ok(book.reply(&ask, me, now))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tool's query in JSON is answered as a peer's postcard one is; JSON that is not a
    /// plausible query is refused with what is wrong, and JSON under the postcard tag is not
    /// taken for postcard.
    #[test]
    fn a_json_query_is_answered_and_a_bad_one_refused() {
        let mut book = Book {
            mission: "m".into(),
            ..Book::default()
        };
        book.arrivals.insert(2, 120.0);
        let q = br#"{"mission": "m", "from": "operator", "ask": {"Rendezvous": 2}}"#;
        let r = handle_query(&book, JSON, q, "ugv1", 125.0).unwrap();
        assert_eq!((r.arrived, r.now), (Some(120.0), 125.0));
        let pc = encode(&decode_json::<RendezvousQuery>(q).unwrap());
        let same = handle_query(&book, &RendezvousQuery::encoding(), &pc, "ugv1", 125.0);
        assert_eq!(same.unwrap(), r);
        for (bad, why) in [
            (
                &br#"{"mission": "m", "from": "a/b", "ask": "Time"}"#[..],
                "`from`",
            ),
            (
                br#"{"mission": "m", "ask": "Time"}"#,
                "missing field `from`",
            ),
            (b"not json", "JSON"),
        ] {
            let e = handle_query(&book, JSON, bad, "ugv1", 1.0).unwrap_err();
            assert!(e.to_string().contains(why), "{e}");
        }
        assert!(handle_query(&book, &RendezvousQuery::encoding(), q, "ugv1", 1.0).is_err());
    }
}
