//! The weldcell planner.
//!
//! - After the paper's §3–§4 (Planner I): the 5 mm voxel model of the workpiece ([`grid`]),
//!   ant-colony local obstacle avoidance with shortcutting and an A* reference ([`search`]),
//!   gun and arm moves checked against the workpiece with via points ([`moves`]), and the cost
//!   model of every move a robot can make ([`costs`]); [`report`] prints them.
//! - After the paper's §5 (Planner II): [`tsp`], the tour optimisers — discrete GC-PSO, its
//!   baselines (swap-sequence PSO, GA, GA–PSO hybrid, restarted local search), 2-opt + Or-opt
//!   local search, a TSPLIB reader, the two-salesmen min-max problem, an `m`-salesmen min-max
//!   solver (hybrid genetic search) and the `weldcell bench planner` benchmark. The solvers are
//!   generic over a cost matrix ([`tsp::Cost`]), so the cell planner can run them on the cost
//!   model. [`cellplan`] splits, sequences and balances the two robots on the cost model with
//!   the waits of a conflict table ([`conflicts`]) in the fitness, gates the plan by its
//!   coordination diagram ([`coordination`]), checks candidates under the coordinator's own
//!   core ([`simulate`]) and writes the plan file; [`export`] turns it into RAPID modules and
//!   joint trajectories.
//! - [`bench_core`]: the safety core's time per decision on a plan's poses; [`synthetic`]:
//!   cells of the default workpiece family with any number of joints, for scaling benchmarks.

pub mod bench_core;
pub mod cellplan;
pub mod conflicts;
pub mod coordination;
pub mod costs;
pub mod export;
pub mod grid;
pub mod moves;
pub mod replan;
pub mod report;
pub mod search;
pub mod simulate;
pub mod speed_bounds;
pub mod synthetic;
pub mod tsp;
pub mod zones;
