//! int8 against float on the same inputs: per-node feature cosine and node-match agreement.

use std::collections::BTreeSet;

use anyhow::Result;
use candle_core::Tensor;
use sgreg_core::encode::{EncoderScratch, encode, feature_scores};
use sgreg_core::matching::{Match, NodeMatchConfig, ScoreMatrix, match_nodes};

use super::dataset::{K, graph_example, graph_of};
use super::net::{Encoder, GraphBatch};
use crate::labels::LabelVocabulary;
use crate::pipeline::{MATCHES, NODES};
use crate::scene::Scene;

/// How close the int8 encoder is to the float one.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct QuantReport {
    /// Pairs compared.
    pub pairs: usize,
    /// Nodes compared.
    pub nodes: usize,
    /// Mean cosine between float and int8 node features.
    pub mean_cosine: f64,
    /// Smallest cosine.
    pub min_cosine: f64,
    /// Node matches (dual softmax, mutual top-3, A > 0.1) of the float model.
    pub float_matches: usize,
    /// Node matches of the int8 model.
    pub int8_matches: usize,
    /// Matches both found.
    pub common_matches: usize,
}

impl QuantReport {
    /// F1 of the int8 matches against the float ones, percent.
    pub fn match_f1(&self) -> f64 {
        let total = self.float_matches + self.int8_matches;
        if total == 0 { 100.0 } else { 200.0 * self.common_matches as f64 / total as f64 }
    }
}

fn matches_of(scores: &mut ScoreMatrix<NODES, NODES>) -> BTreeSet<(u16, u16)> {
    let found: heapless::Vec<Match, MATCHES> =
        match_nodes(scores, &NodeMatchConfig::default()).unwrap_or_default();
    found.iter().map(|m| (m.src, m.reference)).collect()
}

/// Compares `encoder` (float) and `weights` (its int8 export) on scene pairs whose labels
/// `vocabulary` (the weights' table) names.
pub fn compare(
    encoder: &Encoder,
    embeddings: &Tensor,
    weights: &sgreg_weights::Model<'_>,
    vocabulary: &LabelVocabulary,
    pairs: &[(Scene, Scene)],
) -> Result<QuantReport> {
    let mut report = QuantReport { min_cosine: 1.0, ..Default::default() };
    let mut cosine_sum = 0.0;
    let mut scratch = Box::new(EncoderScratch::<NODES, K>::new());
    let classes = vocabulary.classes();
    for (src, reference) in pairs {
        let mut vocab = vocabulary.clone();
        let (g_src, t_src) = graph_of(src, &mut vocab, &classes)?;
        let (g_ref, t_ref) = graph_of(reference, &mut vocab, &classes)?;
        let examples = [graph_example(&g_src, &t_src), graph_example(&g_ref, &t_ref)];
        let batch = GraphBatch::new(&[&examples[0], &examples[1]], embeddings.device())?;
        let float = encoder.forward(&batch, embeddings)?.features.to_vec2::<f32>()?;
        let (float_src, float_ref) = float.split_at(g_src.len());
        let int8_src = encode(&g_src, &t_src, weights, &mut scratch)
            .map_err(|e| anyhow::anyhow!("{}: {e}", src.name))?;
        let int8_ref = encode(&g_ref, &t_ref, weights, &mut scratch)
            .map_err(|e| anyhow::anyhow!("{}: {e}", reference.name))?;
        for (f, q) in float.iter().zip(int8_src.iter().chain(&int8_ref)) {
            let q: Vec<f32> = q.values.iter().map(|&v| f32::from(v) * q.scale).collect();
            let c = f64::from(crate::embed::cosine(f, &q));
            cosine_sum += c;
            report.min_cosine = report.min_cosine.min(c);
            report.nodes += 1;
        }
        let mut scores = Box::new(ScoreMatrix::<NODES, NODES>::new());
        let inv_sqrt_d = 1.0 / (sgreg_core::encode::FEATURE as f32).sqrt();
        scores.resize(float_src.len(), float_ref.len())?;
        scores.fill_with(|r, c| {
            float_src[r].iter().zip(&float_ref[c]).map(|(a, b)| a * b).sum::<f32>() * inv_sqrt_d
        });
        let float_matches = matches_of(&mut scores);
        feature_scores(&int8_src, &int8_ref, &mut *scores)?;
        let int8_matches = matches_of(&mut scores);
        report.float_matches += float_matches.len();
        report.int8_matches += int8_matches.len();
        report.common_matches += float_matches.intersection(&int8_matches).count();
        report.pairs += 1;
    }
    report.mean_cosine = cosine_sum / report.nodes.max(1) as f64;
    Ok(report)
}
