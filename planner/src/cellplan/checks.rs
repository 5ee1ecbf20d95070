//! The exact check of two robots' candidate orders under the coordinator's core, and what the
//! planning jobs share of it.
//!
//! GC-PSO runs of different seeds on one split often end in the same tours, so the jobs keep
//! every candidate's simulations (reactive and gated) and diagram, keyed by the two orders, in
//! [`Checks`]. A check is a pure function of the cell, the cost model and the orders, so a kept
//! result is the one a new check would compute: the plan does not depend on which job judged
//! a candidate first. Two jobs that reach a candidate at the same time both compute it.

use std::collections::HashMap;
use std::sync::{Condvar, Mutex};

use weldcell_model::Cell;
use weldcell_safety::Gate;

use super::output::plan_file;
use super::sequencing::DEADLOCK;
use super::{CellPlan, GATED_TRIES, walk};
use crate::conflicts::{Conflicts, Walk};
use crate::coordination::STEP;
use crate::costs::CostModel;
use crate::simulate::Prediction;
use crate::speed_bounds::SpeedBounds;

/// Both robots' orders.
type Orders = [Vec<usize>; 2];

/// The most bytes of coordination diagrams that the planning jobs build at once: a second
/// diagram waits for the first where both would not fit (12 bytes a state: some 65 MB at 120
/// joints, some 250 MB at 240). One diagram is always let through, however large.
pub(super) const DIAGRAM_BYTES: usize = 192 << 20;

/// The checks made by the planning jobs of one cost model (see the module doc).
#[derive(Default)]
pub(super) struct Checks {
    /// The timelines' speed bounds.
    pub bounds: SpeedBounds,
    /// The bytes of the diagrams being built, under [`DIAGRAM_BYTES`].
    diagrams: Budget,
    /// The simulation without gates, per candidate.
    reactive: Mutex<HashMap<Orders, Prediction>>,
    /// The diagram's gates, its blocked share and schedule time, and the simulation with the
    /// gates, per candidate.
    gated: Mutex<HashMap<Orders, Gated>>,
}

/// Bytes in use out of a limit, waited for.
#[derive(Default)]
struct Budget {
    used: Mutex<usize>,
    freed: Condvar,
}

impl Budget {
    /// Takes `bytes` of `limit`, waiting while others hold some and all would not fit; gives
    /// them back when the guard drops.
    fn take(&self, bytes: usize, limit: usize) -> impl Drop + '_ {
        let mut used = self.used.lock().unwrap_or_else(|p| p.into_inner());
        while *used > 0 && *used + bytes > limit {
            used = self.freed.wait(used).unwrap_or_else(|p| p.into_inner());
        }
        *used += bytes;
        Taken { budget: self, bytes }
    }
}

/// [`Budget::take`]'s guard.
struct Taken<'a> {
    budget: &'a Budget,
    bytes: usize,
}

impl Drop for Taken<'_> {
    fn drop(&mut self) {
        let mut used = self.budget.used.lock().unwrap_or_else(|p| p.into_inner());
        *used -= self.bytes;
        self.budget.freed.notify_all();
    }
}

/// A candidate's coordination diagram and its simulation with the gates.
#[derive(Clone)]
struct Gated {
    gates: Vec<Gate>,
    coordination: Option<(f64, f64)>,
    prediction: Prediction,
}

impl Checks {
    /// The value kept under `key` in `memo`, or `compute`'s, kept.
    fn kept<V: Clone>(
        memo: &Mutex<HashMap<Orders, V>>,
        key: &Orders,
        compute: impl FnOnce() -> V,
    ) -> V {
        let lock = || memo.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        if let Some(v) = lock().get(key) {
            return v.clone();
        }
        let v = compute();
        lock().entry(key.clone()).or_insert_with(|| v.clone());
        v
    }
}

/// Checks two robots' candidate orders (every move known) under the coordinator's core: ranked
/// by its reactive rules alone (no gates: cheap), then the best given the coordination
/// diagram's gates and simulated exactly, the next one only if that one is unsafe
/// ([`GATED_TRIES`] at most). The first safe plan, the last unsafe one, and the candidates
/// simulated (a simulation kept in `checks` counts as run).
pub(super) fn check_two(
    cell: &Cell,
    costs: &CostModel,
    conf: &Conflicts,
    cands: &[Orders],
    checks: &Checks,
) -> (Option<CellPlan>, Option<CellPlan>, usize) {
    let bounds = &checks.bounds;
    let mut last: Option<CellPlan> = None;
    // The candidates' simulations are independent: on the cores (the last planning job's
    // check would otherwise run on one), in the candidates' order.
    let mut ranked: Vec<(f64, CellPlan, Option<Prediction>)> =
        weldcell_model::parallel::map_in_order(
            cands,
            usize::MAX,
            "a candidate's check",
            |orders| {
                let (cp, estimate) = unsimulated_two(cell, costs, conf, orders);
                let pred = Checks::kept(&checks.reactive, orders, || {
                    crate::simulate::simulate_with(cell, costs, &cp, bounds)
                });
                let ok = !pred.deadlock && pred.violations == 0 && pred.cell_time.is_finite();
                let key = if ok {
                    pred.cell_time
                } else {
                    DEADLOCK + estimate.map_or(DEADLOCK, |w| w.cell_time().min(DEADLOCK))
                };
                (key, cp, ok.then_some(pred))
            },
        );
    let mut simulated = cands.len();
    ranked.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (_, mut cp, reactive) in ranked.into_iter().take(GATED_TRIES) {
        let ungated = cp.clone();
        let orders: Orders = [cp.tours[0].order.clone(), cp.tours[1].order.clone()];
        let g = Checks::kept(&checks.gated, &orders, || {
            let mut gated = cp.clone();
            let file = plan_file(cell, costs, &gated);
            // A state is an f32 clearance and an f64 time to go; the tours' times give the
            // samples, near enough to budget the memory.
            let samples = |r: usize| (cp.tours[r].time / STEP).ceil() as usize + 1;
            let permit = checks.diagrams.take(samples(0) * samples(1) * 12, DIAGRAM_BYTES);
            let coordination = crate::coordination::coordinate_with(cell, &file, bounds);
            drop(permit);
            if let Some(c) = coordination {
                gated.gates = c.gates;
                gated.coordination = Some((c.blocked_share, c.cell_time));
            }
            let prediction = crate::simulate::simulate_with(cell, costs, &gated, bounds);
            Gated { gates: gated.gates, coordination: gated.coordination, prediction }
        });
        cp.gates = g.gates;
        cp.coordination = g.coordination;
        let mut pred = g.prediction;
        simulated += 1;
        let mut ok = !pred.deadlock && pred.violations == 0 && pred.cell_time.is_finite();
        // Gates are an optimisation: where the reactive rules alone are safe and
        // faster, the plan carries none.
        if let Some(r) = reactive
            && (!ok || r.cell_time < pred.cell_time)
        {
            cp = ungated;
            pred = r;
            ok = true;
        }
        cp.cell_time = pred.cell_time;
        cp.balanced = (pred.finish[0] - pred.finish[1]).abs() < cell.process.balance_tolerance;
        cp.waits_modelled = true;
        cp.prediction = Some(pred);
        if ok {
            return (Some(cp), last, simulated);
        }
        last = Some(cp);
    }
    (None, last, simulated)
}

/// A candidate's plan before any simulation: the tours, the cell time without waits, and the
/// walk's estimate.
pub(super) fn unsimulated_two(
    cell: &Cell,
    costs: &CostModel,
    conf: &Conflicts,
    orders: &Orders,
) -> (CellPlan, Option<Walk>) {
    let mut cp = super::many::unsimulated(cell, costs, orders);
    let w = walk(conf, [&orders[0], &orders[1]]);
    cp.estimate = w.map(|w| (w.cell_time(), w.waits));
    (cp, w)
}
