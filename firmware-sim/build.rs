//! Two jobs, both on the build machine:
//! 1. For bare-metal targets, hand cortex-m-rt the board's memory layout (`memory.x` for the
//!    MPS2-AN386, `memory-netduinoplus2.x` with the `netduinoplus2` feature) and its linker
//!    script. Real flash and RAM lengths make the link fail when the firmware does not fit.
//! 2. Write the firmware's inputs as a companion board would receive them: its own scene graph
//!    as a postcard blob (standing in for the mapping module) and the reference agent's coarse
//!    message as the ESP-NOW frames that come off the radio. The reference agent is simulated
//!    here with the same core and weights.

use std::{env, fs, path::PathBuf};

use sgreg_core::coarse::CoarseWorkspace;
use sgreg_core::graph::{ClassNames, LabelClasses};
use sgreg_core::message::profile::ESP_NOW_V1;
use sgreg_core::message::{
    CoarseSender, PROFILES, SenderConfig, graph_blob_max_len, weights_tag, write_graph_blob,
};
use sgreg_core::sample::{office_reference, office_source, relabel};

/// Capacity the inputs are built for (the firmware's `NODES`).
const NODES: usize = 64;
/// Agent id of the simulated reference agent.
const REFERENCE_AGENT: u8 = 2;

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=memory-netduinoplus2.x");
    write_inputs(&out);
    let target = env::var("TARGET").unwrap_or_default();
    if !target.starts_with("thumb") {
        return;
    }
    let layout = if env::var_os("CARGO_FEATURE_NETDUINOPLUS2").is_some() {
        "memory-netduinoplus2.x"
    } else {
        "memory.x"
    };
    fs::copy(layout, out.join("memory.x")).expect("memory layout is readable");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rustc-link-arg-bins=-Tlink.x");
}

fn write_inputs(out: &std::path::Path) {
    let model = sgreg_weights::shipped().expect("shipped weights parse");
    let classes = LabelClasses::from_labels(model.names.iter(), &ClassNames::DEFAULT);
    let own = relabel(&office_source::<NODES>().expect("sample"), &model.names).expect("labels");
    let reference =
        relabel(&office_reference::<NODES>().expect("sample"), &model.names).expect("labels");

    let mut blob = vec![0u8; graph_blob_max_len(NODES)];
    let blob = write_graph_blob(&own, &mut blob).expect("blob fits").to_vec();
    fs::write(out.join("own_graph.bin"), blob).expect("OUT_DIR is writable");

    // The reference agent encodes its graph and broadcasts one full coarse message.
    let mut workspace = Box::new(CoarseWorkspace::<NODES, { 3 * NODES }>::new());
    workspace.prepare(&reference, &reference, &classes).expect("reference graph");
    workspace.encode(&model).expect("reference encodes");
    let sent = &workspace.graphs()[0];
    // One full message per link profile (the firmware reads ESP-NOW v1; the link simulation
    // any of them), each frame behind its little-endian u16 length, as a radio driver would
    // hand them over one by one.
    for profile in PROFILES {
        let tag = weights_tag(&model);
        let mut sender = CoarseSender::<NODES>::new(SenderConfig::new(REFERENCE_AGENT, tag));
        let mut frames = Vec::new();
        let mut buf = vec![0u8; profile.mtu];
        sender
            .send(sent.nodes(), workspace.features()[0], profile, 0, None, &mut buf, |frame| {
                frames.extend_from_slice(&(frame.len() as u16).to_le_bytes());
                frames.extend_from_slice(frame);
            })
            .expect("message fits");
        let name = if profile == ESP_NOW_V1 {
            "frames.bin".to_string()
        } else {
            format!("frames-{}.bin", profile.name)
        };
        fs::write(out.join(name), frames).expect("OUT_DIR is writable");
    }
}
