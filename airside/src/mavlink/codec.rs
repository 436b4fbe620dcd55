//! MAVLink 2 frames in and out of UDP datagrams: splitting a datagram into frames (CRC and
//! message id checked, everything else counted and dropped), decoding them into the common
//! dialect, and encoding (always signed) what the vehicle sends.

use mavlink::dialects::common::{MavMessage, MavSeverity, STATUSTEXT_DATA};
use mavlink::{MAVLinkV2MessageRaw, MavHeader, MavlinkVersion, Message};

use super::signing::{IFLAG_SIGNED, Signer};

/// The MAVLink 2 start byte.
const STX_V2: u8 = 0xFD;
/// Start byte, nine header bytes; the CRC; the signature.
const HEADER_BYTES: usize = 10;
const CRC_BYTES: usize = 2;
const SIGNATURE_BYTES: usize = 13;

/// What splitting one datagram found besides its frames.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct Junk {
    /// Bytes that were not part of a MAVLink 2 frame with a good CRC (MAVLink 1 included: it
    /// cannot be signed).
    pub bad_bytes: usize,
    /// Frames whose message id the common dialect does not have.
    pub unknown_ids: usize,
}

/// The MAVLink 2 frames of a datagram, in order, each with a good CRC and a known message id.
pub fn split_datagram(buf: &[u8]) -> (Vec<MAVLinkV2MessageRaw>, Junk) {
    let mut frames = Vec::new();
    let mut junk = Junk::default();
    let mut i = 0;
    while i < buf.len() {
        if buf[i] != STX_V2 || buf.len() - i < HEADER_BYTES + CRC_BYTES {
            junk.bad_bytes += 1;
            i += 1;
            continue;
        }
        let payload = usize::from(buf[i + 1]);
        let iflags = buf[i + 2];
        // Only the signed flag is known here (a 32-bit system id is no part of MAVLink 2).
        let signed = iflags & IFLAG_SIGNED != 0;
        let len = HEADER_BYTES + payload + CRC_BYTES + if signed { SIGNATURE_BYTES } else { 0 };
        if iflags & !IFLAG_SIGNED != 0 || buf.len() - i < len {
            junk.bad_bytes += 1;
            i += 1;
            continue;
        }
        let id = u32::from_le_bytes([buf[i + 7], buf[i + 8], buf[i + 9], 0]);
        let mut raw = MAVLinkV2MessageRaw::new();
        raw.as_mut_slice()[..len].copy_from_slice(&buf[i..i + len]);
        if MavMessage::default_message_from_id(id).is_none() {
            // The CRC of an unknown message cannot be checked (its extra byte is unknown):
            // counted as unknown when the rest of the frame fits, and skipped whole.
            junk.unknown_ids += 1;
            i += len;
            continue;
        }
        if !raw.has_valid_crc::<MavMessage>() {
            junk.bad_bytes += 1;
            i += 1;
            continue;
        }
        frames.push(raw);
        i += len;
    }
    (frames, junk)
}

/// The message of a frame (`None`: a payload the dialect refuses, such as a bad enum value).
pub fn decode(raw: &MAVLinkV2MessageRaw) -> Option<MavMessage> {
    MavMessage::parse(MavlinkVersion::V2, raw.message_id(), raw.payload()).ok()
}

/// Who the vehicle is on MAVLink, and its frames' sequence counter.
#[derive(Debug)]
pub struct Sender {
    pub system_id: u8,
    pub component_id: u8,
    seq: u8,
    signer: Signer,
}

impl Sender {
    pub fn new(system_id: u8, component_id: u8, signer: Signer) -> Self {
        Self { system_id, component_id, seq: 0, signer }
    }

    /// One message as a signed MAVLink 2 frame.
    pub fn encode(&mut self, msg: &MavMessage, now: u64) -> Vec<u8> {
        let header = MavHeader {
            system_id: u32::from(self.system_id),
            component_id: self.component_id,
            sequence: self.seq,
        };
        self.seq = self.seq.wrapping_add(1);
        let mut raw = MAVLinkV2MessageRaw::new();
        raw.serialize_message_for_signing(header, msg);
        self.signer.sign(&mut raw, now);
        raw.raw_bytes().to_vec()
    }
}

/// A text as STATUSTEXT messages: one when it fits the 50 bytes (id 0), else chunks of 50
/// under `id` (non-zero), with an empty chunk after a last one that is full (the spec's end
/// mark). Cut at bytes, as the spec's receivers join them.
pub fn statustext_chunks(severity: MavSeverity, text: &str, id: u16) -> Vec<MavMessage> {
    let bytes = text.as_bytes();
    let msg = |chunk: &[u8], seq: usize| {
        let mut t = [0u8; 50];
        t[..chunk.len()].copy_from_slice(chunk);
        MavMessage::STATUSTEXT(STATUSTEXT_DATA {
            severity,
            text: t.into(),
            id: if bytes.len() > 50 { id } else { 0 },
            chunk_seq: seq as u8,
        })
    };
    if bytes.len() <= 50 {
        return vec![msg(bytes, 0)];
    }
    let mut out: Vec<MavMessage> = bytes.chunks(50).enumerate().map(|(i, c)| msg(c, i)).collect();
    if bytes.len().is_multiple_of(50) {
        out.push(msg(&[], out.len()));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mavlink::signing::SecretKey;
    use mavlink::dialects::common::SYSTEM_TIME_DATA;

    fn sender() -> Sender {
        Sender::new(1, 1, Signer::new(SecretKey::from_bytes([3; 32]), 0))
    }

    #[test]
    fn frames_come_back_out_of_a_datagram_with_junk_counted() {
        let mut s = sender();
        let a = s.encode(
            &MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA { time_boot_ms: 5, ..Default::default() }),
            100,
        );
        let b = s.encode(
            &MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA { time_boot_ms: 6, ..Default::default() }),
            101,
        );
        let mut buf = b"hello".to_vec();
        buf.extend_from_slice(&a);
        buf.extend_from_slice(&[0xFD, 0x01]);
        buf.extend_from_slice(&b);
        let (frames, junk) = split_datagram(&buf);
        assert_eq!(frames.len(), 2);
        assert_eq!(junk.bad_bytes, 7);
        match decode(&frames[1]) {
            Some(MavMessage::SYSTEM_TIME(p)) => assert_eq!(p.time_boot_ms, 6),
            other => panic!("{other:?}"),
        }
        assert_eq!(frames[0].system_id(), 1);
    }

    #[test]
    fn a_flipped_bit_fails_the_crc_and_an_unknown_id_is_counted() {
        let mut s = sender();
        let mut a = s.encode(&MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA::default()), 100);
        a[12] ^= 0x40;
        let (frames, junk) = split_datagram(&a);
        assert!(frames.is_empty());
        assert!(junk.bad_bytes > 0);
        let mut u = s.encode(&MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA::default()), 100);
        // Message id 0xFFFFFF does not exist.
        u[7..10].copy_from_slice(&[0xff, 0xff, 0xff]);
        let (frames, junk) = split_datagram(&u);
        assert!(frames.is_empty());
        assert_eq!(junk.unknown_ids, 1);
    }

    #[test]
    fn a_long_text_is_cut_into_chunks_under_one_id() {
        let sev = MavSeverity::MAV_SEVERITY_INFO;
        let one = statustext_chunks(sev, "short", 7);
        let [MavMessage::STATUSTEXT(s)] = one.as_slice() else { panic!("{one:?}") };
        assert_eq!((s.id, s.chunk_seq, s.text.to_str().unwrap()), (0, 0, "short"));
        let text = "x".repeat(120);
        let many = statustext_chunks(sev, &text, 7);
        assert_eq!(many.len(), 3);
        let joined: String = many
            .iter()
            .map(|m| match m {
                MavMessage::STATUSTEXT(s) => {
                    assert_eq!(s.id, 7);
                    s.text.to_str().unwrap().to_string()
                }
                _ => panic!(),
            })
            .collect();
        assert_eq!(joined, text);
        assert_eq!(
            statustext_chunks(sev, &"y".repeat(100), 3).len(),
            3,
            "ends with an empty chunk"
        );
    }

    #[test]
    fn random_bytes_never_panic() {
        let mut x: u32 = 12345;
        for _ in 0..2000 {
            let n = (x % 300) as usize;
            let buf: Vec<u8> = (0..n)
                .map(|_| {
                    x = x.wrapping_mul(1_103_515_245).wrapping_add(12345);
                    if x.is_multiple_of(7) { STX_V2 } else { (x >> 16) as u8 }
                })
                .collect();
            let (frames, _) = split_datagram(&buf);
            for f in &frames {
                let _ = decode(f);
            }
        }
    }
}
