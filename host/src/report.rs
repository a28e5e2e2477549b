//! The output of `sgreg register`, as text for a person and JSON for a program.

use crate::metrics::{Transform64, is_success, rmse, rre_deg, rte_m, to_f64};
use crate::pipeline::Registration;
use crate::scene::Scene;

/// Both renderings of one registration.
pub struct Report {
    /// For a terminal.
    pub text: String,
    /// For a program.
    pub json: serde_json::Value,
}

/// Renders `registration` of `src`, scored against `truth` when given.
pub fn registration(
    src: &Scene,
    registration: &Registration,
    truth: Option<&Transform64>,
) -> Report {
    use std::fmt::Write;
    let label = |id: u16| src.nodes.iter().find(|n| n.id == id).map_or("?", |n| n.label.as_str());
    let mut text = String::new();
    let _ = writeln!(text, "node matches: {}", registration.matches.len());
    let _ = writeln!(text, "    src    ref  label            conf  gnc");
    for m in &registration.matches {
        let _ = writeln!(
            text,
            "  {:>5}  {:>5}  {:<15} {:>5.3}  {}",
            m.src_id,
            m.ref_id,
            label(m.src_id),
            m.confidence,
            if m.inlier { "inlier" } else { "outlier" }
        );
    }
    // `matches`: `[src_id, ref_id, score]`; `match_inliers`: whether GNC kept each.
    let matches: Vec<serde_json::Value> = registration
        .matches
        .iter()
        .map(|m| serde_json::json!([m.src_id, m.ref_id, m.confidence]))
        .collect();
    let inliers: Vec<bool> = registration.matches.iter().map(|m| m.inlier).collect();
    let [graph_ms, match_ms, pose_ms] = registration.stage_ms;
    let _ = writeln!(
        text,
        "timing: graph {graph_ms:.3} ms, match {match_ms:.3} ms, pose {pose_ms:.3} ms"
    );
    let mut json = serde_json::json!({
        "matches": matches,
        "match_inliers": inliers,
        "accepted": registration.accepted(),
        "timing_ms": {"graph": graph_ms, "match": match_ms, "pose": pose_ms},
    });
    match &registration.pose {
        Ok(pose) => {
            let t = to_f64(&pose.transform);
            let _ = writeln!(
                text,
                "T_ref_src (inlier ratio {:.2}, {} inliers):",
                pose.inlier_ratio, pose.inlier_count
            );
            matrix(&mut text, &mut json, &t);
            json["inlier_ratio"] = pose.inlier_ratio.into();
            json["inliers"] = pose.inlier_count.into();
            if let Some(truth) = truth {
                against_truth(&mut text, &mut json, src, &t, truth);
            }
        }
        Err(e) => {
            let _ = writeln!(text, "no pose: {e}");
            json["error"] = e.to_string().into();
        }
    }
    let verdict = registration.verdict();
    let _ = writeln!(text, "registration {verdict}");
    Report { text, json }
}

/// Appends the 4 × 4 matrix of `t` to the text and as `T_ref_src` to the JSON.
fn matrix(text: &mut String, json: &mut serde_json::Value, t: &Transform64) {
    use std::fmt::Write;
    let m = t.to_homogeneous();
    for r in 0..4 {
        let row: Vec<String> = (0..4).map(|c| format!("{:>12.6}", m[(r, c)])).collect();
        let _ = writeln!(text, "  {}", row.join(" "));
    }
    json["T_ref_src"] = (0..4).map(|r| (0..4).map(|c| m[(r, c)]).collect::<Vec<_>>()).collect();
}

/// Appends the errors of `t` against `truth` to both renderings.
fn against_truth(
    text: &mut String,
    json: &mut serde_json::Value,
    src: &Scene,
    t: &Transform64,
    truth: &Transform64,
) {
    use std::fmt::Write;
    let (rre, rte, err) = (rre_deg(t, truth), rte_m(t, truth), rmse(&src.points, t, truth));
    let verdict = if is_success(rre, rte) { "success" } else { "failure" };
    let _ = writeln!(
        text,
        "against ground truth: RRE {rre:.3}°  RTE {rte:.3} m  RMSE {err:.3} m  → {verdict}"
    );
    json["rre_deg"] = rre.into();
    json["rte_m"] = rte.into();
    json["rmse_m"] = err.into();
    json["success"] = is_success(rre, rte).into();
}

/// Renders a dense registration: the coarse report, then the dense pose, which replaces the
/// coarse one in `T_ref_src`, `accepted` and the ground-truth errors; the coarse pose stays
/// under `coarse`.
pub fn dense(
    src: &Scene,
    registration: &crate::dense::DenseRegistration,
    truth: Option<&Transform64>,
) -> Report {
    use std::fmt::Write;
    let coarse = self::registration(src, &registration.coarse, truth);
    let mut text = format!("coarse stage:\n{}", coarse.text);
    let mut json = serde_json::json!({ "coarse": coarse.json });
    if let Some(matches) = json["coarse"].get("matches").cloned() {
        json["matches"] = matches;
    }
    let [coarse_ms, points_ms, solve_ms] = registration.stage_ms;
    let _ = writeln!(
        text,
        "dense stage: {} correspondences (points + node centers), {} inliers\n\
         timing: coarse {coarse_ms:.1} ms, point features + matching {points_ms:.1} ms, solve + ICP {solve_ms:.1} ms",
        registration.correspondences.len(),
        registration.inlier_count()
    );
    json["correspondences"] = registration.correspondences.len().into();
    json["inliers"] = registration.inlier_count().into();
    json["accepted"] = registration.accepted().into();
    json["timing_ms"] =
        serde_json::json!({"coarse": coarse_ms, "points": points_ms, "solve": solve_ms});
    let link = &registration.link;
    let _ = writeln!(
        text,
        "link: coarse message {} B (ESP-NOW v1) + dense message {} B ({} points of the matched \
         reference nodes) = {} B; the whole reference cloud at 5 cm as f32 xyz is {} B",
        link.coarse,
        link.dense,
        link.dense_points,
        link.total(),
        link.whole_cloud.map_or_else(|| "not measured".to_string(), |b| b.to_string())
    );
    json["link_bytes"] = serde_json::json!({
        "coarse": link.coarse, "dense": link.dense, "total": link.total(),
        "dense_points": link.dense_points, "whole_cloud": link.whole_cloud,
    });
    match &registration.pose {
        Some(pose) => {
            let t = to_f64(pose);
            let _ = writeln!(text, "T_ref_src (dense):");
            matrix(&mut text, &mut json, &t);
            if let Some(truth) = truth {
                against_truth(&mut text, &mut json, src, &t, truth);
            }
        }
        None => {
            let _ = writeln!(text, "dense stage: no pose");
            json["error"] = "the robust solve found no pose".into();
        }
    }
    let verdict = if registration.accepted() {
        "accepted".to_string()
    } else {
        format!("not accepted (needs ≥ {} dense inliers)", crate::dense::DENSE_ACCEPT_MIN_INLIERS)
    };
    let _ = writeln!(text, "registration {verdict}");
    Report { text, json }
}
