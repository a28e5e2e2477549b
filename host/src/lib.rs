//! `sgreg-host`: everything around the core that needs `std` — metrics, the demo and, as the
//! project grows, readers, benchmarks, training and the dense pipeline. The host calls the core;
//! it never re-implements it.
// Two `unsafe` blocks, each a call into code compiled for extra instruction-set features after
// the CPU check: AVX-512 transposes (`robust::transpose`) and BMI2 bit packing
// (`robust::packed`).
#![deny(unsafe_code)]

pub mod bench;
pub mod corr_bench;
pub mod demo;
pub mod dense;
pub mod dense_message;
pub mod embed;
pub mod io;
pub mod kernels;
pub mod labels;
pub mod learned;
pub mod message_stats;
pub mod metrics;
pub mod model;
pub mod pipeline;
pub mod report;
pub mod robust;
pub mod scene;
pub mod shape;
pub mod stats;
pub mod synth;
pub mod viz;
#[cfg(feature = "rerun")]
pub mod viz_rrd;
pub mod voxel;
