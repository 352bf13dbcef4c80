//! A loopback TCP proxy of the tests' own, to cut a link as a vehicle out of range would.

/// A loopback proxy of the test's own in front of `upstream`: [`Proxy::cut_for`] resets
/// every connection through it and refuses new ones for a while (a vehicle out of Wi-Fi range).
pub struct Proxy {
    /// Where to connect instead of `upstream` (the same scheme).
    pub endpoint: String,
    cut: std::sync::Arc<std::sync::atomic::AtomicBool>,
    open: std::sync::Arc<std::sync::Mutex<Vec<std::net::TcpStream>>>,
}

impl Proxy {
    /// A proxy in front of `upstream` (`tcp/` or `tls/`: the bytes pass through, so a TLS
    /// handshake is between the two ends).
    pub fn new(upstream: &str) -> Proxy {
        use std::sync::atomic::Ordering;
        let (scheme, addr) = upstream.split_once('/').unwrap();
        let upstream: std::net::SocketAddr = addr.parse().unwrap();
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let endpoint = format!("{scheme}/{}", listener.local_addr().unwrap());
        let cut = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let open = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let (c, o) = (cut.clone(), open.clone());
        std::thread::spawn(move || {
            for inbound in listener.incoming() {
                let Ok(inbound) = inbound else { continue };
                if c.load(Ordering::SeqCst) {
                    drop(inbound);
                    continue;
                }
                let Ok(outbound) = std::net::TcpStream::connect(upstream) else {
                    continue;
                };
                let mut keep = o.lock().unwrap();
                for s in [&inbound, &outbound] {
                    keep.push(s.try_clone().unwrap());
                }
                for (mut from, mut to) in [
                    (inbound.try_clone().unwrap(), outbound.try_clone().unwrap()),
                    (outbound, inbound),
                ] {
                    std::thread::spawn(move || {
                        let _ = std::io::copy(&mut from, &mut to);
                        let _ = to.shutdown(std::net::Shutdown::Both);
                    });
                }
            }
        });
        Proxy {
            endpoint,
            cut,
            open,
        }
    }

    /// Resets every connection and refuses new ones for `d`.
    pub fn cut_for(&self, d: std::time::Duration) {
        use std::sync::atomic::Ordering;
        self.cut.store(true, Ordering::SeqCst);
        for s in self.open.lock().unwrap().drain(..) {
            let _ = s.shutdown(std::net::Shutdown::Both);
        }
        std::thread::sleep(d);
        self.cut.store(false, Ordering::SeqCst);
    }
}
