//! The uHand firmware's part of connecting the serial link (`docs/teleop/uhand.md` sections
//! 2 and 7): the core's [`SerialLink`](inhand_teleop::transport::serial::SerialLink) opens the
//! port, waits for the Uno's reset (opening the port pulls DTR), then sends this PING frame until
//! a PONG with the firmware's version comes back. The MediaPipe-to-uHand paper (Sec. 3.1) only
//! says the PC talks to the Uno at 115200 baud; the handshake is ours (*assumption*).

use inhand_teleop::transport::serial::Handshake;

use crate::protocol::{Command, Decoder, Reply, Side, Version};

/// PING, then wait for a PONG; bytes before it (a bootloader's noise, other replies) are skipped
/// by the host-side decoder.
#[derive(Clone, Debug)]
pub struct PingHandshake {
    ping: Vec<u8>,
    decoder: Decoder,
    version: Option<Version>,
}

impl PingHandshake {
    pub fn new() -> Self {
        Self {
            ping: Command::Ping.encode(),
            decoder: Decoder::new(Side::Host),
            version: None,
        }
    }

    /// The version of the last PONG, once answered.
    pub fn version(&self) -> Option<Version> {
        self.version
    }
}

impl Default for PingHandshake {
    fn default() -> Self {
        Self::new()
    }
}

impl Handshake for PingHandshake {
    fn ping(&self) -> &[u8] {
        &self.ping
    }

    fn reset(&mut self) {
        self.decoder = Decoder::new(Side::Host);
    }

    fn feed(&mut self, bytes: &[u8]) -> bool {
        for frame in self.decoder.push_all(bytes) {
            if let Ok(Reply::Pong(v)) = Reply::from_frame(&frame) {
                self.version = Some(v);
                return true;
            }
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::encode_frame;

    #[test]
    fn a_pong_after_noise_completes_and_other_replies_do_not() {
        let mut h = PingHandshake::new();
        assert_eq!(h.ping(), Command::Ping.encode().as_slice());
        let pong = encode_frame(0x20, &[1, 0, 0]).unwrap();
        let angles = encode_frame(0x11, &[90; 6]).unwrap();
        assert!(!h.feed(&[0x00, 0xFF, 0xAA]));
        assert!(!h.feed(&angles));
        // Split over two reads.
        assert!(!h.feed(&pong[..4]));
        assert!(h.feed(&pong[4..]));
        assert_eq!(
            h.version(),
            Some(Version {
                major: 1,
                minor: 0,
                patch: 0
            })
        );
        h.reset();
        assert!(!h.feed(&pong[..4]));
    }
}
