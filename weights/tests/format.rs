//! The weights format rejects every damaged blob with the right typed error, and the shipped
//! file parses.

use sgreg_weights::{FormatError, HEADER_LEN, LayerId, Model, SHIPPED, shipped};

/// Recomputes the header hash after `edit` changed the payload.
fn rehash(blob: &mut [u8]) {
    use sha2::{Digest, Sha256};
    let digest = Sha256::digest(&blob[HEADER_LEN..]);
    blob[12..44].copy_from_slice(&digest);
}

#[test]
fn shipped_weights_parse_and_have_the_published_shape() {
    let model = shipped().expect("shipped weights parse");
    assert_eq!(model.dims.x0, 64);
    assert_eq!(model.dims.feature, 128);
    assert_eq!(model.layer(LayerId::TriJ).outputs(), 192);
    assert_eq!(model.layer(LayerId::TriG).inputs(), 48);
    assert!(model.labels.len() > 500, "label table holds {} labels", model.labels.len());
    assert_eq!(model.names.id_of("chair").and_then(|id| model.names.get(id)), Some("chair"));
    assert!(model.meta_value("encoder").is_some_and(|e| e.contains("MiniLM")));
    assert_eq!(model.meta_value("embedding_sha256").map(str::len), Some(64));
    assert!(SHIPPED.len() <= 256 * 1024, "weights + label table are {} bytes", SHIPPED.len());
}

#[test]
fn wrong_magic_version_size_and_hash_are_told_apart() {
    let mut blob = SHIPPED.to_vec();
    blob[0] = b'X';
    assert!(matches!(Model::parse(&blob), Err(FormatError::BadMagic { .. })));

    let mut blob = SHIPPED.to_vec();
    blob[4] = 9;
    assert_eq!(Model::parse(&blob), Err(FormatError::UnsupportedVersion { found: 9 }));

    let blob = &SHIPPED[..SHIPPED.len() - 1];
    assert!(matches!(Model::parse(blob), Err(FormatError::SizeMismatch { .. })));

    let mut blob = SHIPPED.to_vec();
    let last = blob.len() - 1;
    blob[last] ^= 1;
    assert_eq!(Model::parse(&blob), Err(FormatError::HashMismatch));

    assert_eq!(Model::parse(&SHIPPED[..10]), Err(FormatError::TooShort { len: 10 }));
}

#[test]
fn a_bad_section_with_a_valid_hash_is_still_rejected() {
    // Corrupt the DIMS section's feature width, then fix the hash: the shape check catches it.
    let mut blob = SHIPPED.to_vec();
    let at = blob.windows(4).position(|w| w == b"DIMS").expect("DIMS section");
    blob[at + 8 + 8] = 7; // `feature` low byte
    rehash(&mut blob);
    assert_eq!(Model::parse(&blob), Err(FormatError::BadSection { tag: *b"DIMS" }));
}

#[test]
fn arbitrary_bytes_never_panic() {
    // A deterministic byte stream and every truncation of a real header + payload.
    let mut state = 0x2545_f491_4f6c_dd1du64;
    for len in [0, 3, 44, 45, 100, 4096] {
        let bytes: Vec<u8> = (0..len)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                state as u8
            })
            .collect();
        assert!(Model::parse(&bytes).is_err());
    }
    for cut in (0..SHIPPED.len()).step_by(997) {
        let mut blob = SHIPPED[..cut].to_vec();
        if blob.len() >= HEADER_LEN {
            let payload = (blob.len() - HEADER_LEN) as u32;
            blob[8..12].copy_from_slice(&payload.to_le_bytes());
            rehash(&mut blob);
        }
        assert!(Model::parse(&blob).is_err(), "truncated at {cut}");
    }
}

#[test]
fn the_geometric_table_is_checked_and_can_be_replaced() {
    let model = shipped().expect("shipped weights parse");
    let table = model.geometry.expect("the shipped weights carry GTAB");
    assert_eq!(table.channels(), 3 * model.dims.qkv);
    assert_eq!(table.row(sgreg_weights::GeometryBlock::Cos, 0).len(), 2 * table.channels());
    assert!(table.row(sgreg_weights::GeometryBlock::Cos, table.cos_entries()).is_empty());

    // A GTAB whose size disagrees with its header, with a valid hash: a typed error.
    let mut blob = SHIPPED.to_vec();
    let at = blob.windows(4).position(|w| w == b"GTAB").expect("GTAB section");
    blob[at + 8] = blob[at + 8].wrapping_add(1); // cos_entries
    rehash(&mut blob);
    assert_eq!(Model::parse(&blob), Err(FormatError::BadSection { tag: *b"GTAB" }));
}

#[cfg(feature = "write")]
#[test]
fn replacing_the_geometric_table_keeps_every_other_section() {
    let model = shipped().expect("shipped weights parse");
    let table = model.geometry.expect("the shipped weights carry GTAB");
    let data = sgreg_weights::write::GeometryTableData {
        cos_entries: 2,
        distance_entries: 3,
        distance_step_m: 0.5,
        channels: table.channels(),
        values: (0..(2 + 2 * 3) * table.channels()).map(|v| v as i16).collect(),
    };
    let replaced = sgreg_weights::write::with_geometry(SHIPPED, &data).expect("replaced");
    let parsed = Model::parse(&replaced).expect("the new blob parses");
    let new_table = parsed.geometry.expect("GTAB");
    assert_eq!((new_table.cos_entries(), new_table.distance_entries()), (2, 3));
    let second = new_table.row(sgreg_weights::GeometryBlock::SecondDistance, 2);
    let last = (2 + 2 * 3) * table.channels() - 1;
    assert_eq!(&second[second.len() - 2..], &(last as i16).to_le_bytes());
    assert_eq!(parsed.labels.len(), model.labels.len());
    // A table of the wrong width is refused.
    let narrow = sgreg_weights::write::GeometryTableData { channels: 5, ..data };
    assert!(sgreg_weights::write::with_geometry(SHIPPED, &narrow).is_err());
}
