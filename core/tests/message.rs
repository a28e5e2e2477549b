//! Coarse messages: round trips on every profile, corruption and forgery refused without a
//! state change, replay rejection, delta cost on a static map, and a lossy link.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use sgreg_core::encode::{FEATURE, Feature};
use sgreg_core::graph::Node;
use sgreg_core::message::profile::{ESP_NOW_V1, IEEE_802_15_4, MAVLINK_TUNNEL, UDP};
use sgreg_core::message::{
    CoarseSender, FrameError, MacKey, MessageError, PROFILES, Profile, RemoteMap, ReplayError,
    ReplayGuard, SenderConfig,
};
use sgreg_core::{Point3, Vector3};

const WEIGHTS: [u8; 2] = [0x70, 0x26];
const KEY: MacKey = MacKey([7; 32]);
/// A link smaller than any named one, to exercise quarter-feature parts.
const TINY: Profile = Profile { name: "tiny", mtu: 72 };

/// A tiny deterministic generator (the core has no RNG dependency).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        self.0 >> 33
    }
    fn unit(&mut self) -> f32 {
        (self.next() % 1_000_000) as f32 / 1_000_000.0
    }
}

fn map(n: usize, seed: u64) -> (Vec<Node>, Vec<Feature>) {
    let mut rng = Lcg(seed);
    let nodes = (0..n)
        .map(|i| Node {
            id: i as u16 * 3 + 1,
            label: (i % 7) as u16,
            center: Point3::new(rng.unit() * 12.0 - 6.0, rng.unit() * 9.0, rng.unit() * 2.5),
            extent: Vector3::new(rng.unit() * 12.0, rng.unit() * 3.0, rng.unit() * 2.0),
            covariance: None,
            yaw: None,
        })
        .collect();
    let features = (0..n)
        .map(|_| {
            let mut values = [0i8; FEATURE];
            for v in &mut values {
                *v = (rng.next() % 255) as i8;
            }
            Feature { values, scale: 0.002 + rng.unit() * 0.05 }
        })
        .collect();
    (nodes, features)
}

fn send(
    sender: &mut CoarseSender<64>,
    nodes: &[Node],
    features: &[Feature],
    profile: Profile,
    signer: Option<(&MacKey, u64)>,
) -> Vec<Vec<u8>> {
    let mut frames = Vec::new();
    let mut buf = [0u8; 1500];
    sender
        .send(nodes, features, profile, 0, signer, &mut buf, |f| frames.push(f.to_vec()))
        .expect("message fits");
    frames
}

#[test]
fn every_profile_round_trips_every_node_signed_or_not() {
    let (nodes, features) = map(45, 1);
    for profile in PROFILES.into_iter().chain([TINY]) {
        for signed in [false, true] {
            let mut sender = CoarseSender::<64>::new(SenderConfig::new(5, WEIGHTS));
            let signer = signed.then_some((&KEY, 1_000));
            let frames = send(&mut sender, &nodes, &features, profile, signer);
            let mut remote = RemoteMap::<64>::new(WEIGHTS, None);
            let mut guard = ReplayGuard::<4>::new();
            for frame in &frames {
                assert!(frame.len() <= profile.mtu, "{}: {} B", profile.name, frame.len());
                remote.apply(frame, signed.then_some(&KEY), &mut guard).expect("valid frame");
            }
            assert_eq!(remote.complete().count(), nodes.len(), "{} signed {signed}", profile.name);
            for (node, feature) in nodes.iter().zip(&features) {
                let got = remote.nodes().iter().find(|r| r.id == node.id).expect("node arrived");
                assert_eq!(got.feature.values, feature.values);
                assert!((got.feature.scale - feature.scale).abs() <= feature.scale * 1e-3);
                let c = [node.center.x, node.center.y, node.center.z];
                assert!(got.center.iter().zip(c).all(|(a, b)| (a - b).abs() <= 0.005));
                // Horizontal box sides to 4 cm, saturating at 10.2 m.
                let f = [node.extent.x, node.extent.y].map(|e| e.min(10.2));
                assert!(got.footprint.iter().zip(f).all(|(a, b)| (a - b).abs() <= 0.02), "{f:?}");
            }
        }
    }
}

#[test]
fn a_250_byte_frame_carries_one_node_in_150_bytes_and_udp_ten() {
    let (nodes, features) = map(50, 2);
    let mut sender = CoarseSender::<64>::new(SenderConfig::new(1, WEIGHTS));
    let frames = send(&mut sender, &nodes, &features, ESP_NOW_V1, None);
    assert_eq!(frames.len(), 50);
    for (frame, node) in frames.iter().zip(&nodes) {
        // Ids below 128 are one varint byte, the rest two.
        assert_eq!(frame.len(), if node.id < 128 { 149 } else { 150 });
    }
    let (nodes, features) = (&nodes[..40], &features[..40]);
    let mut sender = CoarseSender::<64>::new(SenderConfig::new(1, WEIGHTS));
    let frames = send(&mut sender, nodes, features, UDP, None);
    assert_eq!(frames.len(), 4);
    let bytes: usize = frames.iter().map(Vec::len).sum();
    assert!(bytes as f64 / 40.0 <= 142.0, "{bytes} B");
    // Small links split features: 64-dim halves on TUNNEL and 802.15.4 (signed too), quarters
    // below 76 B.
    assert_eq!(MAVLINK_TUNNEL.parts(true), 2);
    assert_eq!(IEEE_802_15_4.parts(false), 2);
    assert_eq!(IEEE_802_15_4.parts(true), 2);
    assert_eq!(TINY.parts(false), 4);
}

#[test]
fn frames_of_other_weights_or_agents_are_refused() {
    let (nodes, features) = map(3, 3);
    let mut sender = CoarseSender::<64>::new(SenderConfig::new(2, [1, 2]));
    let frame = send(&mut sender, &nodes, &features, UDP, None).remove(0);
    let mut remote = RemoteMap::<64>::new(WEIGHTS, None);
    let mut guard = ReplayGuard::<4>::new();
    assert!(matches!(
        remote.apply(&frame, None, &mut guard),
        Err(MessageError::WeightsMismatch { .. })
    ));
    let mut sender = CoarseSender::<64>::new(SenderConfig::new(2, WEIGHTS));
    let frame = send(&mut sender, &nodes, &features, UDP, None).remove(0);
    let mut follows_9 = RemoteMap::<64>::new(WEIGHTS, Some(9));
    assert_eq!(follows_9.apply(&frame, None, &mut guard), Err(MessageError::OtherAgent(2)));
    assert!(remote.nodes().is_empty() && follows_9.nodes().is_empty());
}

/// Recomputes a frame's CRC-16 after tampering, so the MAC is what must catch it.
fn fix_crc(frame: &mut [u8]) {
    let crc = crc::Crc::<u16>::new(&crc::CRC_16_IBM_3740);
    let n = frame.len() - 2;
    let sum = crc.checksum(&frame[..n]).to_le_bytes();
    frame[n..].copy_from_slice(&sum);
}

#[test]
fn forged_altered_and_replayed_frames_are_refused_and_change_nothing() {
    let (nodes, features) = map(12, 4);
    let mut sender = CoarseSender::<64>::new(SenderConfig::new(3, WEIGHTS));
    let frames = send(&mut sender, &nodes, &features, ESP_NOW_V1, Some((&KEY, 50)));
    let mut remote = RemoteMap::<64>::new(WEIGHTS, None);
    let mut guard = ReplayGuard::<4>::new();
    remote.apply(&frames[0], Some(&KEY), &mut guard).expect("genuine");
    let before = remote.nodes().to_vec();

    // Replayed.
    let replay = remote.apply(&frames[0], Some(&KEY), &mut guard);
    assert_eq!(replay, Err(MessageError::Replay(ReplayError::Replayed)));
    // Altered feature byte, CRC fixed up.
    let mut altered = frames[1].clone();
    altered[40] ^= 0x10;
    fix_crc(&mut altered);
    assert_eq!(remote.apply(&altered, Some(&KEY), &mut guard), Err(FrameError::BadMac.into()));
    // Signed with another key.
    let mut other = CoarseSender::<64>::new(SenderConfig::new(3, WEIGHTS));
    let forged = send(&mut other, &nodes, &features, ESP_NOW_V1, Some((&MacKey([8; 32]), 9_000)));
    assert_eq!(remote.apply(&forged[1], Some(&KEY), &mut guard), Err(FrameError::BadMac.into()));
    // Unsigned where a key is required.
    let mut plain = CoarseSender::<64>::new(SenderConfig::new(3, WEIGHTS));
    let unsigned = send(&mut plain, &nodes, &features, ESP_NOW_V1, None);
    assert_eq!(
        remote.apply(&unsigned[1], Some(&KEY), &mut guard),
        Err(FrameError::Unsigned.into())
    );
    assert_eq!(remote.nodes(), &before[..]);
    // The genuine next frame still goes through, and reordered genuine frames too.
    remote.apply(&frames[3], Some(&KEY), &mut guard).expect("genuine");
    remote.apply(&frames[2], Some(&KEY), &mut guard).expect("reordered, inside the window");
    assert_eq!(remote.nodes().len(), 3);
}

#[test]
fn a_static_40_node_map_costs_under_1_kb_per_second_with_deltas() {
    let (nodes, features) = map(40, 5);
    for profile in [ESP_NOW_V1, UDP] {
        let mut sender = CoarseSender::<64>::new(SenderConfig::new(1, WEIGHTS));
        let mut remote = RemoteMap::<64>::new(WEIGHTS, None);
        let mut guard = ReplayGuard::<1>::new();
        let mut steady_bytes = 0;
        let seconds = 100;
        for second in 0..seconds + 10 {
            for frame in send(&mut sender, &nodes, &features, profile, None) {
                remote.apply(&frame, None, &mut guard).expect("valid");
                if second >= 10 {
                    steady_bytes += frame.len();
                }
            }
            assert_eq!(remote.complete().count(), 40);
        }
        let per_second = steady_bytes as f64 / seconds as f64;
        assert!(per_second <= 1000.0, "{}: {per_second} B/s", profile.name);
    }
}

#[test]
fn a_moved_node_goes_out_in_the_next_delta() {
    let (mut nodes, features) = map(10, 6);
    let mut sender = CoarseSender::<64>::new(SenderConfig::new(1, WEIGHTS));
    let mut remote = RemoteMap::<64>::new(WEIGHTS, None);
    let mut guard = ReplayGuard::<1>::new();
    for frame in send(&mut sender, &nodes, &features, ESP_NOW_V1, None) {
        remote.apply(&frame, None, &mut guard).unwrap();
    }
    nodes[4].center.x += 0.3;
    nodes[7].center.y += 0.01; // below the 5 cm threshold
    let delta = send(&mut sender, &nodes, &features, ESP_NOW_V1, None);
    assert_eq!(delta.len(), 1);
    for frame in &delta {
        remote.apply(frame, None, &mut guard).unwrap();
    }
    let moved = remote.nodes().iter().find(|n| n.id == nodes[4].id).unwrap();
    assert!((moved.center[0] - nodes[4].center.x).abs() < 0.006);
}

/// 20 % i.i.d. frame loss on ESP-NOW (250 B): every frame carries whole nodes, so what
/// arrives is used; across 200 messages of a 40-node map the receiver never holds a wrong
/// node, and right after each message it holds ≥ 75 % of that message's nodes.
#[test]
fn a_lossy_link_delivers_most_nodes_and_never_a_wrong_one() {
    let (nodes, features) = map(40, 7);
    let mut sender = CoarseSender::<64>::new(SenderConfig::new(4, WEIGHTS));
    let mut remote = RemoteMap::<64>::new(WEIGHTS, None);
    let mut guard = ReplayGuard::<1>::new();
    let mut loss = Lcg(2024);
    let (mut worst, mut total) = (1.0f64, 0.0f64);
    let messages = 200;
    for _ in 0..messages {
        let mut frames = send(&mut sender, &nodes, &features, ESP_NOW_V1, None);
        // Duplicate and reorder too: the receiver must not care.
        frames.reverse();
        let copy = frames[0].clone();
        frames.push(copy);
        for frame in frames.iter().filter(|_| loss.unit() >= 0.2) {
            remote.apply(frame, None, &mut guard).expect("valid");
        }
        for held in remote.complete() {
            let i = nodes.iter().position(|n| n.id == held.id).expect("a node that exists");
            assert_eq!(held.feature.values, features[i].values, "never a wrong node");
        }
        let share = remote.complete().count() as f64 / nodes.len() as f64;
        worst = worst.min(share);
        total += share;
    }
    assert!(worst >= 0.75, "worst message {worst}");
    assert!(total / messages as f64 >= 0.9);
}

fn signed_frame() -> Vec<u8> {
    let (nodes, features) = map(2, 8);
    let mut sender = CoarseSender::<64>::new(SenderConfig::new(1, WEIGHTS));
    send(&mut sender, &nodes, &features, UDP, Some((&KEY, 77))).remove(0)
}

#[test]
fn every_single_bit_flip_is_detected() {
    let frame = signed_frame();
    for bit in 0..8 * frame.len() {
        let mut flipped = frame.clone();
        flipped[bit / 8] ^= 1 << (bit % 8);
        let mut remote = RemoteMap::<64>::new(WEIGHTS, None);
        let mut guard = ReplayGuard::<1>::new();
        assert_eq!(remote.apply(&flipped, None, &mut guard), Err(FrameError::Crc.into()));
        assert!(remote.nodes().is_empty());
    }
}

proptest! {
    #![proptest_config(Config { cases: 2000, rng_seed: RngSeed::Fixed(11), failure_persistence: None, ..Config::default() })]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let mut remote = RemoteMap::<8>::new(WEIGHTS, None);
        let mut guard = ReplayGuard::<2>::new();
        let _ = remote.apply(&bytes, None, &mut guard);
        let _ = remote.apply(&bytes, Some(&KEY), &mut guard);
    }

    #[test]
    fn frames_with_a_valid_crc_but_random_body_never_panic(body in proptest::collection::vec(any::<u8>(), 0..300)) {
        let mut frame = body;
        frame.extend_from_slice(&[0, 0]);
        fix_crc(&mut frame);
        let mut remote = RemoteMap::<8>::new(WEIGHTS, None);
        let mut guard = ReplayGuard::<2>::new();
        let _ = remote.apply(&frame, None, &mut guard);
    }
}

#[test]
fn byte_streams_frame_with_cobs_and_crc32() {
    use sgreg_core::message::stream::{StreamDecoder, StreamError, encode, encoded_max};
    let frames = {
        let (nodes, features) = map(5, 9);
        let mut sender = CoarseSender::<64>::new(SenderConfig::new(1, WEIGHTS));
        send(&mut sender, &nodes, &features, ESP_NOW_V1, None)
    };
    let mut wire = Vec::new();
    for frame in &frames {
        let mut out = [0u8; 300];
        let n = encode(frame, &mut out).unwrap();
        assert!(n <= encoded_max(frame.len()));
        assert!(out[..n - 1].iter().all(|&b| b != 0));
        wire.extend_from_slice(&out[..n]);
    }
    wire[200] ^= 0x01; // corrupt the second packet
    let mut decoder = StreamDecoder::<300>::new();
    let mut results = Vec::new();
    for &byte in &wire {
        if let Some(r) = decoder.feed(byte) {
            results.push(r.map(<[u8]>::to_vec));
        }
    }
    assert_eq!(results.len(), frames.len());
    assert!(matches!(results[1], Err(StreamError::Crc) | Err(StreamError::Cobs)));
    for (i, r) in results.iter().enumerate().filter(|&(i, _)| i != 1) {
        assert_eq!(r.as_ref().unwrap(), &frames[i]);
    }
}

/// With `SGREG_FUZZ_SEEDS=DIR`, writes valid frames of every kind (whole, halves, quarters,
/// signed, delta, heartbeat, byte stream) as seed corpora for the fuzz targets in `fuzz/`.
#[test]
fn seed_corpus_for_the_fuzzers() {
    let Some(dir) = std::env::var_os("SGREG_FUZZ_SEEDS") else { return };
    let dir = std::path::PathBuf::from(dir);
    let (coarse, stream) = (dir.join("coarse_frame"), dir.join("stream"));
    std::fs::create_dir_all(&coarse).unwrap();
    std::fs::create_dir_all(&stream).unwrap();
    let (mut nodes, features) = map(6, 10);
    let mut seeds = Vec::new();
    for profile in [ESP_NOW_V1, MAVLINK_TUNNEL, TINY, UDP] {
        for signed in [false, true] {
            let mut sender = CoarseSender::<64>::new(SenderConfig::new(2, WEIGHTS));
            let signer = signed.then_some((&KEY, 5));
            seeds.extend(send(&mut sender, &nodes, &features, profile, signer));
            nodes[0].center.x += 1.0;
            seeds.extend(send(&mut sender, &nodes, &features, profile, signer)); // delta
            seeds.extend(send(&mut sender, &nodes, &features, profile, signer)); // heartbeat
        }
    }
    let mut joined = Vec::new();
    for (i, frame) in seeds.iter().enumerate() {
        std::fs::write(coarse.join(format!("seed{i:03}")), frame).unwrap();
        let mut out = [0u8; 1600];
        let n = sgreg_core::message::stream::encode(frame, &mut out).unwrap();
        joined.extend_from_slice(&out[..n]);
        if i % 4 == 3 {
            std::fs::write(stream.join(format!("seed{i:03}")), &joined).unwrap();
            joined.clear();
        }
    }
}
