//! MAVLink 2 message signing: the secret key in the auth directory (`mavlink.key`), the check of
//! every incoming frame (signature and replay) and the signature of every outgoing one.
//!
//! The signature is the `mavlink` crate's (SHA-256 over key, header, payload, CRC, link id and
//! timestamp, first 48 bits); what this module adds is what the crate's `SigningData` folds into
//! one yes/no: *why* a frame is refused (unsigned, wrong signature, replayed), so each is counted.
//! Timestamps are the signing spec's: 48-bit counts of 10 µs since 2015-01-01 00:00 UTC.

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use mavlink::MAVLinkV2MessageRaw;
use rand::RngCore;

/// The key's file in the auth directory, beside the TLS identities.
pub const KEY_FILE: &str = "mavlink.key";
/// The passphrase the key was made from (the key is its SHA-256), for the ground stations that
/// take a passphrase rather than a key (MAVProxy's `signing key`, QGroundControl).
pub const PASSPHRASE_FILE: &str = "mavlink.passphrase";

/// The incompatibility flag of a signed frame.
pub const IFLAG_SIGNED: u8 = 0x01;

/// A frame of a stream it has not seen before is refused when its timestamp is this far behind
/// the newest one accepted (the spec's one minute, in 10 µs units).
const NEW_STREAM_SLACK: u64 = 60 * 100_000;

/// The 32-byte secret key shared with the ground stations. Its `Debug` shows nothing of it.
#[derive(Clone, PartialEq, Eq)]
pub struct SecretKey([u8; 32]);

impl std::fmt::Debug for SecretKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SecretKey(..)")
    }
}

impl SecretKey {
    pub fn from_bytes(bytes: [u8; 32]) -> Self {
        Self(bytes)
    }

    pub fn bytes(&self) -> &[u8; 32] {
        &self.0
    }

    /// The key from its file's text: 64 hex digits, surrounding white space allowed.
    pub fn from_hex(text: &str) -> Option<Self> {
        let t = text.trim();
        if t.len() != 64 || !t.is_ascii() {
            return None;
        }
        let mut out = [0u8; 32];
        for (i, b) in out.iter_mut().enumerate() {
            *b = u8::from_str_radix(&t[2 * i..2 * i + 2], 16).ok()?;
        }
        Some(Self(out))
    }

    /// The key of a passphrase, as MAVProxy and QGroundControl make it: its SHA-256.
    pub fn from_passphrase(passphrase: &str) -> Self {
        let d = ring::digest::digest(&ring::digest::SHA256, passphrase.as_bytes());
        let mut out = [0u8; 32];
        out.copy_from_slice(d.as_ref());
        Self(out)
    }

    /// 64 lowercase hex digits (for the key file only: never printed).
    pub fn to_hex(&self) -> String {
        self.0.iter().map(|b| format!("{b:02x}")).collect()
    }
}

/// Errors reading or creating the key file.
#[derive(Debug, thiserror::Error)]
pub enum KeyError {
    #[error("{path}: {error}")]
    Io { path: PathBuf, error: std::io::Error },
    #[error("{0}: not a MAVLink signing key (64 hex digits expected)")]
    Malformed(PathBuf),
}

/// The key in `dir`, created when there is none: a random passphrase (32 hex digits, 128 bits)
/// in [`PASSPHRASE_FILE`] and its SHA-256 in [`KEY_FILE`], both mode 0600. Returns the key and
/// whether it was created now. A key file written by hand (with no passphrase) is used as it is.
pub fn load_or_create_key(dir: &Path) -> Result<(SecretKey, bool), KeyError> {
    let path = dir.join(KEY_FILE);
    let io = |error| KeyError::Io { path: path.clone(), error };
    match std::fs::read_to_string(&path) {
        Ok(text) => {
            let key =
                SecretKey::from_hex(&text).ok_or_else(|| KeyError::Malformed(path.clone()))?;
            Ok((key, false))
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            std::fs::create_dir_all(dir).map_err(io)?;
            let mut bytes = [0u8; 16];
            // ThreadRng is a CSPRNG seeded from the operating system.
            rand::rng().fill_bytes(&mut bytes);
            let passphrase: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
            let key = SecretKey::from_passphrase(&passphrase);
            write_secret(&dir.join(PASSPHRASE_FILE), &passphrase)?;
            write_secret(&path, &key.to_hex())?;
            Ok((key, true))
        }
        Err(e) => Err(io(e)),
    }
}

/// Writes a new file readable by its owner only.
fn write_secret(path: &Path, text: &str) -> Result<(), KeyError> {
    let io = |error| KeyError::Io { path: path.to_path_buf(), error };
    let mut o = std::fs::OpenOptions::new();
    o.write(true).create_new(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        o.mode(0o600);
    }
    let mut f = o.open(path).map_err(io)?;
    f.write_all(format!("{text}\n").as_bytes()).map_err(io)
}

/// The signing clock now: 10 µs units since 2015-01-01 00:00 UTC.
pub fn timestamp_now() -> u64 {
    const EPOCH_2015_S: u64 = 1_420_070_400;
    let us = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64);
    us.saturating_sub(EPOCH_2015_S * 1_000_000) / 10
}

/// What the check of an incoming frame found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Signed with the key, newer than the last frame of its stream.
    Signed,
    /// Not signed at all.
    Unsigned,
    /// Signed, but not with the key (or altered on the way).
    BadSignature,
    /// Signed with the key, but not newer than its stream's last frame (or, from a stream not
    /// seen before, over a minute older than the newest frame accepted): a replay.
    Replayed,
}

/// Checks incoming frames: one per endpoint, remembering the last timestamp of each stream
/// (link id, system, component), as the spec asks.
#[derive(Debug)]
pub struct Verifier {
    key: SecretKey,
    streams: HashMap<(u8, u32, u8), u64>,
    newest: u64,
}

impl Verifier {
    pub fn new(key: SecretKey) -> Self {
        Self { key, streams: HashMap::new(), newest: 0 }
    }

    /// Checks one frame (its CRC already checked), at signing time `now`.
    pub fn check(&mut self, raw: &MAVLinkV2MessageRaw, now: u64) -> Verdict {
        if raw.incompatibility_flags() & IFLAG_SIGNED == 0 {
            return Verdict::Unsigned;
        }
        let mut sig = [0u8; 6];
        raw.calculate_signature(self.key.bytes(), &mut sig);
        // The signature first: a forged frame must not move a stream's timestamp, nor be told
        // apart from a replay.
        if sig != raw.signature_value() {
            return Verdict::BadSignature;
        }
        let ts = raw.signature_timestamp();
        let stream = (raw.signature_link_id(), raw.system_id(), raw.component_id());
        self.newest = self.newest.max(now);
        let fresh = match self.streams.get(&stream) {
            Some(&last) => ts > last,
            None => ts + NEW_STREAM_SLACK >= self.newest,
        };
        if !fresh {
            return Verdict::Replayed;
        }
        self.streams.insert(stream, ts);
        self.newest = self.newest.max(ts);
        Verdict::Signed
    }
}

/// Signs outgoing frames with the key, on a timestamp that never goes back (the spec: at least
/// one more than the last one used, even when the clock stands still or steps back).
#[derive(Debug)]
pub struct Signer {
    key: SecretKey,
    link_id: u8,
    last: u64,
}

impl Signer {
    pub fn new(key: SecretKey, link_id: u8) -> Self {
        Self { key, link_id, last: 0 }
    }

    /// Fills in the signature of a frame serialised for signing (its signed flag set).
    pub fn sign(&mut self, raw: &mut MAVLinkV2MessageRaw, now: u64) {
        self.last = now.max(self.last + 1);
        let ts = self.last.to_le_bytes();
        raw.signature_timestamp_bytes_mut().copy_from_slice(&ts[..6]);
        *raw.signature_link_id_mut() = self.link_id;
        let mut sig = [0u8; 6];
        raw.calculate_signature(self.key.bytes(), &mut sig);
        raw.signature_value_mut().copy_from_slice(&sig);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::MavHeader;
    use mavlink::dialects::common::{MavMessage, SYSTEM_TIME_DATA};

    fn key(b: u8) -> SecretKey {
        SecretKey::from_bytes([b; 32])
    }

    fn frame(sys: u8, signer: Option<(&mut Signer, u64)>) -> MAVLinkV2MessageRaw {
        let mut raw = MAVLinkV2MessageRaw::new();
        let header = MavHeader { system_id: u32::from(sys), component_id: 190, sequence: 0 };
        let msg = MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA::default());
        match signer {
            Some((s, now)) => {
                raw.serialize_message_for_signing(header, &msg);
                s.sign(&mut raw, now);
            }
            None => raw.serialize_message(header, &msg),
        }
        raw
    }

    #[test]
    fn a_frame_signed_with_the_key_passes_once() {
        let mut s = Signer::new(key(7), 0);
        let mut v = Verifier::new(key(7));
        let now = timestamp_now();
        let f = frame(255, Some((&mut s, now)));
        assert!(f.has_valid_crc::<MavMessage>());
        assert_eq!(v.check(&f, now), Verdict::Signed);
        // The same bytes again: a replay.
        assert_eq!(v.check(&f, now), Verdict::Replayed);
        let g = frame(255, Some((&mut s, now)));
        assert_eq!(v.check(&g, now), Verdict::Signed, "a later frame of the stream");
    }

    #[test]
    fn unsigned_and_wrongly_signed_frames_are_told_apart() {
        let mut v = Verifier::new(key(7));
        let now = timestamp_now();
        assert_eq!(v.check(&frame(255, None), now), Verdict::Unsigned);
        let mut other = Signer::new(key(8), 0);
        assert_eq!(v.check(&frame(255, Some((&mut other, now))), now), Verdict::BadSignature);
        // A flipped payload bit breaks the signature.
        let mut s = Signer::new(key(7), 0);
        let mut f = frame(255, Some((&mut s, now)));
        f.as_mut_slice()[12] ^= 1;
        assert_eq!(v.check(&f, now), Verdict::BadSignature);
    }

    #[test]
    fn a_new_stream_more_than_a_minute_old_is_a_replay() {
        let mut v = Verifier::new(key(7));
        let now = timestamp_now();
        let mut s = Signer::new(key(7), 0);
        let old = frame(9, Some((&mut s, now - 2 * NEW_STREAM_SLACK)));
        assert_eq!(v.check(&old, now), Verdict::Replayed);
        let recent = frame(10, Some((&mut s, now - NEW_STREAM_SLACK / 2)));
        assert_eq!(v.check(&recent, now), Verdict::Signed);
    }

    #[test]
    fn the_signer_never_goes_back() {
        let mut s = Signer::new(key(1), 3);
        let a = frame(1, Some((&mut s, 1000)));
        let b = frame(1, Some((&mut s, 10)));
        assert!(b.signature_timestamp() > a.signature_timestamp());
        assert_eq!(b.signature_link_id(), 3);
    }

    #[test]
    fn the_key_file_is_made_once_private_and_read_back() {
        let dir = std::env::temp_dir().join(format!("heliland-mavkey-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let (k, created) = load_or_create_key(&dir).unwrap();
        assert!(created);
        let text = std::fs::read_to_string(dir.join(KEY_FILE)).unwrap();
        assert_eq!(text.trim().len(), 64);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(dir.join(KEY_FILE)).unwrap().permissions().mode();
            assert_eq!(mode & 0o777, 0o600);
        }
        let pass = std::fs::read_to_string(dir.join(PASSPHRASE_FILE)).unwrap();
        assert_eq!(SecretKey::from_passphrase(pass.trim()), k, "the key is the passphrase's");
        let (again, created) = load_or_create_key(&dir).unwrap();
        assert!(!created);
        assert_eq!(k, again);
        assert_eq!(format!("{k:?}"), "SecretKey(..)");
        std::fs::write(dir.join(KEY_FILE), "not a key\n").unwrap();
        assert!(matches!(load_or_create_key(&dir), Err(KeyError::Malformed(_))));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// The key of a passphrase is its SHA-256 (the FIPS 180-2 vector of "abc").
    #[test]
    fn a_passphrase_key_is_its_sha256() {
        let k = SecretKey::from_passphrase("abc");
        assert_eq!(k.to_hex(), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    }

    #[test]
    fn hex_round_trips_and_refuses_junk() {
        let k = key(0xab);
        assert_eq!(SecretKey::from_hex(&k.to_hex()), Some(k));
        assert_eq!(SecretKey::from_hex("ab"), None);
        assert_eq!(SecretKey::from_hex(&"zz".repeat(32)), None);
    }
}
