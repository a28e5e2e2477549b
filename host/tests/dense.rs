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
