//! What the simulator's tests share.

/// A free UDP port on loopback for the agent's side to listen on, below the kernel's range of
/// ephemeral ports (32768 up): a simulator's `udpout:` socket binds an ephemeral port, and
/// could take one freed by a bind to port 0 before the agent listens on it.
pub fn free_port() -> u16 {
    static NEXT: std::sync::atomic::AtomicU16 = std::sync::atomic::AtomicU16::new(0);
    let base = 20_000 + (std::process::id() % 500) as u16 * 20;
    loop {
        let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let port = base + n % 10_000;
        if std::net::UdpSocket::bind(("127.0.0.1", port)).is_ok() {
            return port;
        }
    }
}
