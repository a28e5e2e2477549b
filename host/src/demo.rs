//! `sgreg demo`: coarse registration of the sample office that ships with the core
//! (`sgreg_core::sample`) with the learned int8 encoder and the shipped weights, checked
//! against its ground truth.

use anyhow::{Context, Result};
use sgreg_core::coarse::{CoarseConfig, CoarseWorkspace};
use sgreg_core::graph::SceneGraph;
use sgreg_core::pose::Transform;
use sgreg_core::sample::{
    SOURCE_ID_OFFSET, office_reference, office_source, office_t_ref_src, relabel,
};

use crate::learned::LearnedModel;

use crate::metrics::{is_success, rre_deg, rte_m, to_f64};

/// Node capacity used by the demo (the device default).
const NODES: usize = 64;
/// Match capacity: mutual top-3 gives at most 3 per node.
const MATCHES: usize = 3 * NODES;

/// One node match of the demo, by node ids.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoMatch {
    /// Source node id.
    pub src_id: u16,
    /// Reference node id.
    pub ref_id: u16,
    /// Label of the source node.
    pub label: &'static str,
    /// Dual-softmax confidence.
    pub confidence: f32,
    /// GNC kept it.
    pub inlier: bool,
    /// The ground truth pairs these two nodes.
    pub correct: bool,
}

/// What the demo found.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoReport {
    /// Nodes of the source and reference views (ceilings dropped).
    pub nodes: [usize; 2],
    /// Edges of each view.
    pub edges: [usize; 2],
    /// Triplets of each view.
    pub triplets: [usize; 2],
    /// Node matches.
    pub matches: Vec<DemoMatch>,
    /// Estimated `T_ref_src`.
    pub estimate: Transform,
    /// Ground-truth `T_ref_src`.
    pub truth: Transform,
    /// GNC inlier ratio over the matches.
    pub inlier_ratio: f32,
    /// GNC iterations.
    pub gnc_iterations: usize,
    /// Rotation error, degrees.
    pub rre_deg: f64,
    /// Translation error, metres.
    pub rte_m: f64,
}

impl DemoReport {
    /// RRE < 5° and RTE < 0.2 m.
    pub fn success(&self) -> bool {
        is_success(self.rre_deg, self.rte_m)
    }

    /// The report as JSON.
    pub fn to_json(&self) -> serde_json::Value {
        let pose = |t: &Transform| {
            let m = t.to_homogeneous();
            serde_json::json!(
                (0..4).map(|r| (0..4).map(|c| m[(r, c)]).collect::<Vec<_>>()).collect::<Vec<_>>()
            )
        };
        serde_json::json!({
            "nodes": self.nodes, "edges": self.edges, "triplets": self.triplets,
            "matches": self.matches.iter().map(|m| serde_json::json!({
                "src_id": m.src_id, "ref_id": m.ref_id, "label": m.label,
                "confidence": m.confidence, "inlier": m.inlier, "correct": m.correct,
            })).collect::<Vec<_>>(),
            "t_ref_src": pose(&self.estimate), "t_ref_src_gt": pose(&self.truth),
            "inlier_ratio": self.inlier_ratio, "gnc_iterations": self.gnc_iterations,
            "rre_deg": self.rre_deg, "rte_m": self.rte_m, "success": self.success(),
        })
    }
}

/// Runs the coarse registration of the sample pair.
pub fn run() -> Result<DemoReport> {
    let learned = LearnedModel::shipped()?;
    let names = &learned.model.names;
    let src: SceneGraph<NODES> = relabel(&office_source()?, names).context("source view")?;
    let reference: SceneGraph<NODES> =
        relabel(&office_reference()?, names).context("reference view")?;
    // ≈ 96 KB of buffers: on the heap here, in a `static` on firmware.
    let mut workspace = Box::new(CoarseWorkspace::<NODES, MATCHES>::new());
    let config = CoarseConfig::default();
    let coarse = |e| anyhow::anyhow!("coarse registration failed: {e}");
    let result = workspace
        .register_learned(&src, &reference, &learned.classes, &learned.model, &config)
        .map_err(coarse)?;

    let graphs = workspace.graphs();
    let (edges, triplets) = (workspace.edges(), workspace.triplets());
    let counts = (
        [graphs[0].len(), graphs[1].len()],
        [edges[0].len(), edges[1].len()],
        [triplets[0].len(), triplets[1].len()],
    );
    let [src_graph, ref_graph] = graphs;
    let matches = result
        .matches
        .iter()
        .zip(&result.inliers)
        .filter_map(|(m, &inlier)| {
            let a = src_graph.nodes().get(usize::from(m.src))?;
            let b = ref_graph.nodes().get(usize::from(m.reference))?;
            Some(DemoMatch {
                src_id: a.id,
                ref_id: b.id,
                label: names.get(a.label).unwrap_or("?"),
                confidence: m.confidence,
                inlier,
                correct: a.id == b.id + SOURCE_ID_OFFSET,
            })
        })
        .collect();
    let truth = office_t_ref_src();
    let estimate = result.pose.transform;
    Ok(DemoReport {
        nodes: counts.0,
        edges: counts.1,
        triplets: counts.2,
        matches,
        estimate,
        truth,
        inlier_ratio: result.pose.inlier_ratio,
        gnc_iterations: result.pose.iterations,
        rre_deg: rre_deg(&to_f64(&estimate), &to_f64(&truth)),
        rte_m: rte_m(&to_f64(&estimate), &to_f64(&truth)),
    })
}

/// The report as text for a person.
pub fn render(report: &DemoReport) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let [s, r] = report.nodes;
    let _ = writeln!(
        out,
        "sgreg demo — coarse registration of the sample office (8 × 6 m), learned int8 encoder"
    );
    let _ = writeln!(
        out,
        "  source view    {s:>3} nodes {:>4} edges {:>5} triplets",
        report.edges[0], report.triplets[0]
    );
    let _ = writeln!(
        out,
        "  reference view {r:>3} nodes {:>4} edges {:>5} triplets",
        report.edges[1], report.triplets[1]
    );
    let correct = report.matches.iter().filter(|m| m.correct).count();
    let _ = writeln!(
        out,
        "  node matches   {} ({} correct by ground truth)",
        report.matches.len(),
        correct
    );
    let _ = writeln!(out, "    src  ref  label        conf   gnc      truth");
    for m in &report.matches {
        let _ = writeln!(
            out,
            "    {:>3}  {:>3}  {:<11} {:>5.3}  {:<7}  {}",
            m.src_id,
            m.ref_id,
            m.label,
            m.confidence,
            if m.inlier { "inlier" } else { "outlier" },
            if m.correct { "✓" } else { "✗" },
        );
    }
    let yaw = |t: &Transform| {
        let m = t.rotation.matrix();
        f64::from(m[(1, 0)]).atan2(f64::from(m[(0, 0)])).to_degrees()
    };
    let v = |t: &Transform| t.translation.vector;
    let (e, g) = (&report.estimate, &report.truth);
    let _ = writeln!(
        out,
        "  T_ref_src      yaw {:>7.2}°  t = ({:.3}, {:.3}, {:.3}) m",
        yaw(e),
        v(e).x,
        v(e).y,
        v(e).z
    );
    let _ = writeln!(
        out,
        "  ground truth   yaw {:>7.2}°  t = ({:.3}, {:.3}, {:.3}) m",
        yaw(g),
        v(g).x,
        v(g).y,
        v(g).z
    );
    let _ = writeln!(
        out,
        "  GNC            {} iterations, inlier ratio {:.2}",
        report.gnc_iterations, report.inlier_ratio
    );
    let _ = writeln!(
        out,
        "  error          RRE {:.3}°  RTE {:.3} m  → {}",
        report.rre_deg,
        report.rte_m,
        if report.success() {
            "success (RRE < 5°, RTE < 0.2 m)"
        } else {
            "FAILED (needs RRE < 5°, RTE < 0.2 m)"
        }
    );
    let _ = writeln!(
        out,
        "next: `sgreg register SRC_SCENE REF_SCENE --gt T_ref_src.txt` on your own maps, \
         `sgreg bench PAIRSET` on a pair set, `sgreg --help` for everything else"
    );
    out
}
