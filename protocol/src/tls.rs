//! Access control by mutual TLS with pinned self-signed certificates, and the quinn endpoint
//! configurations of both sides.
//!
//! An auth directory holds four PEM files: `vehicle.crt`/`vehicle.key` (the vehicle's
//! identity) and `operator.crt`/`operator.key` (the identity every authorised station
//! presents). The vehicle accepts only a client certificate byte-identical to `operator.crt`;
//! a station accepts only a server certificate whose SHA-256 equals the pinned one (from
//! `vehicle.crt`, or a fingerprint it was given). No CA, no names, no expiry games: possession
//! of a key is the authorisation. TLS 1.3 only (QUIC), crypto by *ring*.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use quinn::crypto::rustls::{QuicClientConfig, QuicServerConfig};
use rustls::client::danger::{HandshakeSignatureValid, ServerCertVerified, ServerCertVerifier};
use rustls::crypto::{CryptoProvider, verify_tls12_signature, verify_tls13_signature};
use rustls::pki_types::pem::PemObject;
use rustls::pki_types::{CertificateDer, PrivateKeyDer, ServerName, UnixTime};
use rustls::server::danger::{ClientCertVerified, ClientCertVerifier};
use rustls::{DigitallySignedStruct, DistinguishedName, SignatureScheme};

use crate::{ALPN, VEHICLE_SERVER_NAME};

/// What can go wrong with identities and configurations.
#[derive(Debug, thiserror::Error)]
pub enum TlsError {
    #[error("{path}: {error}")]
    Io { path: PathBuf, error: std::io::Error },
    #[error("{path}: not a PEM {what}: {detail}")]
    Pem { path: PathBuf, what: &'static str, detail: String },
    #[error("generating an identity: {0}")]
    Generate(rcgen::Error),
    #[error("TLS configuration: {0}")]
    Rustls(rustls::Error),
    #[error("QUIC crypto configuration: {0}")]
    Quic(String),
    #[error("the fingerprint `{0}` is not 64 hexadecimal digits")]
    BadFingerprint(String),
    #[error("{0}: incomplete auth directory (has some of the four PEM files but not all)")]
    Incomplete(PathBuf),
}

// The causes are said in the messages above, not again as `source()`: a printer of the whole
// chain (anyhow's `{:#}`) would repeat them.
impl From<rcgen::Error> for TlsError {
    fn from(e: rcgen::Error) -> Self {
        TlsError::Generate(e)
    }
}

impl From<rustls::Error> for TlsError {
    fn from(e: rustls::Error) -> Self {
        TlsError::Rustls(e)
    }
}

/// The file names inside an auth directory.
pub const VEHICLE_CERT: &str = "vehicle.crt";
pub const VEHICLE_KEY: &str = "vehicle.key";
pub const OPERATOR_CERT: &str = "operator.crt";
pub const OPERATOR_KEY: &str = "operator.key";

/// A certificate with its private key.
#[derive(Debug)]
pub struct Identity {
    pub cert: CertificateDer<'static>,
    pub key: PrivateKeyDer<'static>,
}

impl Clone for Identity {
    fn clone(&self) -> Self {
        Self { cert: self.cert.clone(), key: self.key.clone_key() }
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> TlsError + '_ {
    move |error| TlsError::Io { path: path.to_owned(), error }
}

/// Creates the vehicle and operator identities in `dir` unless they exist. Returns whether it
/// created them.
pub fn ensure_auth_dir(dir: &Path) -> Result<bool, TlsError> {
    let names = [VEHICLE_CERT, VEHICLE_KEY, OPERATOR_CERT, OPERATOR_KEY];
    let present = names.iter().filter(|n| dir.join(n).exists()).count();
    if present == names.len() {
        return Ok(false);
    }
    if present != 0 {
        return Err(TlsError::Incomplete(dir.to_owned()));
    }
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    for (cn, cert, key) in [
        (VEHICLE_SERVER_NAME, VEHICLE_CERT, VEHICLE_KEY),
        ("heliland-operator", OPERATOR_CERT, OPERATOR_KEY),
    ] {
        let (cert_pem, key_pem) = generate_pem(cn)?;
        write_file(&dir.join(key), key_pem.as_bytes(), true)?;
        write_file(&dir.join(cert), cert_pem.as_bytes(), false)?;
    }
    Ok(true)
}

/// A fresh self-signed identity for `name` (ECDSA P-256) as PEM `(cert, key)`.
pub fn generate_pem(name: &str) -> Result<(String, String), TlsError> {
    let key = rcgen::KeyPair::generate()?;
    let mut params = rcgen::CertificateParams::new(vec![name.to_owned()])?;
    params.distinguished_name.push(rcgen::DnType::CommonName, name);
    params.not_before = rcgen::date_time_ymd(2024, 1, 1);
    params.not_after = rcgen::date_time_ymd(4000, 1, 1);
    let cert = params.self_signed(&key)?;
    Ok((cert.pem(), key.serialize_pem()))
}

/// A fresh self-signed identity in memory (tests: an impostor station, a wrong vehicle).
pub fn generate_identity(name: &str) -> Result<Identity, TlsError> {
    let (c, k) = generate_pem(name)?;
    let p = Path::new("<generated>");
    Ok(Identity { cert: parse_cert(p, c.as_bytes())?, key: parse_key(p, k.as_bytes())? })
}

fn write_file(path: &Path, bytes: &[u8], secret: bool) -> Result<(), TlsError> {
    use std::io::Write;
    let mut o = std::fs::OpenOptions::new();
    o.write(true).create_new(true);
    #[cfg(unix)]
    if secret {
        use std::os::unix::fs::OpenOptionsExt;
        o.mode(0o600);
    }
    #[cfg(not(unix))]
    let _ = secret;
    let mut f = o.open(path).map_err(io(path))?;
    f.write_all(bytes).map_err(io(path))
}

fn parse_cert(path: &Path, pem: &[u8]) -> Result<CertificateDer<'static>, TlsError> {
    CertificateDer::from_pem_slice(pem).map_err(|e| TlsError::Pem {
        path: path.to_owned(),
        what: "certificate",
        detail: e.to_string(),
    })
}

fn parse_key(path: &Path, pem: &[u8]) -> Result<PrivateKeyDer<'static>, TlsError> {
    PrivateKeyDer::from_pem_slice(pem).map_err(|e| TlsError::Pem {
        path: path.to_owned(),
        what: "private key",
        detail: e.to_string(),
    })
}

/// Reads a PEM certificate.
pub fn load_cert(path: &Path) -> Result<CertificateDer<'static>, TlsError> {
    let pem = std::fs::read(path).map_err(io(path))?;
    parse_cert(path, &pem)
}

/// Reads a PEM certificate and its PEM private key.
pub fn load_identity(cert: &Path, key: &Path) -> Result<Identity, TlsError> {
    let key_pem = std::fs::read(key).map_err(io(key))?;
    Ok(Identity { cert: load_cert(cert)?, key: parse_key(key, &key_pem)? })
}

/// The vehicle's identity from an auth directory.
pub fn vehicle_identity(dir: &Path) -> Result<Identity, TlsError> {
    load_identity(&dir.join(VEHICLE_CERT), &dir.join(VEHICLE_KEY))
}

/// The operator's identity from an auth directory.
pub fn operator_identity(dir: &Path) -> Result<Identity, TlsError> {
    load_identity(&dir.join(OPERATOR_CERT), &dir.join(OPERATOR_KEY))
}

/// SHA-256 of a certificate's DER bytes.
pub fn fingerprint(cert: &CertificateDer<'_>) -> [u8; 32] {
    let d = ring::digest::digest(&ring::digest::SHA256, cert.as_ref());
    let mut out = [0u8; 32];
    out.copy_from_slice(d.as_ref());
    out
}

/// A fingerprint as 64 lowercase hex digits, the form `airside serve` prints.
pub fn fingerprint_hex(cert: &CertificateDer<'_>) -> String {
    fingerprint(cert).iter().map(|b| format!("{b:02x}")).collect()
}

/// Parses 64 hex digits (colons and spaces allowed, any case).
pub fn parse_fingerprint(s: &str) -> Result<[u8; 32], TlsError> {
    let hex: Vec<u8> = s.bytes().filter(|b| !matches!(b, b':' | b' ')).collect();
    let bad = || TlsError::BadFingerprint(s.to_owned());
    if hex.len() != 64 {
        return Err(bad());
    }
    let mut out = [0u8; 32];
    for (i, pair) in hex.chunks(2).enumerate() {
        let txt = std::str::from_utf8(pair).map_err(|_| bad())?;
        out[i] = u8::from_str_radix(txt, 16).map_err(|_| bad())?;
    }
    Ok(out)
}

// rustls 0.23.48 deprecates the *ring* provider for lacking post-quantum key exchange; the
// project uses *ring* on purpose (aws-lc-rs needs a long C build), see PROTOCOL.md.
#[expect(deprecated, reason = "ring on purpose, see the comment above")]
fn provider() -> Arc<CryptoProvider> {
    Arc::new(rustls::crypto::ring::default_provider())
}

/// Accepts exactly the listed client certificates.
#[derive(Debug)]
struct PinnedClients {
    allowed: Vec<CertificateDer<'static>>,
    provider: Arc<CryptoProvider>,
}

impl ClientCertVerifier for PinnedClients {
    fn root_hint_subjects(&self) -> &[DistinguishedName] {
        &[]
    }

    fn verify_client_cert(
        &self,
        end_entity: &CertificateDer<'_>,
        _intermediates: &[CertificateDer<'_>],
        _now: UnixTime,
    ) -> Result<ClientCertVerified, rustls::Error> {
        if self.allowed.iter().any(|c| c.as_ref() == end_entity.as_ref()) {
            Ok(ClientCertVerified::assertion())
        } else {
            Err(rustls::Error::InvalidCertificate(
                rustls::CertificateError::ApplicationVerificationFailure,
            ))
        }
    }

    fn verify_tls12_signature(
        &self,
        message: &[u8],
        cert: &CertificateDer<'_>,
        dss: &DigitallySignedStruct,
    ) -> Result<HandshakeSignatureValid, rustls::Error> {
        verify_tls12_signature(message, cert, dss, &self.provider.signature_verification_algorithms)
    }

    fn verify_tls13_signature(
        &self,
        message: &[u8],
        cert: &CertificateDer<'_>,
        dss: &DigitallySignedStruct,
    ) -> Result<HandshakeSignatureValid, rustls::Error> {
        verify_tls13_signature(message, cert, dss, &self.provider.signature_verification_algorithms)
    }

    fn supported_verify_schemes(&self) -> Vec<SignatureScheme> {
        self.provider.signature_verification_algorithms.supported_schemes()
    }
}

/// Accepts exactly the server certificate with the pinned SHA-256.
#[derive(Debug)]
struct PinnedServer {
    sha256: [u8; 32],
    provider: Arc<CryptoProvider>,
}

impl ServerCertVerifier for PinnedServer {
    fn verify_server_cert(
        &self,
        end_entity: &CertificateDer<'_>,
        _intermediates: &[CertificateDer<'_>],
        _server_name: &ServerName<'_>,
        _ocsp_response: &[u8],
        _now: UnixTime,
    ) -> Result<ServerCertVerified, rustls::Error> {
        if fingerprint(end_entity) == self.sha256 {
            Ok(ServerCertVerified::assertion())
        } else {
            Err(rustls::Error::InvalidCertificate(
                rustls::CertificateError::ApplicationVerificationFailure,
            ))
        }
    }

    fn verify_tls12_signature(
        &self,
        message: &[u8],
        cert: &CertificateDer<'_>,
        dss: &DigitallySignedStruct,
    ) -> Result<HandshakeSignatureValid, rustls::Error> {
        verify_tls12_signature(message, cert, dss, &self.provider.signature_verification_algorithms)
    }

    fn verify_tls13_signature(
        &self,
        message: &[u8],
        cert: &CertificateDer<'_>,
        dss: &DigitallySignedStruct,
    ) -> Result<HandshakeSignatureValid, rustls::Error> {
        verify_tls13_signature(message, cert, dss, &self.provider.signature_verification_algorithms)
    }

    fn supported_verify_schemes(&self) -> Vec<SignatureScheme> {
        self.provider.signature_verification_algorithms.supported_schemes()
    }
}

/// The QUIC idle timeout: a connection nothing was heard on for this long is dropped by quinn
/// (the session's own link timeout is shorter and acts first).
pub const IDLE_TIMEOUT: Duration = Duration::from_secs(10);

fn transport(bidi: u32, uni: u32) -> Result<Arc<quinn::TransportConfig>, TlsError> {
    let mut t = quinn::TransportConfig::default();
    t.max_concurrent_bidi_streams(quinn::VarInt::from_u32(bidi));
    t.max_concurrent_uni_streams(quinn::VarInt::from_u32(uni));
    t.datagram_receive_buffer_size(Some(64 * 1024));
    t.max_idle_timeout(Some(
        quinn::IdleTimeout::try_from(IDLE_TIMEOUT).map_err(|e| TlsError::Quic(e.to_string()))?,
    ));
    Ok(Arc::new(t))
}

/// The vehicle's endpoint configuration: its identity, the operator certificates it accepts.
pub fn server_config(
    vehicle: Identity,
    operators: Vec<CertificateDer<'static>>,
) -> Result<quinn::ServerConfig, TlsError> {
    let provider = provider();
    let verifier = Arc::new(PinnedClients { allowed: operators, provider: provider.clone() });
    let mut tls = rustls::ServerConfig::builder_with_provider(provider)
        .with_protocol_versions(&[&rustls::version::TLS13])?
        .with_client_cert_verifier(verifier)
        .with_single_cert(vec![vehicle.cert], vehicle.key)?;
    tls.alpn_protocols = vec![ALPN.to_vec()];
    let quic = QuicServerConfig::try_from(tls).map_err(|e| TlsError::Quic(e.to_string()))?;
    let mut cfg = quinn::ServerConfig::with_crypto(Arc::new(quic));
    // A station opens one bidirectional stream (control) and nothing else.
    cfg.transport_config(transport(1, 0)?);
    Ok(cfg)
}

/// A station's endpoint configuration: the operator identity, the pinned vehicle certificate.
pub fn client_config(
    operator: Identity,
    vehicle_sha256: [u8; 32],
) -> Result<quinn::ClientConfig, TlsError> {
    let provider = provider();
    let verifier = Arc::new(PinnedServer { sha256: vehicle_sha256, provider: provider.clone() });
    let mut tls = rustls::ClientConfig::builder_with_provider(provider)
        .with_protocol_versions(&[&rustls::version::TLS13])?
        .dangerous()
        .with_custom_certificate_verifier(verifier)
        .with_client_auth_cert(vec![operator.cert], operator.key)?;
    tls.alpn_protocols = vec![ALPN.to_vec()];
    let quic = QuicClientConfig::try_from(tls).map_err(|e| TlsError::Quic(e.to_string()))?;
    let mut cfg = quinn::ClientConfig::new(Arc::new(quic));
    // The vehicle opens two unidirectional streams (telemetry, camera) and no bidirectional.
    cfg.transport_config(transport(0, 2)?);
    Ok(cfg)
}

/// A station's configuration from an auth directory: operator identity, `vehicle.crt` pinned.
pub fn client_config_from_dir(dir: &Path) -> Result<quinn::ClientConfig, TlsError> {
    let pin = fingerprint(&load_cert(&dir.join(VEHICLE_CERT))?);
    client_config(operator_identity(dir)?, pin)
}

/// The vehicle's configuration from an auth directory.
pub fn server_config_from_dir(dir: &Path) -> Result<quinn::ServerConfig, TlsError> {
    let operator = load_cert(&dir.join(OPERATOR_CERT))?;
    server_config(vehicle_identity(dir)?, vec![operator])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auth_dir_round_trip() {
        let dir = std::env::temp_dir().join(format!("heliland-auth-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        assert!(ensure_auth_dir(&dir).unwrap());
        assert!(!ensure_auth_dir(&dir).unwrap());
        let v = vehicle_identity(&dir).unwrap();
        let hex = fingerprint_hex(&v.cert);
        assert_eq!(parse_fingerprint(&hex).unwrap(), fingerprint(&v.cert));
        server_config_from_dir(&dir).unwrap();
        client_config_from_dir(&dir).unwrap();
        std::fs::remove_file(dir.join(OPERATOR_KEY)).unwrap();
        assert!(matches!(ensure_auth_dir(&dir), Err(TlsError::Incomplete(_))));
        let _ = std::fs::remove_dir_all(&dir);
        assert!(parse_fingerprint("zz").is_err());
    }
}
