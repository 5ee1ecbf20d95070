//! A plan handed over while the cell runs (a replan): which plan the agent follows, and
//! whether a plan it is offered may replace it.
//!
//! Every lease names the version of the plan in force. A lease for a newer version than the
//! agent's holds the robot (whatever it says) until the agent has that plan: fetched from
//! the coordinator (iceoryx2's plan service, or the Zenoh plan queryable), decoded for this
//! cell, exactly the version the leases name, checked as every plan is checked
//! (`check_executable`, `check_plan`), with a part for this robot that starts where the robot
//! stands. A lease for an older version is refused and counted; so is an offered plan of any
//! other version, or one that fails a check — the robot stays held.

use std::time::{Duration, Instant};

use weldcell_model::Cell;
use weldcell_model::kinematics::Joints;
use weldcell_proto::plan::{Plan, RobotPlan};

/// How often an agent waiting for a plan asks for it.
const RETRY: Duration = Duration::from_millis(50);

/// Largest difference (rad, any joint) between where the robot stands and a new part's start.
pub(crate) const START_TOLERANCE: f64 = 1e-6;

/// The agent's plan version and the hand-over in progress.
#[derive(Debug)]
pub(crate) struct Handover {
    /// The version the agent follows.
    pub(crate) version: u32,
    /// The newest version a lease named, when it is newer than `version`.
    pub(crate) wanted: Option<u32>,
    /// A newer plan received, decoded for this cell, kept until the leases name it and the
    /// robot stands.
    candidate: Option<Plan>,
    last_try: Option<Instant>,
    /// Leases for an older plan than the agent's, refused.
    pub(crate) stale_leases: u64,
    /// Plans offered and refused (older than the one followed, not for this cell, a failed
    /// check).
    pub(crate) refused: u64,
    /// Plans taken over while running.
    pub(crate) taken: u32,
    /// The last refusal logged, so that each is logged once.
    logged: Option<String>,
}

impl Handover {
    pub(crate) fn new(version: u32) -> Handover {
        Handover {
            version,
            wanted: None,
            candidate: None,
            last_try: None,
            stale_leases: 0,
            refused: 0,
            taken: 0,
            logged: None,
        }
    }

    /// What a lease for plan `v` means to the agent: `None` refuse it (an older plan),
    /// `Some(true)` obey it, `Some(false)` hold instead (a newer plan, not taken yet).
    pub(crate) fn lease(&mut self, v: u32) -> Option<bool> {
        if v < self.version {
            self.stale_leases += 1;
            return None;
        }
        if v > self.version {
            self.wanted = Some(self.wanted.map_or(v, |w| w.max(v)));
            return Some(false);
        }
        Some(true)
    }

    /// Whether to ask for the wanted plan now (a transport the agent pulls plans from).
    pub(crate) fn due(&mut self, now: Instant) -> bool {
        if self.wanted.is_none()
            || self.candidate.is_some()
            || self.last_try.is_some_and(|t| now - t < RETRY)
        {
            return false;
        }
        self.last_try = Some(now);
        true
    }

    fn refuse(&mut self, robot: &str, why: String) {
        self.refused += 1;
        if self.logged.as_ref() != Some(&why) {
            tracing::warn!("[agent {robot}] plan refused: {why}");
            self.logged = Some(why);
        }
    }

    /// A plan's bytes as they arrived: one newer than the plan followed is kept for
    /// [`Handover::take`]; the plan followed itself (published again, or the coordinator
    /// not done replanning) is no news; an older one, or one not for this cell, is refused.
    pub(crate) fn received(&mut self, cell: &Cell, robot: &str, bytes: &[u8]) {
        match Plan::decode(bytes, &cell.hash) {
            Err(e) => self.refuse(robot, e.to_string()),
            Ok(p) if p.version < self.version => self.refuse(
                robot,
                format!("plan version {}, older than version {} followed", p.version, self.version),
            ),
            Ok(p) if p.version == self.version => {}
            Ok(p) => self.candidate = Some(p),
        }
    }

    /// Takes the plan the leases name, if it has arrived, for robot `robot` standing at `q`:
    /// checked ([`check_offer`]); refused (counted, logged) if a check fails. A plan newer
    /// than the leases name is kept for later.
    pub(crate) fn take(
        &mut self,
        cell: &Cell,
        robot: &str,
        q: &Joints,
    ) -> Option<(Plan, RobotPlan)> {
        let want = self.wanted?;
        let plan = self.candidate.take()?;
        if plan.version > want {
            self.candidate = Some(plan);
            return None;
        }
        if plan.version < want {
            let why = format!("plan version {}, the leases name version {want}", plan.version);
            self.refuse(robot, why);
            return None;
        }
        match check_offer(cell, robot, q, plan) {
            Ok((plan, part)) => {
                self.version = want;
                self.wanted = None;
                self.taken += 1;
                tracing::info!(
                    "[agent {robot}] plan version {want} taken over: {} welds from where the robot stands",
                    part.tasks.len()
                );
                Some((plan, part))
            }
            Err(why) => {
                self.refuse(robot, why);
                None
            }
        }
    }
}

/// The checks of a plan of the version the leases name, decoded for this cell (see the
/// module doc).
pub(crate) fn check_offer(
    cell: &Cell,
    robot: &str,
    q: &Joints,
    plan: Plan,
) -> Result<(Plan, RobotPlan), String> {
    let want = plan.version;
    plan.check_executable().map_err(|e| e.to_string())?;
    weldcell_safety::check_plan(cell, &plan).map_err(|e| e.to_string())?;
    let part = plan
        .robots
        .iter()
        .find(|p| p.robot == robot)
        .cloned()
        .ok_or_else(|| format!("plan version {want} has no part for robot '{robot}'"))?;
    if let Some(i) = (0..6).find(|&i| (part.start[i] - q[i]).abs() > START_TOLERANCE) {
        return Err(format!(
            "plan version {want} starts robot '{robot}' with joint {} at {:.6} rad, but it stands at {:.6} rad",
            i + 1,
            part.start[i],
            q[i]
        ));
    }
    Ok((plan, part))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn leases_of_older_plans_are_refused_and_newer_ones_hold() {
        let mut h = Handover::new(2);
        assert_eq!(h.lease(1), None);
        assert_eq!(h.stale_leases, 1);
        assert_eq!(h.lease(2), Some(true));
        assert_eq!(h.wanted, None);
        assert_eq!(h.lease(3), Some(false));
        assert_eq!(h.wanted, Some(3));
        let t = Instant::now();
        assert!(h.due(t));
        assert!(!h.due(t), "asked again before the retry period");
        assert!(h.due(t + RETRY));
    }
}
