//! `sgreg-core`: scene-graph registration that fits on a drone's companion MCU.
//!
//! `#![no_std]`, no `alloc`, no heap, no `unsafe`. Every capacity is a const generic and every
//! buffer is a fixed array or a `heapless` container; overflow is a returned error, never a panic.
//!
//! The modules follow the data flow of the system (DESIGN §1):
//!
//! ```text
//! graph (nodes → edges → triplets) → matching (scores → dual softmax / Sinkhorn → mutual top-k)
//!                                   → pose (closed-form solvers → GNC-TLS) → T_ref_src
//! ```
//!
//! Frames and units (DESIGN §2): metres and radians, right-handed, z up and gravity aligned.
//! A [`pose::Transform`] is always `T_ref_src`: `p_ref = R · p_src + t`.
//!
//! All arithmetic is `f32` (the Cortex-M4F has a single-precision FPU) and every transcendental
//! function comes from the pure-Rust `libm`, so the same input gives the same bits on x86-64 and
//! on thumbv7em.
#![no_std]
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod coarse;
pub mod encode;
pub mod graph;
pub mod matching;
pub mod math;
pub mod message;
pub mod pose;
pub mod sample;

pub use nalgebra::{Matrix3, Point3, Vector3};
