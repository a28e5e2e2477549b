//! Matching (DESIGN §4, §5): scores → dual softmax or Sinkhorn → mutual top-k.

mod descriptor;
mod scores;
mod sinkhorn;
mod softmax;
mod topk;

pub use descriptor::{DESCRIPTOR_DIM, DescriptorScoreConfig, Descriptors};
pub use scores::{MatrixError, ScoreMatrix};
pub use sinkhorn::{SinkhornConfig, log_sinkhorn, sinkhorn_assignment};
pub use softmax::dual_softmax;
pub use topk::{MAX_K, Match, TopKError, mutual_top_k, mutual_top_k_into};

/// Node-matching settings (published: mutual top-3 with `A > 0.1`).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct NodeMatchConfig {
    /// k of the mutual top-k.
    pub k: usize,
    /// Minimum dual-softmax assignment.
    pub threshold: f32,
}

impl Default for NodeMatchConfig {
    fn default() -> Self {
        Self { k: 3, threshold: 0.1 }
    }
}

/// Node matching: dual softmax over `scores` (in place), then mutual top-k.
pub fn match_nodes<const R: usize, const C: usize, const M: usize>(
    scores: &mut ScoreMatrix<R, C>,
    config: &NodeMatchConfig,
) -> Result<heapless::Vec<Match, M>, TopKError> {
    let mut matches = heapless::Vec::new();
    match_nodes_into(scores, config, &mut matches)?;
    Ok(matches)
}

/// [`match_nodes`] into `matches` (cleared first).
pub fn match_nodes_into<const R: usize, const C: usize, const M: usize>(
    scores: &mut ScoreMatrix<R, C>,
    config: &NodeMatchConfig,
    matches: &mut heapless::Vec<Match, M>,
) -> Result<(), TopKError> {
    matches.clear();
    dual_softmax(scores)?;
    mutual_top_k_into(scores, config.k, config.threshold, matches)
}
