//! A loopback TCP proxy of the harness's own, between a vehicle and what it talks to: the link
//! the chaos campaign cuts (every connection reset, new ones refused: a vehicle out of Wi-Fi
//! range) or black-holes (connections stay open and nothing goes through: a radio that still
//! associates but drops everything, as TCP sees it). Its upstream can move (a restarted service
//! on a new port) while the vehicle keeps the proxy's address.

use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::tcp::{OwnedReadHalf, OwnedWriteHalf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::watch;

/// What the link lets through.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LinkState {
    /// Everything.
    Up,
    /// Nothing: every connection reset, new ones refused.
    Cut,
    /// Nothing, silently: connections held open, no byte forwarded either way.
    BlackHole,
}

/// A running proxy; it stops when dropped.
pub struct Proxy {
    /// Where the vehicle connects (`tcp/127.0.0.1:PORT`).
    pub endpoint: String,
    state: watch::Sender<LinkState>,
    upstream: Arc<Mutex<Option<SocketAddr>>>,
    task: tokio::task::JoinHandle<()>,
}

impl Drop for Proxy {
    fn drop(&mut self) {
        let _ = self.state.send(LinkState::Cut);
        self.task.abort();
    }
}

impl Proxy {
    /// A proxy on a free loopback port, forwarding to `upstream` once it is set.
    pub async fn start(upstream: Option<SocketAddr>) -> std::io::Result<Proxy> {
        let listener = TcpListener::bind("127.0.0.1:0").await?;
        let endpoint = format!("tcp/{}", listener.local_addr()?);
        let (state, rx) = watch::channel(LinkState::Up);
        let upstream = Arc::new(Mutex::new(upstream));
        let up = upstream.clone();
        let task = tokio::spawn(async move {
            loop {
                let Ok((inbound, _)) = listener.accept().await else {
                    continue;
                };
                if *rx.borrow() == LinkState::Cut {
                    continue;
                }
                let target = *up.lock().expect("upstream");
                let Some(target) = target else { continue };
                let rx = rx.clone();
                tokio::spawn(async move {
                    let Ok(outbound) = TcpStream::connect(target).await else {
                        return;
                    };
                    let _ = inbound.set_nodelay(true);
                    let _ = outbound.set_nodelay(true);
                    let (ir, iw) = inbound.into_split();
                    let (or, ow) = outbound.into_split();
                    tokio::spawn(pump(ir, ow, rx.clone()));
                    tokio::spawn(pump(or, iw, rx));
                });
            }
        });
        Ok(Proxy {
            endpoint,
            state,
            upstream,
            task,
        })
    }

    /// Forwards new connections to `to` from now on.
    pub fn retarget(&self, to: SocketAddr) {
        *self.upstream.lock().expect("upstream") = Some(to);
    }

    /// Sets what the link lets through.
    pub fn set(&self, s: LinkState) {
        let _ = self.state.send(s);
    }
}

/// Copies `r` to `w` while the link is up; holds still while it is black-holed; ends (closing
/// both halves) when it is cut or either side closes.
async fn pump(mut r: OwnedReadHalf, mut w: OwnedWriteHalf, mut st: watch::Receiver<LinkState>) {
    let mut buf = vec![0u8; 16 * 1024];
    loop {
        loop {
            let now = *st.borrow_and_update();
            match now {
                LinkState::Up => break,
                LinkState::Cut => return,
                LinkState::BlackHole => {
                    if st.changed().await.is_err() {
                        return;
                    }
                }
            }
        }
        tokio::select! {
            n = r.read(&mut buf) => match n {
                Ok(0) | Err(_) => return,
                Ok(n) => {
                    if w.write_all(&buf[..n]).await.is_err() {
                        return;
                    }
                }
            },
            changed = st.changed() => {
                if changed.is_err() {
                    return;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    async fn echo_server() -> SocketAddr {
        let l = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let at = l.local_addr().unwrap();
        tokio::spawn(async move {
            while let Ok((mut s, _)) = l.accept().await {
                tokio::spawn(async move {
                    let mut b = [0u8; 64];
                    while let Ok(n) = s.read(&mut b).await {
                        if n == 0 || s.write_all(&b[..n]).await.is_err() {
                            break;
                        }
                    }
                });
            }
        });
        at
    }

    async fn roundtrip(s: &mut TcpStream) -> bool {
        if s.write_all(b"ping").await.is_err() {
            return false;
        }
        let mut b = [0u8; 4];
        matches!(
            tokio::time::timeout(std::time::Duration::from_millis(300), s.read_exact(&mut b)).await,
            Ok(Ok(_))
        ) && &b == b"ping"
    }

    #[tokio::test]
    async fn the_proxy_forwards_cuts_and_black_holes() {
        let echo = echo_server().await;
        let p = Proxy::start(Some(echo)).await.unwrap();
        let addr = p.endpoint.trim_start_matches("tcp/").to_string();
        let mut s = TcpStream::connect(&addr).await.unwrap();
        assert!(roundtrip(&mut s).await, "up: bytes go through");
        p.set(LinkState::BlackHole);
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
        assert!(!roundtrip(&mut s).await, "black hole: nothing comes back");
        p.set(LinkState::Up);
        let mut b = [0u8; 4];
        s.read_exact(&mut b).await.unwrap();
        assert_eq!(&b, b"ping", "held bytes go through once it is up again");
        p.set(LinkState::Cut);
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
        assert!(!roundtrip(&mut s).await, "cut: the connection is reset");
        p.set(LinkState::Up);
        let mut again = TcpStream::connect(&addr).await.unwrap();
        assert!(
            roundtrip(&mut again).await,
            "a new connection after the cut"
        );
    }
}
