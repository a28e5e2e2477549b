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
use sgreg_core::graph::{ClassNames, LabelClasses, SceneGraph};
use sgreg_core::message::profile::ESP_NOW_V1;
use sgreg_core::message::{
    CoarseSender, PROFILES, SenderConfig, graph_blob_max_len, weights_tag, write_graph_blob,
};
use sgreg_core::sample::{
    office_floor_reference, office_floor_source, office_reference, office_source, relabel,
};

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
    // defmt's interned format strings live in a section of the ELF `defmt-print` reads.
    println!("cargo:rustc-link-arg-bins=-Tdefmt.x");
}

fn write_inputs(out: &std::path::Path) {
    let model = sgreg_weights::shipped().expect("shipped weights parse");
    let office = (office_source::<NODES>(), office_reference::<NODES>());
    let floor = (office_floor_source::<NODES>(), office_floor_reference::<NODES>());
    for (scene, (own, reference)) in [("office", office), ("floor", floor)] {
        let own = relabel(&own.expect("sample"), &model.names).expect("labels");
        let reference = relabel(&reference.expect("sample"), &model.names).expect("labels");
        write_scene(out, scene, &model, &own, &reference);
    }
}

/// `own_graph-<scene>.bin`, and the reference agent's coarse message as frames per link profile:
/// `frames-<scene>.bin` for ESP-NOW v1 (what the firmware reads), `frames-<scene>-<profile>.bin`
/// for the others (the link simulation).
fn write_scene(
    out: &std::path::Path,
    scene: &str,
    model: &sgreg_weights::Model<'_>,
    own: &SceneGraph<NODES>,
    reference: &SceneGraph<NODES>,
) {
    let classes = LabelClasses::from_labels(model.names.iter(), &ClassNames::DEFAULT);
    let mut blob = vec![0u8; graph_blob_max_len(NODES)];
    let blob = write_graph_blob(own, &mut blob).expect("blob fits").to_vec();
    fs::write(out.join(format!("own_graph-{scene}.bin")), blob).expect("OUT_DIR is writable");

    // The reference agent encodes its graph and broadcasts one full coarse message.
    let mut workspace = Box::new(CoarseWorkspace::<NODES, { 3 * NODES }>::new());
    workspace.prepare(reference, reference, &classes).expect("reference graph");
    workspace.encode(model).expect("reference encodes");
    let sent = workspace.graphs()[0];
    // Each frame behind its little-endian u16 length, as a radio driver would hand them over
    // one by one.
    for profile in PROFILES {
        let tag = weights_tag(model);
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
            format!("frames-{scene}.bin")
        } else {
            format!("frames-{scene}-{}.bin", profile.name)
        };
        fs::write(out.join(name), frames).expect("OUT_DIR is writable");
    }
}
