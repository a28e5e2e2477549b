//! Training and evaluation examples: scene pairs turned into what the encoder sees.
//!
//! A scene becomes a core graph (labels mapped to vocabulary ids, ceilings dropped), its edges
//! and triplets are built by the core exactly as on the device, and each triplet's geometric
//! embedding comes from the core's sinusoids. Positives are the ground-truth node matches
//! (mutual best IoU > 0.3), weighted by 2·IoU as published.

use std::collections::HashMap;

use anyhow::{Context, Result};
use sgreg_core::encode::sinusoid::{TRIPLET_EMBEDDING, embed_triplet};
use sgreg_core::graph::{Edges, LabelClasses, SceneGraph, Triplet, Triplets};

use crate::labels::LabelVocabulary;
use crate::metrics::{NodeOverlap, Transform64};
use crate::pipeline::NODES;
use crate::scene::Scene;

/// Triplets per anchor (the published K).
pub const K: usize = sgreg_core::graph::triplets::DEFAULT_TRIPLETS_PER_NODE;

/// One scene as the encoder sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct GraphExample {
    /// Node ids, in graph order.
    pub ids: Vec<u16>,
    /// Label id of each node.
    pub labels: Vec<u16>,
    /// Extent of each node, metres.
    pub extents: Vec<[f32; 3]>,
    /// Per node: its triplets as `(j, k, g)` (node indices and the 48-value embedding).
    pub triplets: Vec<Vec<(u16, u16, [f32; TRIPLET_EMBEDDING])>>,
}

/// One pair with its positives.
#[derive(Debug, Clone)]
pub struct PairExample {
    /// `SRC-REF`.
    pub name: String,
    /// Source graph.
    pub src: GraphExample,
    /// Reference graph.
    pub reference: GraphExample,
    /// Positives `(src index, ref index, weight = 2·IoU)`.
    pub positives: Vec<(usize, usize, f32)>,
    /// The two core graphs (ceilings dropped) the examples came from, for augmentation.
    pub graphs: Box<[SceneGraph<NODES>; 2]>,
    /// Floors, walls and ceilings of the vocabulary.
    pub classes: LabelClasses,
}

/// How a pair is spoiled for one training step (fresh draws each time it is sampled).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Augmentation {
    /// Chance that a node other than a floor or wall is dropped from a view.
    pub drop: f64,
    /// Standard deviation of the center jitter, metres (per axis).
    pub center_sigma_m: f32,
    /// Extents are scaled by a factor uniform in `1 ± extent_jitter`.
    pub extent_jitter: f32,
    /// Chance that one view (source or reference, even odds) is cut by a random vertical plane:
    /// the nodes beyond it are dropped, floors excepted, so the pair overlaps less. The plane
    /// passes through the node at a share of the view uniform in [`CROP_KEEP`] (in the order
    /// along its normal), so it keeps that share plus one node, and the floors beyond it. 0
    /// draws nothing (the shipped weights were trained so; a test pins the draws).
    pub crop: f64,
}

/// Share of a view's nodes a crop keeps (see [`Augmentation::crop`]).
pub const CROP_KEEP: std::ops::RangeInclusive<f64> = 0.4..=0.8;

impl Augmentation {
    /// An error unless `drop` and `crop` are probabilities (`sgreg train` checks before it loads
    /// any data; [`PairExample::augmented`] checks again, since a bad chance would panic there).
    pub fn check(&self) -> Result<()> {
        for (name, chance) in [("drop", self.drop), ("crop", self.crop)] {
            anyhow::ensure!(
                (0.0..=1.0).contains(&chance),
                "augmentation {name}: {chance} is not a probability in [0, 1]"
            );
        }
        Ok(())
    }
}

impl Default for Augmentation {
    fn default() -> Self {
        Self { drop: 0.15, center_sigma_m: 0.05, extent_jitter: 0.15, crop: 0.0 }
    }
}

impl PairExample {
    /// A spoiled copy: nodes dropped, centers and extents jittered, edges and triplets rebuilt
    /// by the core, positives remapped.
    pub fn augmented(&self, augmentation: &Augmentation, rng: &mut impl rand::Rng) -> Result<Self> {
        use rand_distr::{Distribution, Normal};
        augmentation.check()?;
        let noise = Normal::new(0.0f32, augmentation.center_sigma_m.max(1e-6))?;
        let mut maps: [Vec<Option<usize>>; 2] = [Vec::new(), Vec::new()];
        let mut graphs = Box::new([SceneGraph::<NODES>::new(), SceneGraph::<NODES>::new()]);
        let mut examples = Vec::with_capacity(2);
        // The view cut by a plane, if any: the side, the plane's normal (xy) and its offset.
        let crop = if augmentation.crop > 0.0 && rng.random_bool(augmentation.crop) {
            let side = usize::from(rng.random_bool(0.5));
            let angle = rng.random_range(0.0..std::f32::consts::TAU);
            let normal = (angle.cos(), angle.sin());
            let mut along: Vec<f32> =
                self.graphs[side].nodes().iter().map(|n| along_normal(n, normal)).collect();
            along.sort_by(f32::total_cmp);
            let keep = rng.random_range(CROP_KEEP);
            let last = ((along.len() as f64 * keep) as usize).min(along.len().saturating_sub(1));
            along.get(last).map(|&offset| (side, normal, offset))
        } else {
            None
        };
        for side in 0..2 {
            let source = &self.graphs[side];
            for node in source.nodes() {
                let floor = self.classes.floor.contains(&node.label);
                let structural = floor || self.classes.wall.contains(&node.label);
                let cut = crop.is_some_and(|(s, normal, offset)| {
                    s == side && !floor && along_normal(node, normal) > offset
                });
                if cut || (!structural && rng.random_bool(augmentation.drop)) {
                    maps[side].push(None);
                    continue;
                }
                let mut n = *node;
                if !structural {
                    for d in 0..3 {
                        n.center[d] += noise.sample(rng);
                        let factor = 1.0
                            + rng.random_range(
                                -augmentation.extent_jitter..=augmentation.extent_jitter,
                            );
                        n.extent[d] *= factor;
                    }
                }
                maps[side].push(Some(graphs[side].len()));
                graphs[side].push(n).map_err(|e| anyhow::anyhow!("augmenting: {e}"))?;
            }
            let edges: Edges = Edges::build(&graphs[side], &self.classes)
                .map_err(|e| anyhow::anyhow!("augmenting {}: edges: {e}", self.name))?;
            let triplets = Triplets::build(&graphs[side], &edges);
            examples.push(graph_example(&graphs[side], &triplets));
        }
        let positives = self
            .positives
            .iter()
            .filter_map(|&(i, j, w)| Some(((*maps[0].get(i)?)?, (*maps[1].get(j)?)?, w)))
            .collect();
        let reference =
            examples.pop().unwrap_or_else(|| graph_example(&graphs[1], &Triplets::new()));
        let src = examples.pop().unwrap_or_else(|| graph_example(&graphs[0], &Triplets::new()));
        Ok(Self {
            name: self.name.clone(),
            src,
            reference,
            positives,
            graphs,
            classes: self.classes.clone(),
        })
    }
}

/// A node's center along a horizontal unit `normal` (x, y), metres.
fn along_normal(node: &sgreg_core::graph::Node, normal: (f32, f32)) -> f32 {
    node.center.x * normal.0 + node.center.y * normal.1
}

/// The core graph of `scene` with ceilings dropped, and its triplets.
pub fn graph_of(
    scene: &Scene,
    vocabulary: &mut LabelVocabulary,
    classes: &LabelClasses,
) -> Result<(SceneGraph<NODES>, Triplets<NODES, K>)> {
    let (mut graph, _) = scene.to_graph::<NODES>(vocabulary)?;
    graph.drop_labels(&classes.ceiling);
    let edges: Edges = Edges::build(&graph, classes)
        .map_err(|e| anyhow::anyhow!("scene {}: edges: {e}", scene.name))?;
    let triplets = Triplets::build(&graph, &edges);
    Ok((graph, triplets))
}

/// The encoder's view of a graph.
pub fn graph_example(graph: &SceneGraph<NODES>, triplets: &Triplets<NODES, K>) -> GraphExample {
    let nodes = graph.nodes();
    GraphExample {
        ids: nodes.iter().map(|n| n.id).collect(),
        labels: nodes.iter().map(|n| n.label).collect(),
        extents: nodes.iter().map(|n| [n.extent.x, n.extent.y, n.extent.z]).collect(),
        triplets: (0..nodes.len())
            .map(|i| {
                // Built for this graph, so every triplet has its geometry.
                let embed = |t: &Triplet| Some((t.j, t.k, embed_triplet(&t.geometry(graph, i)?)));
                triplets.of(i).iter().filter_map(embed).collect()
            })
            .collect(),
    }
}

/// Builds the example of one pair. `vocabulary` must already hold every label (it is the
/// weights' vocabulary; labels outside it are an error so training never invents ids).
pub fn pair_example(
    name: String,
    src: &Scene,
    reference: &Scene,
    t_ref_src: &Transform64,
    vocabulary: &LabelVocabulary,
) -> Result<PairExample> {
    let mut vocab = vocabulary.clone();
    let classes = vocab.classes();
    let (g_src, t_src) = graph_of(src, &mut vocab, &classes)?;
    let (g_ref, t_ref) = graph_of(reference, &mut vocab, &classes)?;
    if vocab.names().count() != vocabulary.names().count() {
        let unknown: Vec<&str> = vocab.names().skip(vocabulary.names().count()).collect();
        anyhow::bail!("pair {name}: labels outside the vocabulary: {unknown:?}");
    }
    let (src_example, ref_example) = (graph_example(&g_src, &t_src), graph_example(&g_ref, &t_ref));
    let overlap = NodeOverlap::compute(src, reference, t_ref_src);
    let index = |ids: &[u16]| -> HashMap<u16, usize> {
        ids.iter().enumerate().map(|(i, &id)| (id, i)).collect()
    };
    let (src_index, ref_index) = (index(&src_example.ids), index(&ref_example.ids));
    let positives = overlap
        .gt_matches
        .iter()
        .filter_map(|&(a, b)| {
            let w = 2.0 * overlap.of(a, b) as f32;
            Some((*src_index.get(&a)?, *ref_index.get(&b)?, w))
        })
        .collect();
    Ok(PairExample {
        name,
        src: src_example,
        reference: ref_example,
        positives,
        graphs: Box::new([g_src, g_ref]),
        classes,
    })
}

/// Examples of the real pairs of `pairset` whose two scenes both satisfy `keep` (by scene name).
pub fn real_examples(
    pairset: &std::path::Path,
    vocabulary: &LabelVocabulary,
    keep: impl Fn(&str) -> bool,
) -> Result<Vec<PairExample>> {
    let set = crate::io::PairSet::open(pairset)
        .with_context(|| format!("opening {}", pairset.display()))?;
    let mut out = Vec::new();
    for pair in set.pairs.iter().filter(|p| keep(&p.src) && keep(&p.reference)) {
        let src = crate::io::read_scene(&pair.src_dir)?;
        let reference = crate::io::read_scene(&pair.ref_dir)?;
        out.push(pair_example(pair.name(), &src, &reference, &pair.t_ref_src, vocabulary)?);
    }
    Ok(out)
}

/// Whether a scene belongs to the training scans scene0000–scene0003 (the rest validates).
pub fn is_training_scene(name: &str) -> bool {
    ["scene0000", "scene0001", "scene0002", "scene0003"].iter().any(|s| name.starts_with(s))
}
