//! The default cell and its exhaustive cost model, shared by the planner's test files.
#![allow(dead_code)]

use std::sync::OnceLock;

use weldcell_model::Cell;
use weldcell_planner::costs::{CostMode, CostModel, CostParams, compute, grid_params};
use weldcell_planner::grid::VoxelGrid;
use weldcell_planner::moves::Avoidance;

pub fn cell() -> &'static Cell {
    static C: OnceLock<Cell> = OnceLock::new();
    C.get_or_init(|| Cell::load_default().unwrap())
}

/// Every move (the exhaustive model): the checks over it cover all of them.
pub fn params() -> CostParams {
    CostParams { avoidance: Avoidance::AStar, mode: CostMode::Exhaustive, ..CostParams::default() }
}

pub fn grid() -> &'static VoxelGrid {
    static G: OnceLock<VoxelGrid> = OnceLock::new();
    G.get_or_init(|| {
        VoxelGrid::build(&cell().workpiece.mesh, &grid_params(cell(), &params())).unwrap()
    })
}

pub fn costs() -> &'static CostModel {
    static M: OnceLock<CostModel> = OnceLock::new();
    M.get_or_init(|| compute(cell(), grid(), &params()))
}
