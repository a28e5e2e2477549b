//! `sgreg stats`: the statistics that say whether a pair set looks like real mapping output —
//! nodes per scene, node degree under the published edge rule, the label histogram and the
//! share of nodes matched across each pair.

use std::collections::{BTreeMap, HashMap};

use anyhow::Result;
use sgreg_core::graph::Edges;

use crate::io::{PairSet, read_scene};
use crate::labels::LabelVocabulary;

/// Statistics of one pair set.
#[derive(Debug, Clone, PartialEq)]
pub struct SetStats {
    /// Distinct scenes.
    pub scenes: usize,
    /// Pairs.
    pub pairs: usize,
    /// Nodes per scene: mean, median, min, max.
    pub nodes: [f64; 4],
    /// Mean node degree (published edge rule, floors and walls included).
    pub mean_degree: f64,
    /// Matched nodes / nodes of the smaller view, mean over pairs (pairs with a match list).
    pub overlap: f64,
    /// Share of nodes per label, most frequent first.
    pub labels: Vec<(String, f64)>,
}

/// Computes the statistics of `set`.
pub fn compute(set: &PairSet) -> Result<SetStats> {
    let mut scenes: BTreeMap<std::path::PathBuf, usize> = BTreeMap::new();
    let mut overlaps = Vec::new();
    for pair in &set.pairs {
        let mut sizes = [0usize; 2];
        for (side, dir) in [&pair.src_dir, &pair.ref_dir].into_iter().enumerate() {
            if !scenes.contains_key(dir) {
                scenes.insert(dir.clone(), read_scene(dir)?.nodes.len());
            }
            sizes[side] = scenes[dir];
        }
        if let Some(m) = &pair.matches {
            overlaps.push(m.len() as f64 / sizes[0].min(sizes[1]).max(1) as f64);
        }
    }
    let mut counts: Vec<f64> = Vec::new();
    let mut labels: HashMap<String, usize> = HashMap::new();
    let (mut degree_sum, mut node_sum) = (0usize, 0usize);
    for dir in scenes.keys() {
        let scene = read_scene(dir)?;
        counts.push(scene.nodes.len() as f64);
        for n in &scene.nodes {
            *labels.entry(n.label.clone()).or_default() += 1;
        }
        let mut vocabulary = LabelVocabulary::new();
        let (graph, _) = scene.to_graph::<256>(&mut vocabulary)?;
        let edges = Edges::<8192>::build(&graph, &vocabulary.classes())
            .map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
        degree_sum += 2 * edges.len();
        node_sum += graph.len();
    }
    counts.sort_by(f64::total_cmp);
    let total: usize = labels.values().sum();
    let mut labels: Vec<(String, f64)> =
        labels.into_iter().map(|(l, c)| (l, c as f64 / total.max(1) as f64)).collect();
    labels.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    let n = counts.len().max(1) as f64;
    Ok(SetStats {
        scenes: scenes.len(),
        pairs: set.pairs.len(),
        nodes: [
            counts.iter().sum::<f64>() / n,
            counts.get(counts.len() / 2).copied().unwrap_or(0.0),
            counts.first().copied().unwrap_or(0.0),
            counts.last().copied().unwrap_or(0.0),
        ],
        mean_degree: degree_sum as f64 / node_sum.max(1) as f64,
        overlap: overlaps.iter().sum::<f64>() / overlaps.len().max(1) as f64,
        labels,
    })
}

/// The statistics as text.
pub fn render(s: &SetStats) -> String {
    let top: Vec<String> =
        s.labels.iter().take(12).map(|(l, f)| format!("{l} {:.1}%", 100.0 * f)).collect();
    format!(
        "scenes {}  pairs {}\nnodes/scene  mean {:.1}  median {:.0}  min {:.0}  max {:.0}\n\
         mean degree  {:.2}\nmatched share of the smaller view  {:.1}%\nlabels ({} distinct)  {}\n",
        s.scenes,
        s.pairs,
        s.nodes[0],
        s.nodes[1],
        s.nodes[2],
        s.nodes[3],
        s.mean_degree,
        100.0 * s.overlap,
        s.labels.len(),
        top.join(", ")
    )
}

/// The statistics as JSON.
pub fn to_json(s: &SetStats) -> serde_json::Value {
    serde_json::json!({
        "scenes": s.scenes, "pairs": s.pairs,
        "nodes_per_scene": { "mean": s.nodes[0], "median": s.nodes[1], "min": s.nodes[2], "max": s.nodes[3] },
        "mean_degree": s.mean_degree, "matched_share": s.overlap,
        "labels": s.labels.iter().map(|(l, f)| serde_json::json!({ "label": l, "share": f })).collect::<Vec<_>>(),
    })
}
