//! Post-training int8 quantization of the float encoder into an `sgreg-weights` file.
//!
//! Conventions (TFLite Micro): weights symmetric per output channel in [−127, 127]; activations
//! symmetric per tensor, scale = largest magnitude seen on the calibration pairs / 127; biases
//! int32 at `in_scale · weight_scale`; Q31 multiplier + shift per channel. Layers whose input is
//! a concatenation (x⁰ ‖ box, x⁰_j ‖ x⁰_k ‖ g, x⁰ ‖ m) are quantized as one matrix per output
//! channel and split into sections sharing the channel scales, so the device adds their
//! accumulators; g and m enter as i16 at `x0_scale / 2^shift`, which the device undoes with
//! one rounding shift.

use anyhow::{Result, ensure};
use candle_core::Tensor;
use sgreg_core::encode::{BOX_DIM, BOX_HIDDEN, FEATURE, GEOMETRY, QKV, X0};
use sgreg_weights::Dims;
use sgreg_weights::write::{LinearData, ModelData, to_bytes};

use super::dataset::{K, PairExample};
use super::net::{Encoder, GraphBatch, LinearVars, quantize_rows};
use super::train::TrainConfig;
use super::vocab::Vocabulary;
use crate::embed::ENCODER_NAME;

/// Metres per unit of the i16 extents the device feeds the box MLP (≈ 1 mm, range ± 32 m).
pub const EXTENT_SCALE: f32 = 1.0 / 1024.0;

/// `real ≈ multiplier · 2^shift / 2³¹` with the multiplier in [2³⁰, 2³¹).
pub fn quantize_multiplier(real: f64) -> (i32, i8) {
    if real.is_nan() || real <= 0.0 || !real.is_finite() {
        return (0, 0);
    }
    let mut shift = real.log2().floor() as i32 + 1;
    let mut q = (real / 2f64.powi(shift) * 2f64.powi(31)).round() as i64;
    if q == 1i64 << 31 {
        q /= 2;
        shift += 1;
    }
    if shift < -31 {
        return (0, 0);
    }
    (q as i32, shift.min(30) as i8)
}

/// Largest magnitudes of every activation over the calibration pairs.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Ranges {
    box_hidden: f32,
    box_feature: f32,
    x0: f32,
    q: f32,
    k: f32,
    v: f32,
    message: f32,
    features: f32,
}

fn max_abs(t: &Tensor) -> Result<f32> {
    Ok(t.abs()?.flatten_all()?.max(0)?.to_scalar::<f32>()?)
}

/// Measures activation ranges on `pairs`.
pub fn calibrate(encoder: &Encoder, embeddings: &Tensor, pairs: &[&PairExample]) -> Result<Ranges> {
    let mut r = Ranges::default();
    for chunk in pairs.chunks(32) {
        let graphs: Vec<_> = chunk.iter().flat_map(|p| [&p.src, &p.reference]).collect();
        let batch = GraphBatch::new(&graphs, embeddings.device())?;
        let a = encoder.forward(&batch, embeddings)?;
        let up = |slot: &mut f32, v: f32| *slot = slot.max(v);
        up(&mut r.box_hidden, max_abs(&a.box_hidden)?);
        up(&mut r.box_feature, max_abs(&a.box_feature)?);
        up(&mut r.x0, max_abs(&a.x0)?);
        up(&mut r.q, max_abs(&a.qkv.narrow(2, 0, QKV)?)?);
        up(&mut r.k, max_abs(&a.qkv.narrow(2, QKV, QKV)?)?);
        up(&mut r.v, max_abs(&a.qkv.narrow(2, 2 * QKV, QKV)?)?);
        up(&mut r.message, max_abs(&a.message)?);
        up(&mut r.features, max_abs(&a.features)?);
    }
    Ok(r)
}

fn scale_of(range: f32) -> f32 {
    (range / 127.0).max(1e-8)
}

/// Per-channel symmetric quantization of `rows` restricted to `columns`, with the channel
/// scales of the whole rows.
struct ChannelQuant {
    scales: Vec<f32>,
    rows: Vec<Vec<f32>>,
}

impl ChannelQuant {
    fn new(rows: Vec<Vec<f32>>) -> Self {
        let scales =
            rows.iter().map(|r| scale_of(r.iter().fold(0.0f32, |m, v| m.max(v.abs())))).collect();
        Self { scales, rows }
    }

    fn weights(&self, columns: std::ops::Range<usize>) -> Vec<i8> {
        self.rows
            .iter()
            .zip(&self.scales)
            .flat_map(|(r, s)| {
                r[columns.clone()].iter().map(move |v| (v / s).round().clamp(-127.0, 127.0) as i8)
            })
            .collect()
    }

    /// A section over `columns` with input scale `in_scale`, biases `bias` (real values, or
    /// none) and output scales `out_scale`.
    fn section(
        &self,
        columns: std::ops::Range<usize>,
        in_scale: f32,
        bias: Option<&[f32]>,
        out_scale: &[f32],
    ) -> LinearData {
        let outputs = self.rows.len();
        let (mut multiplier, mut shift, mut bias_q) = (Vec::new(), Vec::new(), Vec::new());
        for c in 0..outputs {
            let acc_scale = f64::from(in_scale) * f64::from(self.scales[c]);
            let (m, s) = quantize_multiplier(acc_scale / f64::from(out_scale[c]));
            multiplier.push(m);
            shift.push(s);
            let b = bias.map_or(0.0, |b| f64::from(b[c]));
            bias_q.push((b / acc_scale).round().clamp(-2e9, 2e9) as i32);
        }
        LinearData {
            outputs,
            inputs: columns.len(),
            in_scale,
            out_scale: out_scale.to_vec(),
            weight_scale: self.scales.clone(),
            bias: bias_q,
            multiplier,
            shift,
            weights: self.weights(columns),
        }
    }
}

/// The largest `s` with `range · 2^s / x0_scale ≤ 32767` (how far g and m are shifted up).
fn i16_shift(range: f32, x0_scale: f32) -> u8 {
    let mut s = 0u8;
    while s < 15 && range.max(1e-6) * (1u32 << (s + 1)) as f32 / x0_scale <= 32_000.0 {
        s += 1;
    }
    s
}

fn rows(l: &LinearVars) -> Result<Vec<Vec<f32>>> {
    l.weight_rows()
}

/// Quantizes `encoder` and its label table into a weights file.
pub fn quantize(
    encoder: &Encoder,
    vocabulary: &Vocabulary,
    embeddings: &Tensor,
    calibration: &[&PairExample],
    config: &TrainConfig,
) -> Result<Vec<u8>> {
    let ranges = calibrate(encoder, embeddings, calibration)?;
    // The label part of x⁰ for every label of the vocabulary (bias included).
    let label_part = encoder.label_branch()?.x0_part(embeddings)?;
    let x0_rows = rows(&encoder.x0)?;
    let label_range = max_abs(&label_part)?;
    let x0_scale = scale_of(ranges.x0.max(label_range));
    let shift_g = i16_shift(1.0, x0_scale);
    let shift_m = i16_shift(ranges.message, x0_scale);
    let dims = Dims {
        x0: X0,
        box_hidden: BOX_HIDDEN,
        box_dim: BOX_DIM,
        qkv: QKV,
        feature: FEATURE,
        frequencies: GEOMETRY / 6,
        triplets_per_node: K,
        label_embedding: embeddings.dim(1)?,
        shift_g,
        shift_m,
        extent_scale: EXTENT_SCALE,
        x0_scale,
    };
    let table = quantize_rows(&label_part, x0_scale)?;

    let (h_scale, fb_scale) = (scale_of(ranges.box_hidden), scale_of(ranges.box_feature));
    let box1 = ChannelQuant::new(rows(&encoder.box1)?).section(
        0..3,
        EXTENT_SCALE,
        Some(&encoder.box1.bias()?),
        &[h_scale; BOX_HIDDEN],
    );
    let box2 = ChannelQuant::new(rows(&encoder.box2)?).section(
        0..BOX_HIDDEN,
        h_scale,
        Some(&encoder.box2.bias()?),
        &[fb_scale; BOX_DIM],
    );
    let x0_box = ChannelQuant::new(x0_rows.iter().map(|r| r[64..].to_vec()).collect()).section(
        0..BOX_DIM,
        fb_scale,
        None,
        &[x0_scale; X0],
    );
    let qkv_scales: Vec<f32> = [ranges.q, ranges.k, ranges.v]
        .iter()
        .flat_map(|&r| std::iter::repeat_n(scale_of(r), QKV))
        .collect();
    let triplet = ChannelQuant::new(rows(&encoder.triplet)?);
    let tri_bias = encoder.triplet.bias()?;
    let g_scale = x0_scale / (1u32 << shift_g) as f32;
    let tri_j = triplet.section(0..X0, x0_scale, Some(&tri_bias), &qkv_scales);
    let tri_k = triplet.section(X0..2 * X0, x0_scale, None, &qkv_scales);
    let tri_g = triplet.section(2 * X0..2 * X0 + GEOMETRY, g_scale, None, &qkv_scales);
    let project = ChannelQuant::new(rows(&encoder.project)?);
    let out_scale = vec![scale_of(ranges.features); FEATURE];
    let m_scale = x0_scale / (1u32 << shift_m) as f32;
    let prj_0 = project.section(0..X0, x0_scale, Some(&encoder.project.bias()?), &out_scale);
    let prj_m = project.section(X0..FEATURE, m_scale, None, &out_scale);

    let embedding_hash = sha256_hex(&vocabulary.embedding_bytes());
    let meta = format!(
        "encoder={ENCODER_NAME}\nembedding_sha256={embedding_hash}\nlabels={}\nseed={}\nsteps={}\n\
         batch={}\ntriplets={}\ntrained_by=sgreg train\n",
        vocabulary.names.len(),
        config.seed,
        config.steps,
        config.batch,
        config.use_triplets
    );
    let model = ModelData {
        meta,
        dims,
        names: vocabulary.names.clone(),
        table,
        layers: vec![box1, box2, x0_box, tri_j, tri_k, tri_g, prj_0, prj_m],
        geometry: None,
    };
    let bytes = super::geometry_table::with_geometry_table(&to_bytes(&model))?;
    let parsed = sgreg_weights::Model::parse(&bytes);
    ensure!(parsed.is_ok(), "the written weights do not parse: {parsed:?}");
    Ok(bytes)
}

/// Lower-case hex SHA-256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}
