//! Frame authentication after MAVLink 2's signing: a 48-bit timestamp (10 µs units, strictly
//! increasing per sender) and a 48-bit truncated HMAC-SHA256 over the frame, and per-sender
//! replay rejection.

use hmac::{Hmac, Mac};
use sha2::Sha256;

/// Signature block: 6 bytes of timestamp, 6 bytes of MAC.
pub const SIGNATURE_LEN: usize = 12;
/// Timestamps remembered per sender for replay rejection.
pub const REPLAY_WINDOW: usize = 32;

/// A shared secret key (32 bytes, as MAVLink 2).
#[derive(Clone, PartialEq, Eq)]
pub struct MacKey(pub [u8; 32]);

impl core::fmt::Debug for MacKey {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("MacKey(..)")
    }
}

impl MacKey {
    /// The first 6 bytes of HMAC-SHA256(key, `signed`).
    pub fn tag(&self, signed: &[u8]) -> [u8; 6] {
        // `new_from_slice` only fails for key lengths HMAC cannot take; 32 bytes always works.
        let mut tag = [0u8; 6];
        if let Ok(mut mac) = Hmac::<Sha256>::new_from_slice(&self.0) {
            mac.update(signed);
            let full = mac.finalize().into_bytes();
            tag.copy_from_slice(&full[..6]);
        }
        tag
    }

    /// Constant-time comparison of `tag` with the MAC of `signed`.
    pub fn verify(&self, signed: &[u8], tag: &[u8]) -> bool {
        let expected = self.tag(signed);
        tag.len() == 6 && expected.iter().zip(tag).fold(0u8, |acc, (a, b)| acc | (a ^ b)) == 0
    }
}

/// Why a timestamp was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ReplayError {
    /// Seen before, or older than every remembered timestamp of that sender.
    Replayed,
    /// More senders than the guard has room for.
    TooManySenders,
}

/// Per sender, the [`REPLAY_WINDOW`] highest timestamps accepted: a timestamp is fresh when it
/// is not among them and above the lowest (reordering inside the window is tolerated).
#[derive(Debug, Clone, Default)]
pub struct ReplayGuard<const SENDERS: usize> {
    senders: heapless::Vec<(u8, heapless::Vec<u64, REPLAY_WINDOW>), SENDERS>,
}

impl<const SENDERS: usize> ReplayGuard<SENDERS> {
    /// A guard that has seen nothing.
    pub const fn new() -> Self {
        Self { senders: heapless::Vec::new() }
    }

    /// Checks `timestamp` from `agent` without recording it.
    pub fn check(&self, agent: u8, timestamp: u64) -> Result<(), ReplayError> {
        match self.senders.iter().find(|(a, _)| *a == agent) {
            Some((_, seen)) => {
                let lowest = seen.iter().copied().min().unwrap_or(0);
                let full = seen.len() == REPLAY_WINDOW;
                if seen.contains(&timestamp) || (full && timestamp <= lowest) {
                    Err(ReplayError::Replayed)
                } else {
                    Ok(())
                }
            }
            None if self.senders.len() == SENDERS => Err(ReplayError::TooManySenders),
            None => Ok(()),
        }
    }

    /// Records `timestamp` (after [`check`](Self::check) passed and the frame was accepted).
    pub fn accept(&mut self, agent: u8, timestamp: u64) -> Result<(), ReplayError> {
        self.check(agent, timestamp)?;
        let index = match self.senders.iter().position(|(a, _)| *a == agent) {
            Some(i) => i,
            None => {
                self.senders
                    .push((agent, heapless::Vec::new()))
                    .map_err(|_| ReplayError::TooManySenders)?;
                self.senders.len() - 1
            }
        };
        if let Some((_, seen)) = self.senders.get_mut(index) {
            if seen.is_full() {
                if let Some(lowest) = (0..seen.len()).min_by_key(|&i| seen[i]) {
                    seen[lowest] = timestamp;
                }
            } else {
                // Not full: the push cannot fail.
                let _ = seen.push(timestamp);
            }
        }
        Ok(())
    }
}
