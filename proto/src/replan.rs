//! The replan request: what the coordinator knows of the cell when a robot is out, handed to
//! the planner (`weldcell replan`), which answers with a plan of the next version.
//!
//! JSON, strict like the plan file: unknown fields, non-finite numbers and trailing bytes are
//! errors.
//!
//! ```json
//! { "cell_hash": "…64 hex…", "plan_version": 1, "reason": "r1 lost at 21.4 s",
//!   "robots": [ { "robot": "r1", "status": "lost", "q": [...], "progress": 20.9, "speed": 0.4 },
//!               { "robot": "r2", "status": "working", "q": [...], "progress": 21.3, "speed": 0.0 } ] }
//! ```

use serde::{Deserialize, Serialize};

use crate::plan::PlanError;

/// A robot's standing in the cell when the replan was asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Standing {
    /// Working: it takes welds in the new plan, from where it stands.
    Working,
    /// Its agent died or fell silent: frozen where it was last seen.
    Lost,
    /// An operator took it out of the cell: frozen where it stands.
    Retired,
}

impl Standing {
    /// The word in files and messages.
    pub fn name(self) -> &'static str {
        match self {
            Standing::Working => "working",
            Standing::Lost => "lost",
            Standing::Retired => "retired",
        }
    }
}

/// One robot of the cell at the replan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotNow {
    /// Robot id in the cell.
    pub robot: String,
    /// Working, lost or retired.
    pub status: Standing,
    /// Its configuration at its last accepted pose (rad): where a working robot stands, or
    /// where a lost one was last seen.
    pub q: [f64; 6],
    /// Planned work done on its part of the plan in force (s) at that pose: which of its
    /// welds are done, and where on its path it stands.
    pub progress: f64,
    /// The fastest its capsules were moving at that pose (m/s).
    pub speed: f64,
}

/// What the planner needs to replan the rest of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReplanRequest {
    /// Content hash of the cell.
    pub cell_hash: String,
    /// Version of the plan in force (the new plan's is one more).
    pub plan_version: u32,
    /// Why (for the logs and the summary), e.g. `r1 lost at 21.4 s`.
    pub reason: String,
    /// Every robot of the plan in force.
    pub robots: Vec<RobotNow>,
}

impl ReplanRequest {
    /// The request's JSON.
    pub fn encode(&self) -> Vec<u8> {
        serde_json::to_vec_pretty(self).expect("a replan request serialises")
    }

    /// Decodes and checks a request for the cell with hash `cell_hash`.
    pub fn decode(bytes: &[u8], cell_hash: &str) -> Result<ReplanRequest, PlanError> {
        let mut de = serde_json::Deserializer::from_slice(bytes);
        let r = ReplanRequest::deserialize(&mut de)
            .map_err(|e| PlanError::Syntax(format!("replan request: {e}")))?;
        de.end().map_err(|e| PlanError::Syntax(format!("replan request: trailing bytes: {e}")))?;
        if r.cell_hash != cell_hash {
            return Err(PlanError::WrongCell {
                name: "of the replan request".to_string(),
                found: r.cell_hash,
                expected: cell_hash.to_string(),
            });
        }
        for (i, x) in r.robots.iter().enumerate() {
            let finite = x.q.iter().all(|v| v.is_finite())
                && x.progress.is_finite()
                && x.progress >= 0.0
                && x.speed.is_finite()
                && x.speed >= 0.0;
            if !finite {
                return Err(PlanError::Invalid(format!(
                    "replan request: robots[{i}] ('{}'): a non-finite or negative number",
                    x.robot
                )));
            }
            if r.robots[..i].iter().any(|o| o.robot == x.robot) {
                return Err(PlanError::Invalid(format!(
                    "replan request: robot '{}' appears twice",
                    x.robot
                )));
            }
        }
        Ok(r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> ReplanRequest {
        ReplanRequest {
            cell_hash: "h".into(),
            plan_version: 1,
            reason: "r1 lost at 2.0 s".into(),
            robots: vec![
                RobotNow {
                    robot: "r1".into(),
                    status: Standing::Lost,
                    q: [0.0; 6],
                    progress: 1.5,
                    speed: 0.2,
                },
                RobotNow {
                    robot: "r2".into(),
                    status: Standing::Working,
                    q: [0.1; 6],
                    progress: 1.9,
                    speed: 0.0,
                },
            ],
        }
    }

    #[test]
    fn round_trip_and_strict() {
        let r = sample();
        assert_eq!(ReplanRequest::decode(&r.encode(), "h").unwrap(), r);
        assert!(matches!(
            ReplanRequest::decode(&r.encode(), "other"),
            Err(PlanError::WrongCell { .. })
        ));
        let mut bad = sample();
        bad.robots[1].progress = f64::NAN;
        // NaN serialises as null, which is no number.
        assert!(ReplanRequest::decode(&bad.encode(), "h").is_err());
        let mut twice = sample();
        twice.robots[1].robot = "r1".into();
        let e = ReplanRequest::decode(&twice.encode(), "h").unwrap_err().to_string();
        assert!(e.contains("'r1' appears twice"), "{e}");
        let text = String::from_utf8(r.encode()).unwrap().replace("\"reason\"", "\"why\"");
        assert!(ReplanRequest::decode(text.as_bytes(), "h").is_err());
    }
}
