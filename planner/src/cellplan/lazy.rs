//! Planning on a lazy cost model: the split's local search runs on the known moves and the
//! lower bounds of the others; the moves its tours use and that are not known are planned,
//! and the split runs again, until its tours use known moves only. Then the sequencing runs
//! on the known moves; where it finds no safe plan but asked for moves that are not known,
//! those are planned and it runs again.

use weldcell_model::Cell;

use super::{CellPlan, PlanError, PlanParams, plan_split, split};
use crate::conflicts::Conflicts;
use crate::costs::{CostEngine, CostModel};

/// Rounds of the split at most: each plans the moves the last one's tours missed.
pub const SPLIT_ROUNDS: usize = 8;

/// Sequencings at most: each next one after the moves the last one asked for are planned.
pub const LAZY_ROUNDS: usize = 3;

/// Plans `cell` on `model`, which `engine` built and extends (see the module doc). Every move
/// of the plan is a planned, checked move: no tour with a move that is not known reaches the
/// simulation or the plan file. On an exhaustive model this is [`super::plan`].
pub fn plan_lazily(
    cell: &Cell,
    engine: &mut CostEngine<'_>,
    model: &mut CostModel,
    p: &PlanParams,
) -> Result<CellPlan, PlanError> {
    let n = cell.robots.len();
    if n == 0 || n > super::MAX_PLANNED_ROBOTS || model.robots.len() != n {
        return Err(PlanError::Robots(n));
    }
    let mut extend =
        |model: &mut CostModel, missing: &[(usize, crate::costs::Node, crate::costs::Node)]| {
            engine.extend(model, missing).map(|_| ()).map_err(|e| PlanError::Costs(e.to_string()))
        };
    let mut split_round = 0;
    let mut plan_round = 0;
    loop {
        let conf = (n == 2).then(|| Conflicts::new(cell, model, [0, 1]));
        let variants = match &conf {
            Some(conf) => split(cell, model, conf)?,
            None => super::many::allocate(cell, model)?,
        };
        let missing = model.take_missing();
        split_round += 1;
        if !missing.is_empty() && split_round < SPLIT_ROUNDS {
            extend(model, &missing)?;
            continue;
        }
        plan_round += 1;
        let result = match &conf {
            Some(conf) => plan_split(cell, model, conf, &variants, p),
            None => super::many::plan_variants(cell, model, &variants, p),
        };
        let missing = model.take_missing();
        match result {
            Ok(cp) if n != 2 => return super::many::rebalance(cell, model, cp, &mut extend),
            Ok(cp) => return Ok(cp),
            Err(e) if missing.is_empty() || plan_round >= LAZY_ROUNDS => return Err(e),
            Err(_) => extend(model, &missing)?,
        }
    }
}
