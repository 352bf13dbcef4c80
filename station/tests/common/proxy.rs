//! A loopback proxy of the tests' own (TCP for `tcp/`, UDP datagrams for `quic/`), to cut a
//! link as a vehicle out of range would.

/// A loopback proxy of the test's own in front of `upstream`: [`Proxy::cut_for`] resets
/// every connection through it and refuses new ones for a while (a vehicle out of Wi-Fi range).
pub struct Proxy {
    /// Where to connect instead of `upstream` (the same scheme).
    pub endpoint: String,
    cut: std::sync::Arc<std::sync::atomic::AtomicBool>,
    open: std::sync::Arc<std::sync::Mutex<Vec<std::net::TcpStream>>>,
}

impl Proxy {
    /// A proxy in front of `upstream` (`tcp/` or `quic/`: the bytes pass through, so a TLS
    /// handshake is between the two ends).
    pub fn new(upstream: &str) -> Proxy {
        use std::sync::atomic::Ordering;
        let (scheme, addr) = upstream.split_once('/').unwrap();
        let upstream: std::net::SocketAddr = addr.parse().unwrap();
        if scheme == "quic" {
            return Proxy::datagrams(upstream);
        }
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

    /// A UDP relay in front of a `quic/` listener: one upstream socket per client address.
    /// A cut drops every datagram both ways (UDP has no reset: the ends see the link go only
    /// when their lease runs out, as over a real radio).
    fn datagrams(upstream: std::net::SocketAddr) -> Proxy {
        use std::sync::atomic::Ordering;
        let front = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        let endpoint = format!("quic/{}", front.local_addr().unwrap());
        let cut = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let c = cut.clone();
        std::thread::spawn(move || {
            let mut backs = std::collections::HashMap::new();
            let mut buf = vec![0u8; 65536];
            loop {
                let Ok((n, client)) = front.recv_from(&mut buf) else {
                    continue;
                };
                if c.load(Ordering::SeqCst) {
                    continue;
                }
                let back = backs.entry(client).or_insert_with(|| {
                    let back = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
                    back.connect(upstream).unwrap();
                    let (back2, front2, c2) = (
                        back.try_clone().unwrap(),
                        front.try_clone().unwrap(),
                        c.clone(),
                    );
                    std::thread::spawn(move || {
                        let mut buf = vec![0u8; 65536];
                        loop {
                            // An error is a refusal from a listener gone (ICMP): wait and go on.
                            match back2.recv(&mut buf) {
                                Ok(n) if !c2.load(Ordering::SeqCst) => {
                                    let _ = front2.send_to(&buf[..n], client);
                                }
                                Ok(_) => {}
                                Err(_) => std::thread::sleep(std::time::Duration::from_millis(50)),
                            }
                        }
                    });
                    back
                });
                let _ = back.send(&buf[..n]);
            }
        });
        Proxy {
            endpoint,
            cut,
            open: Default::default(),
        }
    }

    /// Resets every connection and refuses new ones for `d` (over UDP: drops every datagram).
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
