//! Any bytes into the dense-message chunk and ack decoders: never a panic.
#![no_main]

// The host's module, compiled here on its own (it needs only the crates in Cargo.toml).
#[allow(dead_code)]
#[path = "../../host/src/dense_message.rs"]
mod dense_message;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let request =
        u16::from_le_bytes([data.first().copied().unwrap_or(0), data.get(1).copied().unwrap_or(0)]);
    let mut receiver = dense_message::DenseReceiver::new(request);
    let _ = receiver.apply(data);
    let _ = receiver.apply(data.get(2..).unwrap_or(&[]));
    let _ = receiver.nodes();
    let _ = receiver.ack();
    let _ = dense_message::Ack::from_bytes(data);
});
