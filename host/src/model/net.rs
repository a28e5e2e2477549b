//! The float node encoder of DESIGN §4, in candle, for training and as the reference the int8
//! encoder is measured against.
//!
//! Dimensions as published except the label input: all-MiniLM-L6-v2 gives 384 values (BERT
//! base gave 768). candle notes: LayerNorm is not used; the softmax is `candle_nn::ops::softmax`
//! (whose gradient is defined), and parameters are initialised from a seeded ChaCha generator
//! because candle's CPU generator cannot be seeded.

use anyhow::Result;
use candle_core::{D, DType, Device, Tensor, Var};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sgreg_core::encode::{BOX_DIM, BOX_HIDDEN, FEATURE, GEOMETRY, QKV, X0};

use super::dataset::{GraphExample, K, PairExample};

/// Hidden width of the label MLP (published).
pub const LABEL_HIDDEN: usize = 256;
/// Width of the label feature (published).
pub const LABEL_FEATURE: usize = 64;

/// A linear layer's parameters: `y = x Wᵀ + b`, `W` is `outputs × inputs`.
#[derive(Debug, Clone)]
pub struct LinearVars {
    /// Weight.
    pub w: Var,
    /// Bias.
    pub b: Var,
}

impl LinearVars {
    fn new(rng: &mut ChaCha8Rng, outputs: usize, inputs: usize, device: &Device) -> Result<Self> {
        // PyTorch's default: U(−1/√in, 1/√in) for both weight and bias.
        let bound = 1.0 / (inputs as f32).sqrt();
        let mut draw =
            |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(-bound..bound)).collect() };
        let w = Var::from_tensor(&Tensor::from_vec(
            draw(outputs * inputs),
            (outputs, inputs),
            device,
        )?)?;
        let b = Var::from_tensor(&Tensor::from_vec(draw(outputs), outputs, device)?)?;
        Ok(Self { w, b })
    }

    /// `x Wᵀ + b` for `x` of any rank.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        Ok(x.broadcast_matmul(&self.w.as_tensor().t()?)?.broadcast_add(self.b.as_tensor())?)
    }

    /// Weight as row-major rows.
    pub fn weight_rows(&self) -> Result<Vec<Vec<f32>>> {
        Ok(self.w.as_tensor().to_vec2::<f32>()?)
    }

    /// Bias values.
    pub fn bias(&self) -> Result<Vec<f32>> {
        Ok(self.b.as_tensor().to_vec1::<f32>()?)
    }
}

/// Every parameter of the encoder.
#[derive(Debug, Clone)]
pub struct Encoder {
    /// Label MLP, first layer (384 → 256, ReLU).
    pub label1: LinearVars,
    /// Label MLP, second layer (256 → 64).
    pub label2: LinearVars,
    /// Box MLP, first layer (3 → 16, ReLU).
    pub box1: LinearVars,
    /// Box MLP, second layer (16 → 8).
    pub box2: LinearVars,
    /// x⁰ projection ((64 + 8) → 64).
    pub x0: LinearVars,
    /// Triplet projection (176 → 192: q ‖ k ‖ v).
    pub triplet: LinearVars,
    /// Node-match projection (128 → 128).
    pub project: LinearVars,
    /// Whether the triplet branch is used (false: the x⁰-only ablation, m = 0).
    pub use_triplets: bool,
}

/// Inputs of a batch of graphs, concatenated node-wise.
#[derive(Debug)]
pub struct GraphBatch {
    /// Label ids of every node.
    pub labels: Tensor,
    /// Extents, `nodes × 3`.
    pub extents: Tensor,
    /// Triplet neighbours `j`, `nodes · K`, global node indices (0 for empty slots).
    pub tri_j: Tensor,
    /// Triplet neighbours `k`.
    pub tri_k: Tensor,
    /// 1 for real triplet slots, `nodes × K`.
    pub tri_mask: Tensor,
    /// Geometric embeddings, `nodes × K × 48`.
    pub geometry: Tensor,
    /// Offset of each graph's first node.
    pub offsets: Vec<usize>,
    /// Nodes of each graph.
    pub sizes: Vec<usize>,
}

impl GraphBatch {
    /// Concatenates `graphs`.
    pub fn new(graphs: &[&GraphExample], device: &Device) -> Result<Self> {
        let (mut labels, mut extents) = (Vec::<u32>::new(), Vec::<f32>::new());
        let (mut tri_j, mut tri_k) = (Vec::<u32>::new(), Vec::<u32>::new());
        let (mut mask, mut geometry) = (Vec::<f32>::new(), Vec::<f32>::new());
        let (mut offsets, mut sizes) = (Vec::new(), Vec::new());
        let mut offset = 0usize;
        for g in graphs {
            offsets.push(offset);
            sizes.push(g.ids.len());
            labels.extend(g.labels.iter().map(|&l| u32::from(l)));
            extents.extend(g.extents.iter().flatten());
            for own in &g.triplets {
                for slot in 0..K {
                    match own.get(slot) {
                        Some((j, k, e)) => {
                            tri_j.push((offset + usize::from(*j)) as u32);
                            tri_k.push((offset + usize::from(*k)) as u32);
                            mask.push(1.0f32);
                            geometry.extend_from_slice(e);
                        }
                        None => {
                            tri_j.push(offset as u32);
                            tri_k.push(offset as u32);
                            mask.push(0.0);
                            geometry.extend_from_slice(&[0.0; GEOMETRY]);
                        }
                    }
                }
            }
            offset += g.ids.len();
        }
        let n = offset;
        Ok(Self {
            labels: Tensor::from_vec(labels, n, device)?,
            extents: Tensor::from_vec(extents, (n, 3), device)?,
            tri_j: Tensor::from_vec(tri_j, n * K, device)?,
            tri_k: Tensor::from_vec(tri_k, n * K, device)?,
            tri_mask: Tensor::from_vec(mask, (n, K), device)?,
            geometry: Tensor::from_vec(geometry, (n, K, GEOMETRY), device)?,
            offsets,
            sizes,
        })
    }
}

/// Intermediate values of a forward pass (for calibration and the int8 comparison).
#[derive(Debug)]
pub struct Activations {
    /// Label MLP output, `nodes × 64`.
    pub label_feature: Tensor,
    /// Box MLP hidden layer after ReLU, `nodes × 16`.
    pub box_hidden: Tensor,
    /// Box MLP output, `nodes × 8`.
    pub box_feature: Tensor,
    /// x⁰, `nodes × 64`.
    pub x0: Tensor,
    /// q ‖ k ‖ v of every triplet slot, `nodes × K × 192`.
    pub qkv: Tensor,
    /// Attention message, `nodes × 64`.
    pub message: Tensor,
    /// Projected node features `W x¹`, `nodes × 128`.
    pub features: Tensor,
}

impl Encoder {
    /// Fresh parameters from `seed`.
    pub fn new(
        seed: u64,
        label_embedding: usize,
        use_triplets: bool,
        device: &Device,
    ) -> Result<Self> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        Ok(Self {
            label1: LinearVars::new(&mut rng, LABEL_HIDDEN, label_embedding, device)?,
            label2: LinearVars::new(&mut rng, LABEL_FEATURE, LABEL_HIDDEN, device)?,
            box1: LinearVars::new(&mut rng, BOX_HIDDEN, 3, device)?,
            box2: LinearVars::new(&mut rng, BOX_DIM, BOX_HIDDEN, device)?,
            x0: LinearVars::new(&mut rng, X0, LABEL_FEATURE + BOX_DIM, device)?,
            triplet: LinearVars::new(&mut rng, 3 * QKV, 2 * X0 + GEOMETRY, device)?,
            project: LinearVars::new(&mut rng, FEATURE, FEATURE, device)?,
            use_triplets,
        })
    }

    /// Every layer with its name.
    pub fn named_layers(&self) -> [(&'static str, &LinearVars); 7] {
        [
            ("label1", &self.label1),
            ("label2", &self.label2),
            ("box1", &self.box1),
            ("box2", &self.box2),
            ("x0", &self.x0),
            ("triplet", &self.triplet),
            ("project", &self.project),
        ]
    }

    /// Saves every parameter as safetensors (`NAME.weight`, `NAME.bias`).
    pub fn save(&self, path: &std::path::Path) -> Result<()> {
        let mut tensors = std::collections::HashMap::new();
        for (name, l) in self.named_layers() {
            tensors.insert(format!("{name}.weight"), l.w.as_tensor().clone());
            tensors.insert(format!("{name}.bias"), l.b.as_tensor().clone());
        }
        candle_core::safetensors::save(&tensors, path)?;
        Ok(())
    }

    /// The label branch of these parameters (shares their storage).
    pub fn label_branch(&self) -> Result<LabelBranch> {
        let x0_label = LinearVars {
            w: Var::from_tensor(&self.x0.w.as_tensor().narrow(1, 0, LABEL_FEATURE)?.contiguous()?)?,
            b: self.x0.b.clone(),
        };
        Ok(LabelBranch { label1: self.label1.clone(), label2: self.label2.clone(), x0_label })
    }

    /// Loads parameters saved by [`Self::save`].
    pub fn load(path: &std::path::Path, use_triplets: bool, device: &Device) -> Result<Self> {
        let tensors = candle_core::safetensors::load(path, device)?;
        let get = |name: &str| -> Result<LinearVars> {
            let w = tensors
                .get(&format!("{name}.weight"))
                .ok_or_else(|| anyhow::anyhow!("{}: no {name}.weight", path.display()))?;
            let b = tensors
                .get(&format!("{name}.bias"))
                .ok_or_else(|| anyhow::anyhow!("{}: no {name}.bias", path.display()))?;
            Ok(LinearVars { w: Var::from_tensor(w)?, b: Var::from_tensor(b)? })
        };
        Ok(Self {
            label1: get("label1")?,
            label2: get("label2")?,
            box1: get("box1")?,
            box2: get("box2")?,
            x0: get("x0")?,
            triplet: get("triplet")?,
            project: get("project")?,
            use_triplets,
        })
    }

    /// Trainable variables.
    pub fn vars(&self) -> Vec<Var> {
        let mut layers = vec![&self.label1, &self.label2, &self.box1, &self.box2, &self.x0];
        if self.use_triplets {
            layers.push(&self.triplet);
        }
        layers.push(&self.project);
        layers.into_iter().flat_map(|l| [l.w.clone(), l.b.clone()]).collect()
    }

    /// The label MLP on sentence embeddings (`labels × 384` → `labels × 64`).
    pub fn label_feature(&self, embeddings: &Tensor) -> Result<Tensor> {
        self.label2.forward(&self.label1.forward(embeddings)?.relu()?)
    }

    /// Forward pass over a batch; `embeddings` is the whole vocabulary's embedding table.
    pub fn forward(&self, batch: &GraphBatch, embeddings: &Tensor) -> Result<Activations> {
        let label_feature = self.label_feature(&embeddings.index_select(&batch.labels, 0)?)?;
        let box_hidden = self.box1.forward(&batch.extents)?.relu()?;
        let box_feature = self.box2.forward(&box_hidden)?;
        let x0 = self.x0.forward(&Tensor::cat(&[&label_feature, &box_feature], 1)?)?;
        let n = x0.dim(0)?;
        let xj = x0.index_select(&batch.tri_j, 0)?.reshape((n, K, X0))?;
        let xk = x0.index_select(&batch.tri_k, 0)?.reshape((n, K, X0))?;
        let t = Tensor::cat(&[&xj, &xk, &batch.geometry], 2)?;
        let qkv = self.triplet.forward(&t)?; // n × K × 192
        let message = if self.use_triplets {
            let q = qkv.narrow(2, 0, QKV)?;
            let k = qkv.narrow(2, QKV, QKV)?;
            let v = qkv.narrow(2, 2 * QKV, QKV)?;
            let logits = (q.matmul(&k.transpose(1, 2)?.contiguous()?)? / (QKV as f64).sqrt())?;
            // Keys of empty slots get −10⁴ (exp underflows to 0).
            let key_bias = ((batch.tri_mask.unsqueeze(1)? - 1.0)? * 1e4)?;
            let attention = candle_nn::ops::softmax(&logits.broadcast_add(&key_bias)?, D::Minus1)?;
            let attended = attention.matmul(&v.contiguous()?)?; // n × K × 64
            let mask = batch.tri_mask.unsqueeze(2)?;
            let summed = attended.broadcast_mul(&mask)?.sum(1)?;
            let counts = batch.tri_mask.sum_keepdim(1)?.clamp(1.0, f64::MAX)?;
            summed.broadcast_div(&counts)?
        } else {
            Tensor::zeros((n, QKV), DType::F32, x0.device())?
        };
        let features = self.project.forward(&Tensor::cat(&[&x0, &message], 1)?)?;
        Ok(Activations { label_feature, box_hidden, box_feature, x0, qkv, message, features })
    }
}

/// The label branch: the label MLP and the label columns of the x⁰ projection with its bias.
/// It maps a sentence embedding to the label's contribution to x⁰ — a label-table row — and is
/// all the host needs to add a label to the table.
#[derive(Debug, Clone)]
pub struct LabelBranch {
    /// Label MLP, first layer (384 → 256, ReLU).
    pub label1: LinearVars,
    /// Label MLP, second layer (256 → 64).
    pub label2: LinearVars,
    /// The label columns of the x⁰ projection (64 → 64) and the projection's bias.
    pub x0_label: LinearVars,
}

impl LabelBranch {
    /// Each label's contribution to x⁰ (`labels × 384` → `labels × 64`, bias included).
    pub fn x0_part(&self, embeddings: &Tensor) -> Result<Tensor> {
        let feature = self.label2.forward(&self.label1.forward(embeddings)?.relu()?)?;
        self.x0_label.forward(&feature)
    }

    /// The int8 label-table rows of `embeddings` at `x0_scale`.
    pub fn table_rows(&self, embeddings: &Tensor, x0_scale: f32) -> Result<Vec<Vec<i8>>> {
        Ok(quantize_rows(&self.x0_part(embeddings)?, x0_scale)?)
    }

    /// Saves the branch as f16 safetensors (`label1`, `label2`, `x0_label`).
    pub fn save(&self, path: &std::path::Path) -> Result<()> {
        let mut tensors = std::collections::HashMap::new();
        for (name, l) in self.named() {
            tensors.insert(format!("{name}.weight"), l.w.as_tensor().to_dtype(DType::F16)?);
            tensors.insert(format!("{name}.bias"), l.b.as_tensor().to_dtype(DType::F16)?);
        }
        candle_core::safetensors::save(&tensors, path)?;
        Ok(())
    }

    /// Loads a branch saved by [`Self::save`] from its bytes, as f32.
    pub fn load(bytes: &[u8], device: &Device) -> Result<Self> {
        let tensors = candle_core::safetensors::load_buffer(bytes, device)?;
        let get = |name: &str| -> Result<Var> {
            let t =
                tensors.get(name).ok_or_else(|| anyhow::anyhow!("label branch has no {name}"))?;
            Ok(Var::from_tensor(&t.to_dtype(DType::F32)?)?)
        };
        let layer = |name: &str| -> Result<LinearVars> {
            Ok(LinearVars { w: get(&format!("{name}.weight"))?, b: get(&format!("{name}.bias"))? })
        };
        Ok(Self {
            label1: layer("label1")?,
            label2: layer("label2")?,
            x0_label: layer("x0_label")?,
        })
    }

    fn named(&self) -> [(&'static str, &LinearVars); 3] {
        [("label1", &self.label1), ("label2", &self.label2), ("x0_label", &self.x0_label)]
    }
}

/// Label-table rows: `part / x0_scale` rounded and clamped to int8.
pub fn quantize_rows(part: &Tensor, x0_scale: f32) -> candle_core::Result<Vec<Vec<i8>>> {
    Ok(part
        .to_vec2::<f32>()?
        .iter()
        .map(|r| r.iter().map(|v| (v / x0_scale).round().clamp(-128.0, 127.0) as i8).collect())
        .collect())
}

/// `log Σ exp` along `dim`, keeping it.
fn logsumexp(x: &Tensor, dim: usize) -> Result<Tensor> {
    let max = x.max_keepdim(dim)?.detach();
    Ok(x.broadcast_sub(&max)?.exp()?.sum_keepdim(dim)?.log()?.broadcast_add(&max)?)
}

/// Log of the dual-softmax assignment `log A = log softmax_row(S) + log softmax_col(S)`,
/// `S = ⟨y_i, y_j⟩ / √d`, for every pair of the batch (graphs `2p` and `2p + 1`).
pub fn log_assignment(features: &Tensor, batch: &GraphBatch) -> Result<Tensor> {
    let device = features.device();
    let pairs = batch.sizes.len() / 2;
    let rows = (0..pairs).map(|p| batch.sizes[2 * p]).max().unwrap_or(0);
    let cols = (0..pairs).map(|p| batch.sizes[2 * p + 1]).max().unwrap_or(0);
    let padding = features.dim(0)? as u32; // index of an appended zero row
    let padded = Tensor::cat(&[features, &Tensor::zeros((1, FEATURE), DType::F32, device)?], 0)?;
    let gather =
        |graph: usize, width: usize| -> Vec<u32> {
            (0..width)
                .map(|i| {
                    if i < batch.sizes[graph] { (batch.offsets[graph] + i) as u32 } else { padding }
                })
                .collect()
        };
    let (mut src_index, mut ref_index, mut row_bias, mut col_bias) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for p in 0..pairs {
        src_index.extend(gather(2 * p, rows));
        ref_index.extend(gather(2 * p + 1, cols));
        row_bias.extend((0..rows).map(|i| if i < batch.sizes[2 * p] { 0.0f32 } else { -1e4 }));
        col_bias.extend((0..cols).map(|i| if i < batch.sizes[2 * p + 1] { 0.0f32 } else { -1e4 }));
    }
    let src = padded
        .index_select(&Tensor::from_vec(src_index, pairs * rows, device)?, 0)?
        .reshape((pairs, rows, FEATURE))?;
    let reference = padded
        .index_select(&Tensor::from_vec(ref_index, pairs * cols, device)?, 0)?
        .reshape((pairs, cols, FEATURE))?;
    let row_bias = Tensor::from_vec(row_bias, (pairs, rows, 1), device)?;
    let col_bias = Tensor::from_vec(col_bias, (pairs, 1, cols), device)?;
    let scores =
        (src.matmul(&reference.transpose(1, 2)?.contiguous()?)? / (FEATURE as f64).sqrt())?;
    let by_row = scores.broadcast_add(&col_bias)?;
    let by_col = scores.broadcast_add(&row_bias)?;
    let log_row = by_row.broadcast_sub(&logsumexp(&by_row, 2)?)?;
    let log_col = by_col.broadcast_sub(&logsumexp(&by_col, 1)?)?;
    Ok((log_row + log_col)?)
}

/// The published loss: `−Σ w log A_ij / Σ w` over the positives of every pair.
pub fn match_loss(log_a: &Tensor, pairs: &[&PairExample]) -> Result<Tensor> {
    let (_, rows, cols) = log_a.dims3()?;
    let mut target = vec![0.0f32; pairs.len() * rows * cols];
    let mut total = 0.0f32;
    for (p, pair) in pairs.iter().enumerate() {
        for &(i, j, w) in &pair.positives {
            target[p * rows * cols + i * cols + j] += w;
            total += w;
        }
    }
    let target = Tensor::from_vec(target, (pairs.len(), rows, cols), log_a.device())?;
    Ok(((target * log_a)?.sum_all()? * f64::from(-1.0 / total.max(1e-6)))?)
}
