//! Messages on the host: the dense message with selective repeat over a lossy link, and
//! `sgreg message-stats` on the real pair set (`$SGREG_DATA`; says so when absent).

use std::path::PathBuf;

use nalgebra::Point3;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sgreg_host::dense_message::{
    Ack, DENSE_VOXEL_M, DenseError, DenseMessage, DenseReceiver, NodePoints, voxel_downsample,
};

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

fn data() -> Option<PathBuf> {
    match std::env::var_os("SGREG_DATA") {
        Some(d) => Some(PathBuf::from(d)),
        None => {
            assert!(std::env::var_os("CI").is_none(), "CI must set SGREG_DATA");
            eprintln!("SKIPPED: SGREG_DATA is not set; message-stats on real scenes did not run");
            None
        }
    }
}

#[test]
fn message_stats_on_the_scannet_pairs_stays_at_or_under_150_bytes_per_node() {
    let Some(root) = data() else { return };
    let out = std::env::temp_dir().join(format!("sgreg-message-stats-{}.json", std::process::id()));
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_sgreg"))
        .args(["message-stats", root.join("scannet-pairs").to_str().unwrap(), "--json"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stderr));
    let rows: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let rows = rows.as_array().unwrap();
    assert!(rows.len() > 50);
    for row in rows {
        for key in [
            "scene",
            "nodes",
            "coarse_bytes",
            "bytes_per_node",
            "frames",
            "dense_bytes",
            "dense_points",
        ] {
            assert!(row.get(key).is_some(), "missing {key}");
        }
        assert!(row["bytes_per_node"].as_f64().unwrap() <= 150.0, "{row}");
        let frames = &row["frames"];
        for profile in
            ["esp-now-v1", "mavlink-encapsulated", "mavlink-tunnel", "ieee-802.15.4", "udp"]
        {
            assert!(frames[profile].as_u64().unwrap() >= 1, "{profile}");
        }
        assert!(row["dense_bytes"].as_u64().unwrap() <= 7 * row["dense_points"].as_u64().unwrap());
    }
    let _ = std::fs::remove_file(out);
}
