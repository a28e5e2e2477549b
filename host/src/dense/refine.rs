//! Refinement of the dense registration's candidate poses: ICP coarse to fine (the published
//! 20 cm voxels within 0.5 m, then 5 cm voxels within 15 cm), sharing the fine level between
//! candidates whose coarse level lands on the same pose, and cutting a coarse level short when
//! it reaches an earlier candidate's coarse result.

use sgreg_core::pose::{Model, Transform};

use super::FINE_ICP_MAX_DISTANCE_M;
use crate::metrics::{Transform64, rre_deg, rte_m, to_f64};
use crate::robust::verify::{Cloud, ICP_MAX_DISTANCE_M, icp, icp_until};

/// ICP iterations per level at most (each level also stops on convergence; the median
/// candidate converges in under 10, and 15 gives the same RR, IR and PIR as 30).
pub const ICP_ITERATIONS: usize = 15;
/// Two coarse ICP results closer than this (metres) and [`SAME_POSE_DEG`] share one fine ICP:
/// the fine level starts well inside its 15 cm reach either way. On the 59 ScanNet pairs the
/// median pair refines 4 candidates to 1 distinct pose.
pub const SAME_POSE_M: f64 = 0.01;
/// See [`SAME_POSE_M`], degrees.
pub const SAME_POSE_DEG: f64 = 0.1;

/// The two ICP levels' clouds, `[source, reference]` each.
pub struct Refiner<'a> {
    /// 20 cm voxels.
    pub coarse: &'a [Cloud; 2],
    /// 5 cm voxels.
    pub fine: &'a [Cloud; 2],
}

fn same_pose(a: &Transform64, b: &Transform64) -> bool {
    rte_m(a, b) < SAME_POSE_M && rre_deg(a, b) < SAME_POSE_DEG
}

impl Refiner<'_> {
    /// The poses to compete on verification: each of `starts` (`T_ref_src`) followed by its
    /// refinement, in order, a pose equal to an earlier one left out (it would score the same
    /// and lose the tie).
    pub fn candidates(&self, starts: &[Transform]) -> Vec<Transform> {
        let [src, reference] = self.coarse;
        let [fine_src, fine_ref] = self.fine;
        // (coarse ICP result, its fine ICP result) of each distinct coarse result.
        let mut refined: Vec<(Transform64, Transform)> = Vec::new();
        let mut out: Vec<Transform> = Vec::new();
        for start in starts {
            // Reaching an earlier candidate's coarse result ends the coarse level: the rest of
            // the way is that candidate's.
            let joins = |t: &Transform64| refined.iter().any(|(c, _)| same_pose(c, t));
            let (reach, iterations) = (ICP_MAX_DISTANCE_M, ICP_ITERATIONS);
            let coarse =
                icp_until([src, reference], start, Model::FourDof, reach, iterations, joins);
            let coarse64 = to_f64(&coarse);
            let fine = match refined.iter().find(|(c, _)| same_pose(c, &coarse64)) {
                Some(&(_, fine)) => fine,
                None => {
                    let reach = FINE_ICP_MAX_DISTANCE_M;
                    let fine =
                        icp(fine_src, fine_ref, &coarse, Model::FourDof, reach, ICP_ITERATIONS);
                    refined.push((coarse64, fine));
                    fine
                }
            };
            for t in [*start, fine] {
                if !out.contains(&t) {
                    out.push(t);
                }
            }
        }
        out
    }
}
