//! The outlier-robust back-end of the host (DESIGN §5): compatibility graphs, exact maximum
//! clique, and the hybrid GNC / clique-pyramid solve. The closed-form solvers and GNC-TLS are
//! the core's.

pub mod bitgraph;
pub mod clique;
pub mod compat;
pub mod grid;
pub mod hybrid;
pub mod normal;
mod packed;
mod sliced;
pub mod synthetic;
pub mod thinning;
mod transpose;
pub mod verify;

pub use bitgraph::BitGraph;
pub use clique::{Clique, core_numbers, is_clique, max_clique};
pub use compat::{compatibility_graph, compatibility_graphs};
pub use hybrid::{HybridConfig, HybridResult, SolvePath, Timing, solve, solve_verified};
