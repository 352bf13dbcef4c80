//! Fuzz-style tests of the agent's handlers: at least 100,000 random and mutated messages of
//! each wire type go through what the agent does with a sample of that type (decode, check,
//! verify, answer), and none may panic; what is taken in must satisfy the checks.

use super::answer::handle_query;
use super::book::Book;
use super::inbox::accept_segment;
use super::sanity::PeerCheck;
use crate::security::Signer;
use agcvg_shared::{
    encode, Ask, Hold, Message, Mode, Phase, Rendezvous, RendezvousQuery, RendezvousReply, Segment,
    TrackPoint, VehicleKind, VehicleState,
};
use proptest::prelude::*;

/// Cases per message type.
const CASES: u32 = 100_000;

fn f() -> impl Strategy<Value = f64> {
    prop_oneof![
        -1e3..1e4f64,
        Just(0.0),
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(-1e300),
        Just(1e300),
        any::<f64>(),
    ]
}

fn id() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("m".to_string()),
        Just("uav1".to_string()),
        Just("ugv1".to_string()),
        Just(String::new()),
        "[a-z/*$ ]{0,6}",
    ]
}

fn mode() -> impl Strategy<Value = Mode> {
    prop_oneof![
        Just(Mode::Docked),
        Just(Mode::Fly),
        Just(Mode::Cover),
        Just(Mode::Hover),
        Just(Mode::Drive),
        Just(Mode::Wait),
    ]
}

fn point() -> impl Strategy<Value = TrackPoint> {
    (f(), f(), f(), mode()).prop_map(|(t, x, y, mode)| TrackPoint { t, x, y, mode })
}

fn rendezvous() -> impl Strategy<Value = Rendezvous> {
    (0usize..4, f(), f(), f(), f(), f(), f()).prop_map(|(index, x, y, a, b, l, d)| Rendezvous {
        index,
        x,
        y,
        uav_arrival: a,
        ugv_arrival: b,
        landed: l,
        departure: d,
    })
}

fn hold() -> impl Strategy<Value = Hold> {
    (f(), f(), 0u32..20, f(), f(), f(), proptest::option::of(f())).prop_map(
        |(x, y, point, planned, since, leave, ready)| Hold {
            x,
            y,
            point,
            planned,
            since,
            leave,
            ready,
        },
    )
}

fn segment() -> impl Strategy<Value = Segment> {
    (
        (id(), id(), id(), 0u32..5, 0u32..5),
        prop::collection::vec(point(), 0..6),
        proptest::option::of(rendezvous()),
        (f(), f(), f(), proptest::option::of(f()), f()),
        any::<bool>(),
    )
        .prop_map(
            |((mission, vehicle, peer, seq, total), track, rendezvous, nums, uav)| Segment {
                mission,
                vehicle,
                kind: if uav {
                    VehicleKind::Uav
                } else {
                    VehicleKind::Ugv
                },
                seq,
                total,
                epoch: 0,
                revision: 0,
                peer,
                track,
                rendezvous,
                landing: nums.0,
                battery: nums.1,
                recharge: nums.2,
                sortie_start: nums.3,
                uav_speed: nums.4,
            },
        )
}

fn phase() -> impl Strategy<Value = Phase> {
    prop_oneof![
        Just(Phase::Idle),
        Just(Phase::Executing),
        Just(Phase::Done),
        (0u32..4, f()).prop_map(|(index, arrival)| Phase::AtRendezvous { index, arrival }),
        (0u32..4, hold()).prop_map(|(index, hold)| Phase::Holding { index, hold }),
        (0u32..4, f()).prop_map(|(index, landed)| Phase::Diverted { index, landed }),
        (0u32..4, f()).prop_map(|(index, at)| Phase::Resumed { index, at }),
    ]
}

fn state() -> impl Strategy<Value = VehicleState> {
    (
        (id(), id(), 0u32..10, proptest::option::of(0u32..10)),
        (f(), f(), f(), mode(), f(), f()),
        phase(),
        prop::collection::vec(point(), 0..4),
        prop::collection::vec(rendezvous(), 0..2),
    )
        .prop_map(
            |(
                (mission, vehicle, completed, pt),
                (t, x, y, mode, battery, delay),
                phase,
                executed,
                rendezvous,
            )| {
                VehicleState {
                    mission,
                    vehicle,
                    completed,
                    point: pt,
                    t,
                    x,
                    y,
                    mode,
                    battery,
                    margin: None,
                    phase,
                    delay,
                    executed,
                    rendezvous,
                    start_ms: None,
                    commands: Vec::new(),
                }
            },
        )
}

fn ask() -> impl Strategy<Value = Ask> {
    prop_oneof![(0u32..8).prop_map(Ask::Rendezvous), Just(Ask::Time)]
}

fn query() -> impl Strategy<Value = RendezvousQuery> {
    (id(), id(), ask()).prop_map(|(mission, from, ask)| RendezvousQuery { mission, from, ask })
}

fn reply() -> impl Strategy<Value = RendezvousReply> {
    (
        (
            id(),
            ask(),
            proptest::option::of(f()),
            proptest::option::of(f()),
        ),
        (f(), f(), proptest::option::of(hold())),
        (proptest::option::of(f()), proptest::option::of(f()), f()),
    )
        .prop_map(
            |((vehicle, ask, arrived, eta), (x, y, hold), (landed, resumed, now))| {
                RendezvousReply {
                    vehicle,
                    ask,
                    arrived,
                    eta,
                    x,
                    y,
                    hold,
                    landed,
                    resumed,
                    now,
                }
            },
        )
}

/// The bytes a handler gets: a message's encoding as it is, mutated (bytes flipped, cut,
/// inserted), or bytes at random; and an encoding name, right or wrong.
fn wire<M: Message + std::fmt::Debug>(
    messages: impl Strategy<Value = M>,
) -> impl Strategy<Value = (String, Vec<u8>)> {
    let mutated = (
        messages,
        prop::collection::vec((any::<prop::sample::Index>(), any::<u8>(), 0u8..3), 0..4),
    )
        .prop_map(|(m, edits)| {
            let mut b = encode(&m);
            for (at, byte, how) in edits {
                if b.is_empty() {
                    b.push(byte);
                    continue;
                }
                let i = at.index(b.len());
                match how {
                    0 => b[i] = byte,
                    1 => {
                        b.truncate(i);
                    }
                    _ => b.insert(i, byte),
                }
            }
            b
        });
    let bytes = prop_oneof![
        3 => mutated,
        1 => prop::collection::vec(any::<u8>(), 0..300),
    ];
    let enc = prop_oneof![
        8 => Just(M::encoding()),
        1 => Just("application/json".to_string()),
        1 => "[a-z/;.0-9]{0,20}",
    ];
    (enc, bytes)
}

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: CASES,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

fn signer() -> &'static Signer {
    static S: std::sync::OnceLock<Signer> = std::sync::OnceLock::new();
    S.get_or_init(Signer::generate)
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn segments_never_panic_the_agent((enc, bytes) in wire(segment()), sign in any::<bool>(), key_seq in 0u32..5) {
        let key = format!("agcvg/f/mission/m/segment/uav1/{key_seq}");
        let sig = sign.then(|| signer().sign(&key, &bytes));
        let v = signer().verifier();
        for verifier in [None, Some(&v)] {
            if let Ok(s) = accept_segment(verifier, &key, &enc, &bytes, sig.as_deref()) {
                // What is taken in is what the key says, checked, and signed when a key is known.
                prop_assert_eq!(s.seq, key_seq);
                prop_assert_eq!(s.vehicle.as_str(), "uav1");
                prop_assert!(!s.track.is_empty() && s.seq < s.total);
                prop_assert!(verifier.is_none() || sign);
                if let Some(c) = PeerCheck::of(&s, Some(&s.track)) {
                    let _ = c.arrival(s.track[0].t);
                }
            }
        }
    }

    #[test]
    fn queries_never_panic_the_agent((enc, bytes) in wire(query()), now in f()) {
        let book = Book { mission: "m".into(), ..Book::default() };
        if let Ok(r) = handle_query(&book, &enc, &bytes, "ugv1", now) {
            prop_assert_eq!(r.vehicle.as_str(), "ugv1");
        }
    }

    #[test]
    fn replies_never_panic_the_agent((enc, bytes) in wire(reply()), seg in segment()) {
        if let Ok(r) = agcvg_shared::decode::<RendezvousReply>(&enc, &bytes) {
            prop_assert!(r.now.is_finite());
            if let Some(c) = PeerCheck::of(&seg, Some(&seg.track)) {
                if let Some(a) = r.arrived {
                    let _ = c.arrival(a);
                }
                if let Some(h) = &r.hold {
                    if c.hold(h).is_ok() {
                        prop_assert!(h.x.is_finite() && h.y.is_finite());
                    }
                }
            }
        }
    }

    #[test]
    fn states_never_panic_the_agent((enc, bytes) in wire(state()), first in segment()) {
        if let Ok(st) = agcvg_shared::decode::<VehicleState>(&enc, &bytes) {
            prop_assert!(st.t.is_finite() && st.x.is_finite());
            if first.total > 0 && super::sanity::stored_state(&st, &first).is_ok() {
                prop_assert!(st.completed < first.total);
            }
            if let (Some(c), Phase::Holding { hold, .. }) = (PeerCheck::of(&first, Some(&first.track)), st.phase) {
                let _ = c.hold(&hold);
            }
        }
    }
}
