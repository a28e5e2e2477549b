//! Any byte stream into the COBS + CRC-32 decoder: frames or typed errors, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sgreg_core::message::stream::StreamDecoder;

fuzz_target!(|data: &[u8]| {
    let mut decoder = StreamDecoder::<300>::new();
    for &byte in data {
        let _ = decoder.feed(byte);
    }
});
