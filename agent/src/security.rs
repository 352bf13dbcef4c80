//! Mission integrity and the checks on a session's security (docs/security.md).
//!
//! The ground station signs every segment it serves with the fleet's mission key (ed25519):
//! the signature covers the key expression and the payload, and travels as the sample's
//! attachment. An agent that knows the fleet's public key ([`Verifier`]) takes in only segments
//! whose signature verifies; everything else is refused (and said, rate-limited).

use base64::Engine;
use ring::signature::{Ed25519KeyPair, KeyPair, UnparsedPublicKey, ED25519};
use std::path::Path;

/// What a signature covers: a domain tag, the key expression, a separator, the payload. The
/// key is covered so a signed segment cannot be replayed under another vehicle's or mission's
/// key.
fn signed_bytes(key: &str, payload: &[u8]) -> Vec<u8> {
    let mut m = Vec::with_capacity(24 + key.len() + payload.len());
    m.extend_from_slice(b"agcvg-segment-v1\0");
    m.extend_from_slice(key.as_bytes());
    m.push(0);
    m.extend_from_slice(payload);
    m
}

/// Prefix of a public key written as text (`ed25519:<base64 of its 32 bytes>`).
pub const PUBLIC_KEY_PREFIX: &str = "ed25519:";

/// What is wrong with a key or a signature.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SecurityError {
    /// A key file could not be read or does not hold a key.
    #[error("{0}")]
    Key(String),
    /// The segment carries no signature.
    #[error("unsigned (no signature attached)")]
    Unsigned,
    /// The signature does not verify against the fleet's mission key.
    #[error(
        "bad signature (not made with the fleet's mission key for this key expression and payload)"
    )]
    BadSignature,
}

/// The ground station's mission signing key.
pub struct Signer {
    pair: Ed25519KeyPair,
    pkcs8: Vec<u8>,
}

impl std::fmt::Debug for Signer {
    /// The public half only: a private key is never printed.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Signer")
            .field("public", &self.verifier().to_text())
            .finish()
    }
}

impl Signer {
    /// A new random key.
    pub fn generate() -> Signer {
        let rng = ring::rand::SystemRandom::new();
        let pkcs8 = Ed25519KeyPair::generate_pkcs8(&rng)
            .expect("the system's random source works")
            .as_ref()
            .to_vec();
        Signer::from_pkcs8(&pkcs8).expect("a key just made parses")
    }

    /// The key from its PKCS#8 bytes.
    pub fn from_pkcs8(pkcs8: &[u8]) -> Result<Signer, SecurityError> {
        let pair = Ed25519KeyPair::from_pkcs8(pkcs8)
            .map_err(|e| SecurityError::Key(format!("not an ed25519 PKCS#8 key: {e}")))?;
        Ok(Signer {
            pair,
            pkcs8: pkcs8.to_vec(),
        })
    }

    /// Reads a key file written by [`Signer::to_pem`] (`agcvg-planner fleet init` writes one).
    pub fn read(path: &Path) -> Result<Signer, SecurityError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| SecurityError::Key(format!("{}: {e}", path.display())))?;
        let der = pem_body(&text, "PRIVATE KEY").ok_or_else(|| {
            SecurityError::Key(format!(
                "{}: no `-----BEGIN PRIVATE KEY-----` block",
                path.display()
            ))
        })?;
        Signer::from_pkcs8(&der).map_err(|e| SecurityError::Key(format!("{}: {e}", path.display())))
    }

    /// The key as a PEM `PRIVATE KEY` block (PKCS#8).
    pub fn to_pem(&self) -> String {
        let b = base64::engine::general_purpose::STANDARD.encode(&self.pkcs8);
        let mut out = String::from("-----BEGIN PRIVATE KEY-----\n");
        for line in b.as_bytes().chunks(64) {
            out.push_str(std::str::from_utf8(line).expect("base64 is ascii"));
            out.push('\n');
        }
        out.push_str("-----END PRIVATE KEY-----\n");
        out
    }

    /// The public key agents verify with.
    pub fn verifier(&self) -> Verifier {
        Verifier {
            key: self.pair.public_key().as_ref().to_vec(),
        }
    }

    /// The signature of `payload` under `key`, to attach to the sample.
    pub fn sign(&self, key: &str, payload: &[u8]) -> Vec<u8> {
        self.pair
            .sign(&signed_bytes(key, payload))
            .as_ref()
            .to_vec()
    }
}

/// The fleet's public mission key: what an agent verifies segments with.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Verifier {
    key: Vec<u8>,
}

impl Verifier {
    /// Parses `ed25519:<base64>`.
    pub fn parse(text: &str) -> Result<Verifier, SecurityError> {
        let t = text.trim();
        let b = t.strip_prefix(PUBLIC_KEY_PREFIX).ok_or_else(|| {
            SecurityError::Key(format!(
                "a mission key is written `{PUBLIC_KEY_PREFIX}<base64>`, got `{}`",
                t.chars().take(40).collect::<String>()
            ))
        })?;
        let key = base64::engine::general_purpose::STANDARD
            .decode(b)
            .map_err(|e| SecurityError::Key(format!("mission key: not base64: {e}")))?;
        if key.len() != 32 {
            return Err(SecurityError::Key(format!(
                "mission key: an ed25519 public key has 32 bytes, got {}",
                key.len()
            )));
        }
        Ok(Verifier { key })
    }

    /// The key from `ARG`: the key itself (`ed25519:...`) or a file holding it.
    pub fn from_arg(arg: &str) -> Result<Verifier, SecurityError> {
        if arg.trim_start().starts_with(PUBLIC_KEY_PREFIX) {
            return Verifier::parse(arg);
        }
        let text =
            std::fs::read_to_string(arg).map_err(|e| SecurityError::Key(format!("{arg}: {e}")))?;
        Verifier::parse(&text).map_err(|e| SecurityError::Key(format!("{arg}: {e}")))
    }

    /// The key in a zenoh configuration's `metadata/agcvg/mission_key`, if there is one.
    pub fn from_config(c: &zenoh::Config) -> Result<Option<Verifier>, SecurityError> {
        let Ok(text) = c.get_json("metadata") else {
            return Ok(None);
        };
        let meta: serde_json::Value = serde_json::from_str(&text).unwrap_or_default();
        match &meta["agcvg"]["mission_key"] {
            serde_json::Value::String(s) => Verifier::parse(s)
                .map(Some)
                .map_err(|e| SecurityError::Key(format!("metadata.agcvg.mission_key: {e}"))),
            serde_json::Value::Null => Ok(None),
            _ => Err(SecurityError::Key(
                "metadata.agcvg.mission_key must be a string `ed25519:<base64>`".into(),
            )),
        }
    }

    /// The key as text (`ed25519:<base64>`).
    pub fn to_text(&self) -> String {
        format!(
            "{PUBLIC_KEY_PREFIX}{}",
            base64::engine::general_purpose::STANDARD.encode(&self.key)
        )
    }

    /// Whether `signature` is the mission key's over `payload` under `key`.
    pub fn verify(
        &self,
        key: &str,
        payload: &[u8],
        signature: Option<&[u8]>,
    ) -> Result<(), SecurityError> {
        let sig = signature.ok_or(SecurityError::Unsigned)?;
        UnparsedPublicKey::new(&ED25519, &self.key)
            .verify(&signed_bytes(key, payload), sig)
            .map_err(|_| SecurityError::BadSignature)
    }
}

/// The body of the first `-----BEGIN <label>-----` block of `text`, decoded.
fn pem_body(text: &str, label: &str) -> Option<Vec<u8>> {
    let begin = format!("-----BEGIN {label}-----");
    let end = format!("-----END {label}-----");
    let start = text.find(&begin)? + begin.len();
    let stop = start + text[start..].find(&end)?;
    let body: String = text[start..stop].split_whitespace().collect();
    base64::engine::general_purpose::STANDARD.decode(body).ok()
}

/// The endpoints a configuration's `key` (`connect/endpoints` or `listen/endpoints`) gives
/// for the mode the configuration runs in (zenoh allows one list per mode).
pub fn endpoints(c: &zenoh::Config, key: &str) -> Vec<String> {
    let Ok(text) = c.get_json(key) else {
        return vec![];
    };
    let v: serde_json::Value = serde_json::from_str(&text).unwrap_or_default();
    let mode: String = c
        .get_json("mode")
        .ok()
        .and_then(|m| serde_json::from_str(&m).ok())
        .unwrap_or_else(|| "peer".to_string());
    let list = match &v {
        serde_json::Value::Object(per_mode) => per_mode.get(&mode).cloned().unwrap_or_default(),
        other => other.clone(),
    };
    list.as_array()
        .into_iter()
        .flatten()
        .filter_map(|e| e.as_str().map(str::to_string))
        .collect()
}

/// Whether a zenoh configuration has mutual-TLS credentials for its links: every endpoint it
/// connects to or listens on is `quic/`, a root certificate is set, and this side's own
/// certificate and key are set (connecting side for clients, listening side for routers).
pub fn tls_configured(c: &zenoh::Config) -> bool {
    let set = |k: &str| {
        ["", "_base64"].iter().any(|suffix| {
            c.get_json(&format!("transport/link/tls/{k}{suffix}"))
                .is_ok_and(|v| v != "null")
        })
    };
    let connect = endpoints(c, "connect/endpoints");
    let listen = endpoints(c, "listen/endpoints");
    if connect.is_empty() && listen.is_empty() {
        return false;
    }
    let all_tls = connect
        .iter()
        .chain(&listen)
        .all(|e| e.starts_with("quic/"));
    let own = (connect.is_empty() || (set("connect_certificate") && set("connect_private_key")))
        && (listen.is_empty() || (set("listen_certificate") && set("listen_private_key")));
    all_tls && set("root_ca_certificate") && own
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_signature_verifies_only_for_its_key_payload_and_signer() {
        let s = Signer::generate();
        let v = s.verifier();
        let sig = s.sign("agcvg/f/mission/m/segment/uav1/0", b"payload");
        assert_eq!(
            v.verify("agcvg/f/mission/m/segment/uav1/0", b"payload", Some(&sig)),
            Ok(())
        );
        assert_eq!(
            v.verify("agcvg/f/mission/m/segment/uav1/1", b"payload", Some(&sig)),
            Err(SecurityError::BadSignature)
        );
        assert_eq!(
            v.verify("agcvg/f/mission/m/segment/uav1/0", b"payloaX", Some(&sig)),
            Err(SecurityError::BadSignature)
        );
        assert_eq!(
            v.verify("agcvg/f/mission/m/segment/uav1/0", b"payload", None),
            Err(SecurityError::Unsigned)
        );
        let other = Signer::generate().verifier();
        assert!(other
            .verify("agcvg/f/mission/m/segment/uav1/0", b"payload", Some(&sig))
            .is_err());
    }

    #[test]
    fn tls_is_configured_only_with_every_credential_and_tls_endpoints() {
        let mut c = zenoh::Config::default();
        c.insert_json5("mode", "\"client\"").unwrap();
        // zenoh's defaults (a list per mode, tcp for routers) are not mutual TLS.
        assert!(!tls_configured(&c));
        c.insert_json5("connect/endpoints", "[\"quic/127.0.0.1:7447\"]")
            .unwrap();
        assert!(!tls_configured(&c), "no credentials");
        for k in [
            "root_ca_certificate",
            "connect_certificate",
            "connect_private_key",
        ] {
            c.insert_json5(&format!("transport/link/tls/{k}"), "\"/x.pem\"")
                .unwrap();
        }
        assert!(tls_configured(&c));
        c.insert_json5(
            "connect/endpoints",
            "[\"quic/127.0.0.1:7447\", \"tcp/127.0.0.1:7448\"]",
        )
        .unwrap();
        assert!(!tls_configured(&c), "one endpoint in the clear");
        assert_eq!(endpoints(&c, "connect/endpoints").len(), 2);
    }

    #[test]
    fn keys_round_trip_as_text() {
        let s = Signer::generate();
        let pem = s.to_pem();
        let der = pem_body(&pem, "PRIVATE KEY").unwrap();
        let again = Signer::from_pkcs8(&der).unwrap();
        assert_eq!(again.verifier(), s.verifier());
        let text = s.verifier().to_text();
        assert_eq!(Verifier::parse(&text).unwrap(), s.verifier());
        assert!(Verifier::parse("ed25519:AAAA").is_err());
        assert!(Verifier::parse("rsa:AAAA").is_err());
        assert!(Verifier::from_arg("/no/such/key.pub")
            .unwrap_err()
            .to_string()
            .contains("/no/such/key.pub"));
    }
}
