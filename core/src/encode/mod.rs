//! The learned node encoder on the device (DESIGN §4), int8 with int32 accumulators.
//!
//! ```text
//! label id ──table──────────────┐
//! extent (i16) → BOX1 → BOX2 → X0BX ─(+)→ x⁰ (int8, 64)
//! per triplet: TRIJ·x⁰_j + TRIK·x⁰_k + TRIG·g(cos, d_ij, d_ik) → q ‖ k ‖ v (int32 → f32, 3 × 64)
//! per anchor:  softmax(q kᵀ / 8) over its triplets → mean of the attended v → m (i16, 64)
//! y = PRJ0·x⁰ + PRJM·m → per-node int8 feature with its own scale (128)
//! ```
//!
//! The weights come from `sgreg-weights` as zero-copy views. Integer layers follow TFLite
//! Micro: per-channel symmetric int8 weights, int32 accumulators, Q31 fixed-point
//! requantization ([`quant`]). The float steps are the sinusoids ([`sinusoid`]), the attention
//! (q, k, v are read from the int32 accumulators of the triplet projection: requantizing 192
//! values per triplet to int8 cost more than the 64-wide float dot products it saved; softmax
//! with the core's polynomial `exp`) and the final per-node scale; all of them use only IEEE
//! `+ − × ÷` in a fixed order and so give the same bits on x86-64 and thumbv7em.

mod encoder;
pub mod geometry;
pub mod kernels;
pub mod logits;
pub mod quant;
pub mod sinusoid;

pub use encoder::{
    BOX_DIM, BOX_HIDDEN, EncodeError, EncoderScratch, EncoderState, FEATURE, Feature, GEOMETRY,
    NEIGHBOUR_CACHE, NodeFeatures, QKV, TripletRow, X0, check_dims, encode, encode_into,
    encode_with_rows, feature_scores, feature_scores_by,
};
