//! A training-free node descriptor: the baseline the learned encoder must beat, and what the
//! core matches with when no weights are loaded.
//!
//! Every component is invariant to yaw and translation: the log of the box extent, the share of
//! neighbours per label bucket, and soft histograms of the triplet edge lengths and xy angles.

use super::scores::ScoreMatrix;
use crate::graph::{Edges, SceneGraph, Triplets};

/// Values per descriptor.
pub const DESCRIPTOR_DIM: usize = 24;
const EXTENT: usize = 0; // 3 values: ln(1 + extent), metres
const DEGREE: usize = 3; // 1 value: ln(1 + degree)
const LENGTHS: usize = 4; // 8 bins over 0–4 m of triplet edge lengths
const ANGLES: usize = 12; // 4 bins over [−1, 1] of the triplet cos_xy
const LABELS: usize = 16; // 8 buckets (label id mod 8) of the neighbours' labels
const LENGTH_BINS: usize = 8;
const LENGTH_BIN_M: f32 = 0.5;
const ANGLE_BINS: usize = 4;
const LABEL_BUCKETS: usize = 8;

/// Descriptors of the nodes of one graph, by node index.
#[derive(Debug, Clone, PartialEq)]
pub struct Descriptors<const N: usize> {
    values: [[f32; DESCRIPTOR_DIM]; N],
    labels: [u16; N],
    count: usize,
}

/// How descriptor distances become scores.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct DescriptorScoreConfig {
    /// `S = −|d_i − d_j|² / temperature − label_penalty · [labels differ]`.
    pub temperature: f32,
    /// Score subtracted when the two labels differ.
    pub label_penalty: f32,
}

impl Default for DescriptorScoreConfig {
    fn default() -> Self {
        Self { temperature: 0.05, label_penalty: 5.0 }
    }
}

impl<const N: usize> Descriptors<N> {
    /// Computes the descriptor of every node.
    pub fn compute<const E: usize, const K: usize>(
        graph: &SceneGraph<N>,
        edges: &Edges<E>,
        triplets: &Triplets<N, K>,
    ) -> Self {
        let mut out = Self { values: [[0.0; DESCRIPTOR_DIM]; N], labels: [0; N], count: 0 };
        for ((i, node), (d, label)) in
            graph.nodes().iter().enumerate().zip(out.values.iter_mut().zip(&mut out.labels))
        {
            *label = node.label;
            for axis in 0..3 {
                d[EXTENT + axis] = libm::log1pf(node.extent[axis]);
            }
            let mut degree = 0usize;
            for (j, _) in edges.neighbours(i) {
                if let Some(neighbour) = graph.nodes().get(j) {
                    d[LABELS + usize::from(neighbour.label) % LABEL_BUCKETS] += 1.0;
                    degree += 1;
                }
            }
            d[DEGREE] = libm::log1pf(degree as f32);
            normalise(&mut d[LABELS..LABELS + LABEL_BUCKETS]);
            for g in triplets.of(i).iter().filter_map(|t| t.geometry(graph, i)) {
                soft_bin(&mut d[LENGTHS..LENGTHS + LENGTH_BINS], g.d_ij / LENGTH_BIN_M - 0.5);
                soft_bin(&mut d[LENGTHS..LENGTHS + LENGTH_BINS], g.d_ik / LENGTH_BIN_M - 0.5);
                let angle_pos = (g.cos_xy + 1.0) * 0.5 * (ANGLE_BINS - 1) as f32;
                soft_bin(&mut d[ANGLES..ANGLES + ANGLE_BINS], angle_pos);
            }
            normalise(&mut d[LENGTHS..LENGTHS + LENGTH_BINS]);
            normalise(&mut d[ANGLES..ANGLES + ANGLE_BINS]);
            out.count = i + 1;
        }
        out
    }

    /// Number of descriptors.
    pub fn len(&self) -> usize {
        self.count
    }

    /// True when there is none.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Descriptor of node index `i`.
    pub fn get(&self, i: usize) -> Option<&[f32; DESCRIPTOR_DIM]> {
        if i < self.count { self.values.get(i) } else { None }
    }

    /// Scores of every source node (rows) against every reference node (columns) into `out`,
    /// which is resized to `self.len() × reference.len()`.
    pub fn scores_against<const M: usize, const R: usize, const C: usize>(
        &self,
        reference: &Descriptors<M>,
        config: &DescriptorScoreConfig,
        out: &mut ScoreMatrix<R, C>,
    ) -> Result<(), super::MatrixError> {
        out.resize(self.count, reference.count)?;
        out.fill_with(|i, j| {
            let (a, b) = (&self.values[i], &reference.values[j]);
            let distance: f32 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
            let penalty =
                if self.labels[i] == reference.labels[j] { 0.0 } else { config.label_penalty };
            -distance / config.temperature - penalty
        });
        Ok(())
    }
}

/// Adds a unit of mass at fractional bin position `position`, split linearly between the two
/// nearest bins and clamped to the histogram.
fn soft_bin(bins: &mut [f32], position: f32) {
    let last = bins.len().saturating_sub(1) as f32;
    let position = position.clamp(0.0, last);
    let lower = libm::floorf(position);
    let fraction = position - lower;
    let lower = lower as usize;
    if let Some(b) = bins.get_mut(lower) {
        *b += 1.0 - fraction;
    }
    if let Some(b) = bins.get_mut(lower + 1) {
        *b += fraction;
    }
}

fn normalise(bins: &mut [f32]) {
    let total: f32 = bins.iter().sum();
    if total > 0.0 {
        bins.iter_mut().for_each(|b| *b /= total);
    }
}
