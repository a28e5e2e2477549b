//! Dense registration (coarse node matches → FPFH point matching with Sinkhorn → robust solve →
//! ICP) on seeded synthetic pairs the trainer never saw.

use sgreg_host::dense::register_dense;
use sgreg_host::learned::LearnedModel;
use sgreg_host::metrics::{rmse, rte_m, to_f64};
use sgreg_host::pipeline::{Workspace, register_learned};
use sgreg_host::synth::{SynthConfig, generate};

#[test]
fn dense_refinement_registers_and_tightens_the_coarse_pose() {
    let learned = LearnedModel::shipped().unwrap();
    let pairs = generate(&SynthConfig { seed: 4243, pairs: 6, ..Default::default() });
    let mut workspace = Box::new(Workspace::new());
    let (mut successes, mut false_accepts, mut tighter) = (0, 0, 0);
    for p in &pairs {
        let dense = register_dense(&p.src, &p.reference, &mut workspace, &learned).unwrap();
        assert!(dense.correspondences.len() > dense.coarse.matches.len(), "point matches found");
        let Some(pose) = &dense.pose else { continue };
        let estimate = to_f64(pose);
        let success = rmse(&p.src.points, &estimate, &p.t_ref_src) < 0.2;
        successes += usize::from(success);
        false_accepts += usize::from(dense.accepted() && !success);
        let coarse = register_learned(&p.src, &p.reference, &mut workspace, &learned).unwrap();
        if let Ok(c) = &coarse.pose {
            let (fine, rough) =
                (rte_m(&estimate, &p.t_ref_src), rte_m(&to_f64(&c.transform), &p.t_ref_src));
            tighter += usize::from(success && fine <= rough);
        }
    }
    assert!(successes >= 5, "{successes} of 6 synthetic pairs registered");
    assert_eq!(false_accepts, 0, "accepted registrations that are wrong");
    assert!(tighter >= 4, "dense beat coarse RTE on only {tighter} pairs");
}

#[test]
fn only_the_matched_reference_nodes_points_cross_the_link() {
    let learned = LearnedModel::shipped().unwrap();
    let pairs = generate(&SynthConfig { seed: 4243, pairs: 2, ..Default::default() });
    let mut workspace = Box::new(Workspace::new());
    for p in &pairs {
        let dense = register_dense(&p.src, &p.reference, &mut workspace, &learned).unwrap();
        let link = dense.link;
        assert!(link.coarse > 0 && link.dense > 0, "{link:?}");
        // 6 B per point plus chunk and segment headers: far below 12 B per raw point.
        assert!(link.dense < link.dense_points * 7 + 64, "{link:?}");
        // The points sent are those of the matched reference nodes, at most the whole cloud.
        let matched: std::collections::BTreeSet<u16> =
            dense.coarse.matches.iter().map(|m| m.ref_id).collect();
        let matched_points: usize =
            matched.iter().map(|&id| p.reference.points_of(id).count()).sum();
        assert!(link.dense_points <= matched_points, "{link:?} vs {matched_points}");
        assert_eq!(link.whole_cloud, None, "a report figure, not measured by the registration");
        let whole = sgreg_host::dense::link::whole_cloud_bytes(&p.reference);
        assert!(link.dense_points * 12 <= whole, "{link:?} vs {whole}");
    }
}

#[test]
fn viz_writes_a_png_a_ply_and_an_rrd_and_refuses_other_formats() {
    use sgreg_host::viz::{VizInput, write};
    let learned = LearnedModel::shipped().unwrap();
    let p = &generate(&SynthConfig { seed: 4243, pairs: 1, ..Default::default() })[0];
    let mut workspace = Box::new(Workspace::new());
    let coarse = register_learned(&p.src, &p.reference, &mut workspace, &learned).unwrap();
    let input = VizInput {
        src: &p.src,
        reference: &p.reference,
        matches: &coarse.matches,
        estimate: coarse.pose.as_ref().ok().map(|g| to_f64(&g.transform)),
        truth: Some(&p.t_ref_src),
    };
    let dir = std::env::temp_dir().join(format!("sgreg-viz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let png = dir.join("pair.png");
    write(&png, &input).unwrap();
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    let ply = dir.join("pair.ply");
    write(&ply, &input).unwrap();
    let bytes = std::fs::read(&ply).unwrap();
    let end = bytes.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    let header = std::str::from_utf8(&bytes[..end]).unwrap();
    let vertices: usize = header
        .lines()
        .find_map(|l| l.strip_prefix("element vertex "))
        .and_then(|n| n.parse().ok())
        .unwrap();
    assert!(vertices > 100);
    assert_eq!(bytes.len() - end, vertices * 15, "x, y, z f32 and r, g, b u8 per vertex");
    let err = write(&dir.join("pair.svg"), &input).unwrap_err();
    assert!(format!("{err:#}").contains(".png, .ply or .rrd"), "{err:#}");
    // A rerun recording with the `rerun` feature; without it, an error that says how to get it.
    let rrd = dir.join("pair.rrd");
    if cfg!(feature = "rerun") {
        write(&rrd, &input).unwrap();
        let bytes = std::fs::read(&rrd).unwrap();
        assert!(bytes.len() > 10_000 && bytes.starts_with(b"RR"), "{} B", bytes.len());
    } else {
        let err = write(&rrd, &input).unwrap_err();
        assert!(format!("{err:#}").contains("--features rerun"), "{err:#}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
