//! Messages on the host: the dense message with selective repeat over a lossy link (the
//! real-data `sgreg message-stats` test is in real_data.rs).

use std::path::PathBuf;

use nalgebra::Point3;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sgreg_host::dense_message::{
    Ack, DENSE_VOXEL_M, DenseError, DenseMessage, DenseReceiver, NodePoints,
};
use sgreg_host::voxel::voxel_downsample;

fn nodes(seed: u64) -> Vec<NodePoints> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..12u16)
        .map(|i| {
            let center = Point3::new(rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0), 1.0);
            let raw: Vec<Point3<f32>> = (0..rng.random_range(50..3000))
                .map(|_| {
                    center
                        + nalgebra::Vector3::new(
                            rng.random_range(-0.6..0.6),
                            rng.random_range(-0.6..0.6),
                            rng.random_range(-0.4..0.4),
                        )
                })
                .collect();
            NodePoints { id: 200 + i, center, points: voxel_downsample(&raw, DENSE_VOXEL_M) }
        })
        .collect()
}

#[test]
fn a_dense_message_arrives_whole_over_a_lossy_link_with_selective_repeat() {
    let sent = nodes(1);
    let message = DenseMessage::encode(3, 41, &sent, 250).unwrap();
    assert!(message.chunks.iter().all(|c| c.len() <= 250));
    let points: usize = sent.iter().map(|n| n.points.len()).sum();
    assert_eq!(message.points, points);
    assert!(message.bytes() as f64 / points as f64 <= 6.5, "{} B", message.bytes());

    let mut receiver = DenseReceiver::new(41);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut ack = Ack { request: 41, bitmap: Vec::new() };
    let mut rounds = 0;
    let mut resent = 0;
    while !receiver.is_complete() {
        rounds += 1;
        assert!(rounds <= 20, "no convergence");
        let missing: Vec<Vec<u8>> = message.missing(&ack).map(<[u8]>::to_vec).collect();
        if rounds > 1 {
            resent += missing.len();
        }
        for chunk in missing.iter().filter(|_| rng.random_bool(0.7)) {
            receiver.apply(chunk).unwrap();
            receiver.apply(chunk).unwrap(); // duplicates are harmless
        }
        // The ack itself crosses the link as bytes (and may be lost: then the old one stands).
        if rng.random_bool(0.7) {
            ack = Ack::from_bytes(&receiver.ack().to_bytes()).unwrap();
        }
    }
    // Selective repeat: far fewer resends than resending the whole message each round.
    assert!(resent < message.chunks.len() * (rounds - 1).max(1));
    let got = receiver.nodes();
    assert_eq!(got.len(), sent.len());
    for node in &sent {
        let back = &got[&node.id];
        assert_eq!(back.len(), node.points.len());
        for (a, b) in back.iter().zip(&node.points) {
            assert!((a - b).abs().max() <= 0.0006, "{a} vs {b}");
        }
    }
}

#[test]
fn bad_chunks_are_refused_without_a_change() {
    let message = DenseMessage::encode(3, 7, &nodes(2), 1472).unwrap();
    let mut receiver = DenseReceiver::new(7);
    let mut corrupt = message.chunks[0].clone();
    corrupt[10] ^= 4;
    assert_eq!(receiver.apply(&corrupt), Err(DenseError::Crc));
    let other = DenseMessage::encode(3, 8, &nodes(2), 1472).unwrap();
    assert_eq!(receiver.apply(&other.chunks[0]), Err(DenseError::OtherRequest(8, 7)));
    assert!(receiver.nodes().is_empty() && !receiver.is_complete());
    assert!(matches!(DenseMessage::encode(3, 7, &nodes(2), 20), Err(DenseError::MtuTooSmall(20))));
}

proptest! {
    #[test]
    fn arbitrary_chunk_and_ack_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        let mut receiver = DenseReceiver::new(0);
        let _ = receiver.apply(&bytes);
        let _ = Ack::from_bytes(&bytes);
    }
}

/// With `SGREG_FUZZ_SEEDS=DIR`, writes dense chunks and acks as seeds for `fuzz/`'s
/// `dense_chunk` target, which expects the request id its first two bytes spell: a chunk starts
/// with version 1 and agent 1, so request 0x0101.
#[test]
fn seed_corpus_for_the_dense_fuzzer() {
    let Some(dir) = std::env::var_os("SGREG_FUZZ_SEEDS") else { return };
    let dir = PathBuf::from(dir).join("dense_chunk");
    std::fs::create_dir_all(&dir).unwrap();
    let message = DenseMessage::encode(1, 0x0101, &nodes(3), 250).unwrap();
    for (i, chunk) in message.chunks.iter().take(16).enumerate() {
        std::fs::write(dir.join(format!("chunk{i:02}")), chunk).unwrap();
    }
    let mut receiver = DenseReceiver::new(0x0101);
    receiver.apply(&message.chunks[0]).unwrap();
    std::fs::write(dir.join("ack"), receiver.ack().to_bytes()).unwrap();
}
