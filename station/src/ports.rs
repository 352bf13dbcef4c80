//! Loopback ports for the processes a command or a test starts and connects (a team link's
//! listener, a proxy's target): below the kernel's range of ephemeral ports, so that no
//! outgoing connection (zenoh's own, by the thousand in a campaign) takes one between the moment
//! it is found free and the moment its listener binds it. A port taken from the ephemeral
//! range and released is free for any `connect` on the machine to take (chaos seed 1729, run
//! 3: "Address already in use" on the UGV's team link, its agent never listening).

use std::sync::atomic::{AtomicU32, Ordering};

/// The lowest port handed out.
const LOW: u32 = 20_000;

/// Where the next search starts (each process starts at its own place, so that two processes
/// searching at once rarely meet).
static NEXT: AtomicU32 = AtomicU32::new(u32::MAX);

/// The low end of the kernel's ephemeral range (`/proc/sys/net/ipv4/ip_local_port_range`),
/// 32768 where it cannot be read.
fn ephemeral_low() -> u32 {
    std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse().ok())
        .unwrap_or(32_768)
}

/// A loopback TCP port that is free now, below the ephemeral range, and not handed out before
/// by this process (until the range wraps).
pub fn loopback_port() -> Result<u16, String> {
    let high = ephemeral_low().clamp(LOW + 1_000, 65_535);
    let span = high - LOW;
    let _ = NEXT.compare_exchange(
        u32::MAX,
        (std::process::id().wrapping_mul(7_919)) % span,
        Ordering::Relaxed,
        Ordering::Relaxed,
    );
    for _ in 0..span {
        let port = (LOW + NEXT.fetch_add(1, Ordering::Relaxed) % span) as u16;
        if std::net::TcpListener::bind(("127.0.0.1", port)).is_ok() {
            return Ok(port);
        }
    }
    Err(format!(
        "no free loopback port between {LOW} and {high} (below the ephemeral range)"
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ports_are_below_the_ephemeral_range_and_not_handed_out_twice() {
        let a = loopback_port().unwrap();
        let b = loopback_port().unwrap();
        assert_ne!(a, b);
        for p in [a, b] {
            assert!(u32::from(p) >= LOW && u32::from(p) < ephemeral_low().max(LOW + 1_000));
        }
    }
}
