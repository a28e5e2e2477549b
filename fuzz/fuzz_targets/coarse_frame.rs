//! Any bytes into the coarse-frame decoder and the receiver, with and without a key: an error
//! or a frame, never a panic. A refused frame must leave the map unchanged.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sgreg_core::message::{Frame, MacKey, RemoteMap, ReplayGuard};

fuzz_target!(|data: &[u8]| {
    let key = MacKey([7; 32]);
    let _ = Frame::decode(data, None);
    let _ = Frame::decode(data, Some(&key));
    // Follow the weights the frame names, so decodable frames reach the receiver's logic.
    let tag = Frame::decode(data, None).map_or([0; 2], |f| f.header.weights.0);
    let mut map = RemoteMap::<16>::new(tag, None);
    let mut guard = ReplayGuard::<2>::new();
    let before = map.nodes().to_vec();
    if map.apply(data, None, &mut guard).is_err() {
        assert_eq!(map.nodes(), &before[..]);
    }
    let _ = map.apply(data, Some(&key), &mut guard);
});
