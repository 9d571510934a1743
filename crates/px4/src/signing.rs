//! MAVLink 2 message signing and the wire format around it: the secret key and its file,
//! encoding a frame (signed when a signer is given), decoding a datagram into frames that each
//! say whether their signature verified, SETUP_SIGNING, and which messages a keyed PX4 takes
//! unsigned.
//!
//! The HMAC (SHA-256 over key, header, payload, CRC, link id and timestamp) and the replay check
//! (a timestamp per link id, system and component that must grow; a new stream may not be more
//! than a minute older than the newest timestamp seen) are the `mavlink` crate's
//! ([`SigningData`]). Timestamps of what is signed come from the wall clock (10 µs units since
//! 2015, as the MAVLink spec asks) and never go back within a process, so they also grow
//! across restarts.

use crate::ids::AUTOPILOT_COMPONENT_ID;
use mavlink::dialects::common::{MavMessage, SETUP_SIGNING_DATA};
use mavlink::error::MessageReadError;
use mavlink::{MAVLinkMessageRaw, MavHeader, MavlinkReader, MavlinkVersion, Message, SigningConfig, SigningData};
use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Length of the secret key (bytes).
pub const KEY_LEN: usize = 32;

/// The 32-byte secret shared by the executor and the vehicles. Its `Debug` does not show it,
/// so it cannot end up in a log or report by accident.
#[derive(Clone, PartialEq, Eq)]
pub struct SigningKey([u8; KEY_LEN]);

impl fmt::Debug for SigningKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("SigningKey(<secret>)")
    }
}

#[derive(Debug, thiserror::Error)]
pub enum KeyError {
    #[error("signing key {}: cannot read it: {source}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("signing key {}: readable by group or others (mode {mode:03o}); `chmod 600` it", path.display())]
    Exposed { path: PathBuf, mode: u32 },
    #[error("signing key {}: expected 64 hexadecimal characters or 32 raw bytes, not all zero ({found})", path.display())]
    Malformed { path: PathBuf, found: String },
    #[error("signing key {}: cannot create it: {source}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl SigningKey {
    /// Reads a key file: 64 hex characters (surrounding whitespace allowed) or exactly 32 raw
    /// bytes. Refused when group or others may read it, or when the key is all zero (PX4 reads
    /// an all-zero key as "signing disabled").
    pub fn from_file(path: &Path) -> Result<SigningKey, KeyError> {
        let read = |source| KeyError::Read { path: path.to_owned(), source };
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(path).map_err(read)?.permissions().mode() & 0o777;
            if mode & 0o077 != 0 {
                return Err(KeyError::Exposed { path: path.to_owned(), mode });
            }
        }
        let bytes = std::fs::read(path).map_err(read)?;
        Self::parse(&bytes)
            .ok_or_else(|| KeyError::Malformed { path: path.to_owned(), found: format!("{} bytes", bytes.len()) })
    }

    fn parse(bytes: &[u8]) -> Option<SigningKey> {
        let mut key = [0u8; KEY_LEN];
        if bytes.len() == KEY_LEN {
            key.copy_from_slice(bytes);
        } else {
            let text = std::str::from_utf8(bytes).ok()?.trim();
            if text.len() != 2 * KEY_LEN || !text.is_ascii() {
                return None;
            }
            for (i, byte) in key.iter_mut().enumerate() {
                *byte = u8::from_str_radix(&text[2 * i..2 * i + 2], 16).ok()?;
            }
        }
        (key != [0; KEY_LEN]).then_some(SigningKey(key))
    }

    /// A fresh key from the operating system's random source.
    pub fn generate() -> SigningKey {
        use rand::RngCore;
        let mut key = [0u8; KEY_LEN];
        while key == [0; KEY_LEN] {
            rand::rngs::OsRng.fill_bytes(&mut key);
        }
        SigningKey(key)
    }

    /// Writes the key as 64 hex characters to a new file that only its owner may read (0600,
    /// set when it is created, so it is never readable by others); refuses to overwrite.
    pub fn write_new(&self, path: &Path) -> Result<(), KeyError> {
        let mut options = std::fs::OpenOptions::new();
        options.write(true).create_new(true);
        #[cfg(unix)]
        std::os::unix::fs::OpenOptionsExt::mode(&mut options, 0o600);
        let hex: String = self.0.iter().map(|b| format!("{b:02x}")).collect();
        options
            .open(path)
            .and_then(|mut f| writeln!(f, "{hex}"))
            .map_err(|source| KeyError::Write { path: path.to_owned(), source })
    }

    /// Signs everything sent with `link_id` and accepts only validly signed frames: the policy
    /// for unsigned ones is the caller's.
    pub fn signer(&self, link_id: u8) -> SigningData {
        SigningData::from_config(SigningConfig::new(self.0, link_id, true, false))
    }
}

/// MAVLink signature timestamps: 10 µs units since 2015-01-01 00:00 UTC (the spec's epoch).
pub fn timestamp_now() -> u64 {
    const EPOCH_2015_S: u64 = 1_420_070_400;
    let unix = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    (unix.as_micros() / 10) as u64 - EPOCH_2015_S * 100_000
}

/// SETUP_SIGNING for `target_system`'s autopilot: install `key` (starting at the current
/// timestamp), or with `None` the blank key and timestamp 0 that switch signing off.
pub fn setup_signing(target_system: u8, key: Option<&SigningKey>) -> MavMessage {
    MavMessage::SETUP_SIGNING(SETUP_SIGNING_DATA {
        initial_timestamp: key.map_or(0, |_| timestamp_now()),
        target_system,
        target_component: AUTOPILOT_COMPONENT_ID,
        secret_key: key.map_or([0; KEY_LEN], |k| k.0),
    })
}

/// What a SETUP_SIGNING asks for: a key, or (blank key and timestamp 0) no signing. As PX4's
/// `check_for_signing` (`src/modules/mavlink/mavlink_sign_control.cpp`), a blank key with a
/// non-zero timestamp is a key.
pub fn requested_key(setup: &SETUP_SIGNING_DATA) -> Option<SigningKey> {
    let blank = setup.initial_timestamp == 0 && setup.secret_key == [0; KEY_LEN];
    (!blank).then_some(SigningKey(setup.secret_key))
}

/// What a received frame's signature says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signature {
    /// Not signed (MAVLink 1, or MAVLink 2 without the signed flag).
    Unsigned,
    /// Signed, and verified with our key: not a replay.
    Valid,
    /// Signed, but the signature does not verify or the timestamp is not newer than the last
    /// one of its stream (a replay).
    Invalid,
    /// Signed, but we have no key to check it.
    Unchecked,
}

/// One decoded frame.
#[derive(Debug, Clone)]
pub struct Frame {
    pub header: MavHeader,
    pub msg: MavMessage,
    pub signature: Signature,
}

/// Every CRC-valid MAVLink 1/2 frame in a datagram with its [`Signature`] (checked with
/// `verifier`), and a count of what was unusable: frames that do not parse (unknown message,
/// bad enum value), or 1 for a datagram without any frame. Junk between frames and frames with
/// a bad CRC are skipped by the reader itself.
pub fn decode(datagram: &[u8], verifier: Option<&SigningData>) -> (Vec<Frame>, u64) {
    let mut reader = MavlinkReader::new(datagram);
    let (mut frames, mut malformed) = (Vec::new(), 0);
    loop {
        let raw = match reader.read_any_raw_message::<MavMessage>() {
            Ok(raw) => raw,
            // The end of the datagram; a truncated last frame ends here too.
            Err(MessageReadError::Io(_)) => break,
            Err(MessageReadError::Parse(_)) => {
                malformed += 1;
                continue;
            }
        };
        let (version, signature) = match &raw {
            MAVLinkMessageRaw::V1(_) => (MavlinkVersion::V1, Signature::Unsigned),
            MAVLinkMessageRaw::V2(v2) => {
                let signed = v2.incompatibility_flags() & mavlink::consts::v2::IFLAG_SIGNED != 0;
                let signature = match (signed, verifier) {
                    (false, _) => Signature::Unsigned,
                    (true, None) => Signature::Unchecked,
                    (true, Some(v)) if v.verify_signature(v2) => Signature::Valid,
                    (true, Some(_)) => Signature::Invalid,
                };
                (MavlinkVersion::V2, signature)
            }
        };
        match MavMessage::parse(version, raw.message_id(), raw.payload()) {
            Ok(msg) => frames.push(Frame {
                header: MavHeader {
                    system_id: raw.system_id(),
                    component_id: raw.component_id(),
                    sequence: raw.sequence(),
                },
                msg,
                signature,
            }),
            Err(_) => malformed += 1,
        }
    }
    if frames.is_empty() && malformed == 0 && !datagram.is_empty() {
        malformed = 1; // no frame start at all
    }
    (frames, malformed)
}

/// One MAVLink 2 frame of `msg` from `header`, signed with `signer` when given.
pub fn encode(header: MavHeader, msg: &MavMessage, signer: Option<&SigningData>) -> Option<Vec<u8>> {
    let mut buf = Vec::with_capacity(mavlink::consts::MAX_FRAME_SIZE);
    match mavlink::write_versioned_msg_signed(&mut buf, MavlinkVersion::V2, header, msg, signer) {
        Ok(_) => Some(buf),
        Err(e) => {
            tracing::error!(message = msg.message_name(), "cannot encode: {e}");
            None
        }
    }
}

/// Whether a vehicle with a key acts on `msg` unsigned: HEARTBEAT (link discovery) and
/// RADIO_STATUS (radios cannot sign) only, as PX4's spec-aligned signing does
/// (PX4-Autopilot `src/modules/mavlink/mavlink_sign_control.cpp`, `unsigned_messages` and
/// `accept_unsigned`; ADSB_VEHICLE and COLLISION only on a traffic link, which the stub has not).
pub fn accepted_unsigned(msg: &MavMessage) -> bool {
    matches!(msg, MavMessage::HEARTBEAT(_) | MavMessage::RADIO_STATUS(_))
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::{COMMAND_LONG_DATA, HEARTBEAT_DATA};

    fn key(byte: u8) -> SigningKey {
        SigningKey([byte; KEY_LEN])
    }

    fn header(system_id: u8) -> MavHeader {
        MavHeader { system_id: system_id.into(), component_id: 1, sequence: 0 }
    }

    #[test]
    fn decode_keeps_valid_frames_and_counts_garbage() {
        let frame = |system_id: u8, sequence| {
            let header = MavHeader { system_id: system_id.into(), component_id: 1, sequence };
            encode(header, &MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()), None).unwrap()
        };
        let mut datagram = b"junk".to_vec();
        datagram.extend(frame(2, 7));
        let mut bad_crc = frame(3, 8);
        *bad_crc.last_mut().unwrap() ^= 0xFF;
        datagram.extend(&bad_crc);
        datagram.extend(frame(3, 9));
        datagram.extend([0xFD, 9, 0]); // truncated
        let (frames, malformed) = decode(&datagram, None);
        // The reader skips a frame with a bad CRC and resynchronises on the next one.
        assert_eq!(frames.iter().map(|f| f.header.sequence).collect::<Vec<_>>(), [7, 9]);
        assert_eq!((frames[1].header.system_id, frames[1].header.component_id), (3, 1));
        assert_eq!(malformed, 0);
        assert_eq!(decode(b"no mavlink here", None).0.len(), 0);
        assert_eq!(decode(b"no mavlink here", None).1, 1);
        assert_eq!(decode(&[0xFD; 300], None).0.len(), 0, "no panic on magic-only junk");
    }

    #[test]
    fn key_text_and_raw_forms() {
        let hex = "00112233445566778899aabbccddeeff00112233445566778899AABBCCDDEEFF\n";
        let k = SigningKey::parse(hex.as_bytes()).unwrap();
        assert_eq!(k.0[1], 0x11);
        assert_eq!(k.0[31], 0xff);
        assert_eq!(SigningKey::parse(&[7u8; 32]), Some(key(7)));
        assert_eq!(SigningKey::parse(&[0u8; 32]), None, "all zero is 'disabled' to PX4");
        assert_eq!(SigningKey::parse(&hex.as_bytes()[..63]), None);
        assert_eq!(SigningKey::parse("zz".repeat(32).as_bytes()), None);
        assert_eq!(format!("{:?}", key(9)), "SigningKey(<secret>)");
    }

    #[cfg(unix)]
    #[test]
    fn key_files_are_private_and_checked() {
        use std::os::unix::fs::PermissionsExt;
        let dir = std::env::temp_dir().join(format!("swarm-px4-key-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("key");
        let _ = std::fs::remove_file(&path);
        let k = SigningKey::generate();
        k.write_new(&path).unwrap();
        let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600);
        assert_eq!(SigningKey::from_file(&path).unwrap(), k);
        assert!(matches!(k.write_new(&path), Err(KeyError::Write { .. })), "never overwritten");
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o644)).unwrap();
        let e = SigningKey::from_file(&path).unwrap_err();
        assert!(matches!(e, KeyError::Exposed { mode: 0o644, .. }), "{e}");
        assert!(e.to_string().contains(&path.display().to_string()));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn signatures_verify_only_with_the_key_and_only_once() {
        let msg = MavMessage::HEARTBEAT(HEARTBEAT_DATA::default());
        let sender = key(1).signer(3);
        let signed = encode(header(2), &msg, Some(&sender)).unwrap();
        let unsigned = encode(header(2), &msg, None).unwrap();
        let verdict = |bytes: &[u8], v: &SigningData| decode(bytes, Some(v)).0[0].signature;
        let receiver = key(1).signer(0);
        assert_eq!(verdict(&signed, &receiver), Signature::Valid);
        assert_eq!(verdict(&signed, &receiver), Signature::Invalid, "a replay");
        assert_eq!(verdict(&signed, &key(2).signer(0)), Signature::Invalid, "another key");
        assert_eq!(verdict(&unsigned, &receiver), Signature::Unsigned);
        assert_eq!(decode(&signed, None).0[0].signature, Signature::Unchecked);
        let mut forged = encode(header(2), &msg, Some(&sender)).unwrap();
        *forged.last_mut().unwrap() ^= 1; // the signature (outside the CRC)
        assert_eq!(verdict(&forged, &receiver), Signature::Invalid);
        let later = encode(header(2), &msg, Some(&sender)).unwrap();
        assert_eq!(verdict(&later, &receiver), Signature::Valid, "newer timestamps pass");
    }

    #[test]
    fn setup_signing_carries_the_key_or_switches_signing_off() {
        let MavMessage::SETUP_SIGNING(install) = setup_signing(4, Some(&key(5))) else { unreachable!() };
        assert_eq!((install.target_system, install.target_component), (4, 1));
        assert_eq!(requested_key(&install), Some(key(5)));
        // 2026 is about 3.8e13 units of 10 µs after 2015.
        assert!((3.0e13..5.0e13).contains(&(install.initial_timestamp as f64)), "{}", install.initial_timestamp);
        let MavMessage::SETUP_SIGNING(off) = setup_signing(4, None) else { unreachable!() };
        assert_eq!(requested_key(&off), None);
        let zero_with_time = SETUP_SIGNING_DATA { initial_timestamp: 1, ..off };
        assert_eq!(requested_key(&zero_with_time), Some(SigningKey([0; KEY_LEN])));
    }

    #[test]
    fn only_heartbeat_and_radio_status_pass_unsigned() {
        assert!(accepted_unsigned(&MavMessage::HEARTBEAT(HEARTBEAT_DATA::default())));
        assert!(!accepted_unsigned(&MavMessage::COMMAND_LONG(COMMAND_LONG_DATA::default())));
    }
}
