//! Named link profiles: each radio's usable frame size, and how many nodes (or node parts) a
//! frame of it carries. The counts come from the types' [`MaxSize`] bounds, and compile-time
//! assertions below prove that every profile's fullest frame fits its MTU.

use postcard::experimental::max_size::MaxSize;

use super::auth::SIGNATURE_LEN;
use super::frame::CRC_LEN;
use super::wire::{FrameHeader, NodePart, NodeRecord};

/// A link: its name and the payload bytes one frame may carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Profile {
    /// Short name (used as a JSON key).
    pub name: &'static str,
    /// Usable payload bytes per frame.
    pub mtu: usize,
}

/// ESP-NOW v1 (250 B payload).
pub const ESP_NOW_V1: Profile = Profile { name: "esp-now-v1", mtu: 250 };
/// MAVLink 2 ENCAPSULATED_DATA (253 B of data).
pub const MAVLINK_ENCAPSULATED: Profile = Profile { name: "mavlink-encapsulated", mtu: 253 };
/// MAVLink 2 TUNNEL (128 B payload).
pub const MAVLINK_TUNNEL: Profile = Profile { name: "mavlink-tunnel", mtu: 128 };
/// IEEE 802.15.4 (≈ 100 B usable after MAC and security headers).
pub const IEEE_802_15_4: Profile = Profile { name: "ieee-802.15.4", mtu: 100 };
/// ESP-NOW v2 (1470 B payload).
pub const ESP_NOW_V2: Profile = Profile { name: "esp-now-v2", mtu: 1470 };
/// UDP over Ethernet without fragmentation (1472 B).
pub const UDP: Profile = Profile { name: "udp", mtu: 1472 };

/// Every named profile.
pub const PROFILES: [Profile; 6] =
    [ESP_NOW_V1, MAVLINK_ENCAPSULATED, MAVLINK_TUNNEL, IEEE_802_15_4, ESP_NOW_V2, UDP];

/// Bytes every frame spends besides its records: header, CRC and, when signed, the signature.
pub const fn overhead(signed: bool) -> usize {
    FrameHeader::POSTCARD_MAX_SIZE + CRC_LEN + if signed { SIGNATURE_LEN } else { 0 }
}

/// Largest encoding of one record when features are split into `parts` (1, 2 or 4).
pub const fn record_max(parts: usize) -> usize {
    match parts {
        1 => NodeRecord::POSTCARD_MAX_SIZE,
        2 => NodePart::<64>::POSTCARD_MAX_SIZE,
        _ => NodePart::<32>::POSTCARD_MAX_SIZE,
    }
}

impl Profile {
    /// Parts per node: 1 when a whole node fits a frame, else 2, else 4 (0 if nothing fits).
    pub const fn parts(&self, signed: bool) -> usize {
        let room = self.mtu.saturating_sub(overhead(signed));
        if room >= record_max(1) {
            1
        } else if room >= record_max(2) {
            2
        } else if room >= record_max(4) {
            4
        } else {
            0
        }
    }

    /// Records (whole nodes, or parts) per frame.
    pub const fn records_per_frame(&self, signed: bool) -> usize {
        let parts = self.parts(signed);
        if parts == 0 { 0 } else { self.mtu.saturating_sub(overhead(signed)) / record_max(parts) }
    }

    /// Largest frame this profile's packer can produce.
    pub const fn frame_max(&self, signed: bool) -> usize {
        overhead(signed) + self.records_per_frame(signed) * record_max(self.parts(signed))
    }

    /// The profile with this name.
    pub fn by_name(name: &str) -> Option<Profile> {
        PROFILES.iter().copied().find(|p| p.name == name)
    }
}

// Compile-time proof: every profile carries at least one record per frame, signed or not, and
// its fullest frame fits its MTU.
const _: () = {
    let mut i = 0;
    while i < PROFILES.len() {
        let p = PROFILES[i];
        assert!(p.records_per_frame(false) >= 1 && p.records_per_frame(true) >= 1);
        assert!(p.frame_max(false) <= p.mtu && p.frame_max(true) <= p.mtu);
        i += 1;
    }
};
