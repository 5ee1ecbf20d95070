//! The plan file: who welds what, in which order, along which paths.
//!
//! A plan is JSON, versioned by [`PLAN_FORMAT`] and tied to one cell by the cell's content
//! hash (`weldcell_model::Cell::hash`): a plan made for another cell, or for an edited one,
//! is refused. Decoding is strict: unknown fields, a wrong version, non-finite numbers and
//! trailing bytes are errors. (Whether a decoded plan is one the planner could have made for
//! the cell — its joints, limits and steps — is `weldcell_safety::check_plan`, which
//! every role runs before a robot moves.)
//!
//! ```json
//! { "format": 3, "cell_name": "default", "cell_hash": "…64 hex…", "time_model": "limits",
//!   "robots": [ { "robot": "r1", "start": [0,0,0,0,1.4,0],
//!                 "tasks": [ { "joint": "1", "reversal_before": false,
//!                              "path": [ { "tcp": [0.1,-0.3,0.73], "q": [...] } ],
//!                              "approach_q": [...], "weld_q": [...] } ],
//!                 "end": [ { "tcp": [...], "q": [...] } ],
//!                 "gates": [ { "at": 3.2, "other": "r2", "until": 4.1 } ] } ],
//!   "predicted_cell_time": 42.0 }
//! ```

use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

/// Version of the plan schema written and read by this build.
///
/// Format 2 added the gates ([`Gate`]), format 3 the time model ([`TimeModel`]): plans of
/// an older format are refused (plan again).
pub const PLAN_FORMAT: u32 = 3;

/// How the plan's moves are timed — by planner and agents alike.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TimeModel {
    /// The product's model: the TCP at most at the travel speed *and* every joint within its
    /// speed limit (2 m/s at the TCP can exceed the IRB 2400's 150 °/s on the first axes),
    /// every move from rest to rest at the cell's acceleration.
    #[default]
    Limits,
    /// The paper's: a move of TCP length L takes L / v — no joint-speed limits, no
    /// acceleration ramps. For reproducing the paper's figures and for export: robots do not
    /// run such a plan ([`Plan::check_executable`]), since it exceeds the joints' speeds.
    Paper,
}

/// A point of an air move: the TCP position (world, m) and the configuration there (rad).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Waypoint {
    /// TCP position in the world frame (m).
    pub tcp: [f64; 3],
    /// Joint angles at this point (rad).
    pub q: [f64; 6],
}

/// One weld: the air move to the joint's approach point, the approach, the weld.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Task {
    /// Weld-joint id.
    pub joint: String,
    /// A gun reversal (transition point) precedes this task's air move.
    pub reversal_before: bool,
    /// Air move from the previous approach point (or the start) to this joint's approach
    /// point; the last waypoint is the approach point.
    pub path: Vec<Waypoint>,
    /// Configuration at the approach point.
    pub approach_q: [f64; 6],
    /// Configuration with the torch on the joint.
    pub weld_q: [f64; 6],
}

/// A planned wait, from the coordination diagram of both robots' paths: the robot holds
/// before its planned work time reaches `at` until robot `other`'s reaches `until`. The
/// coordinator enforces it; agents need not know it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gate {
    /// Planned work time (s) of this robot it must not pass while the gate is closed.
    pub at: f64,
    /// Id of the robot it waits for.
    pub other: String,
    /// That robot's planned work time (s) that opens the gate.
    pub until: f64,
}

/// One robot's part of the plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotPlan {
    /// Robot id in the cell.
    pub robot: String,
    /// Start configuration (rad).
    pub start: [f64; 6],
    /// Welds in order.
    pub tasks: Vec<Task>,
    /// Air move from the last approach point back to the end configuration.
    pub end: Vec<Waypoint>,
    /// Planned waits, in order of `at`.
    pub gates: Vec<Gate>,
    /// How many configurations at the start of the robot's first move (its first task's air
    /// move, or its move home if it has no task) run along a joint's approach line: a
    /// replan's way back out of a joint the robot stood at (in its approach, or retracting).
    /// That piece is reported at the joint, as an approach is (the torch tip exempt from the
    /// workpiece distance); `check_plan` checks that it lies on one joint's approach line.
    /// 0 (absent in the file) for a plan made before the run.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub lead_in: u32,
}

impl RobotPlan {
    /// The lead-in of the part's first move, if it has one that fits it: [`RobotPlan::lead_in`]
    /// when it is 2 or more and at most the first move's configurations (its first task's air
    /// move, or its move home if it has no task).
    pub fn first_lead_in(&self) -> Option<usize> {
        let lead = self.lead_in as usize;
        let first = self.tasks.first().map_or(self.end.len(), |t| t.path.len());
        (lead >= 2 && first >= lead).then_some(lead)
    }
}

fn is_zero(v: &u32) -> bool {
    *v == 0
}

/// A whole plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plan {
    /// Must be [`PLAN_FORMAT`].
    pub format: u32,
    /// Name of the cell the plan was made for.
    pub cell_name: String,
    /// Content hash of that cell.
    pub cell_hash: String,
    /// Each robot's tasks.
    pub robots: Vec<RobotPlan>,
    /// The planner's predicted cell time max(T1, T2) including waits (s).
    pub predicted_cell_time: f64,
    /// How the moves are timed; the agents follow it.
    pub time_model: TimeModel,
    /// Where the cell's `cell.toml` was when the plan was made (absolute), so that a tool
    /// given only the plan finds its cell; absent for the embedded default cell.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cell_path: Option<String>,
    /// This plan's version within a run: 1 as planned before the run (absent in the file),
    /// one more for each replan. Leases and poses carry the version they are for; a role
    /// never moves a robot on a plan older than the one in force.
    #[serde(default = "first_version", skip_serializing_if = "is_first_version")]
    pub version: u32,
    /// Robots out of the cell when this plan was made (lost or retired), frozen where they
    /// were last seen: obstacles to everyone else. Their part of the plan is empty.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub frozen: Vec<FrozenRobot>,
    /// Joints of the cell this plan does not weld, and why (a replan's: welded before it,
    /// interrupted, or reached by no robot still working).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub left_out: Vec<LeftOut>,
}

fn first_version() -> u32 {
    1
}

fn is_first_version(v: &u32) -> bool {
    *v == 1
}

/// A robot out of the cell, frozen where it was last seen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrozenRobot {
    /// Robot id in the cell.
    pub robot: String,
    /// Its last known configuration (rad).
    pub q: [f64; 6],
    /// The fastest its capsules were moving at its last pose (m/s): the margin counts how far
    /// it could have gone from there before it stood.
    pub speed: f64,
    /// Why it is out: `lost` (its agent died or fell silent) or `retired` (an operator).
    pub why: String,
}

/// A joint a plan does not weld, and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LeftOut {
    /// Weld-joint id.
    pub joint: String,
    /// `welded` (done under an earlier plan version), `interrupted` (cut mid-dwell when its
    /// robot was lost: not redone), or `unreachable: …` (no robot still working reaches it,
    /// with each one's reason).
    pub reason: String,
}

/// What a plan file says about its cell, read without checking the plan against one.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanCell {
    /// The cell's name.
    pub name: String,
    /// Its hash.
    pub hash: String,
    /// Its `cell.toml`, if the plan records it.
    pub path: Option<String>,
}

impl PlanCell {
    /// The cell named by a plan file's bytes; `None` if they are not a plan's JSON object.
    pub fn peek(bytes: &[u8]) -> Option<PlanCell> {
        let v: serde_json::Value = serde_json::from_slice(bytes).ok()?;
        Some(PlanCell {
            name: v.get("cell_name")?.as_str()?.to_string(),
            hash: v.get("cell_hash")?.as_str()?.to_string(),
            path: v.get("cell_path").and_then(|p| p.as_str()).map(str::to_string),
        })
    }
}

/// Why a plan was refused.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// A plan that must not run: timed by the paper's plain L / v, which ignores the joints'
    /// speed limits (2 m/s at the TCP exceeds the IRB 2400's first axes), so no robot may
    /// follow it.
    #[error(
        "plan: timed by the paper's plain L / v (time_model \"paper\"), which ignores the joints' speed limits: it is for reproducing the paper and for export, not for running; plan with --time-model limits"
    )]
    NotExecutable,
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// Not valid plan JSON (syntax, unknown or missing field, trailing bytes).
    #[error("plan: {0}")]
    Syntax(String),
    /// A plan of another format version.
    #[error("plan: format {found}, this build reads format {PLAN_FORMAT}")]
    Version {
        /// The version in the file.
        found: u32,
    },
    /// A plan made for another cell (or an edited one).
    #[error("plan: made for cell '{name}' with hash {found}, but the cell's hash is {expected}")]
    WrongCell {
        /// Cell name in the plan.
        name: String,
        /// Hash in the plan.
        found: String,
        /// Hash of the loaded cell.
        expected: String,
    },
    /// A value is out of range.
    #[error("plan: {0}")]
    Invalid(String),
}

impl Plan {
    /// Decodes and checks a plan for the cell with hash `cell_hash`.
    pub fn decode(bytes: &[u8], cell_hash: &str) -> Result<Plan, PlanError> {
        let mut de = serde_json::Deserializer::from_slice(bytes);
        let plan = Plan::deserialize(&mut de).map_err(|e| PlanError::Syntax(e.to_string()))?;
        de.end().map_err(|e| PlanError::Syntax(format!("trailing bytes after the plan: {e}")))?;
        if plan.format != PLAN_FORMAT {
            return Err(PlanError::Version { found: plan.format });
        }
        if plan.cell_hash != cell_hash {
            return Err(PlanError::WrongCell {
                name: plan.cell_name.clone(),
                found: plan.cell_hash.clone(),
                expected: cell_hash.to_string(),
            });
        }
        plan.validate()?;
        Ok(plan)
    }

    /// Whether robots may follow this plan: not a [`TimeModel::Paper`] plan
    /// ([`PlanError::NotExecutable`]).
    pub fn check_executable(&self) -> Result<(), PlanError> {
        match self.time_model {
            TimeModel::Limits => Ok(()),
            TimeModel::Paper => Err(PlanError::NotExecutable),
        }
    }

    /// Checks that every number is finite and every robot appears once.
    pub fn validate(&self) -> Result<(), PlanError> {
        let bad = |what: String| Err(PlanError::Invalid(what));
        if !self.predicted_cell_time.is_finite() || self.predicted_cell_time < 0.0 {
            return bad(format!(
                "predicted_cell_time {} is not a finite time ≥ 0",
                self.predicted_cell_time
            ));
        }
        if self.version == 0 {
            return bad("version 0: plan versions start at 1".to_string());
        }
        for (i, f) in self.frozen.iter().enumerate() {
            if !f.q.iter().all(|x| x.is_finite()) || !f.speed.is_finite() || f.speed < 0.0 {
                return bad(format!("frozen[{i}] ('{}'): non-finite number", f.robot));
            }
            match self.robots.iter().find(|r| r.robot == f.robot) {
                Some(r) if r.tasks.is_empty() && r.end.is_empty() => {}
                Some(_) => {
                    return bad(format!("frozen robot '{}' has tasks in the plan", f.robot));
                }
                None => return bad(format!("frozen robot '{}' is not in the plan", f.robot)),
            }
        }
        for (i, r) in self.robots.iter().enumerate() {
            if self.robots[..i].iter().any(|o| o.robot == r.robot) {
                return bad(format!("robot '{}' appears twice", r.robot));
            }
            let fin = |v: &[f64], at: String| -> Result<(), PlanError> {
                if v.iter().all(|x| x.is_finite()) {
                    Ok(())
                } else {
                    Err(PlanError::Invalid(format!("{at}: non-finite number")))
                }
            };
            fin(&r.start, format!("robots[{i}].start"))?;
            for (k, t) in r.tasks.iter().enumerate() {
                let at = format!("robots[{i}].tasks[{k}]");
                fin(&t.approach_q, format!("{at}.approach_q"))?;
                fin(&t.weld_q, format!("{at}.weld_q"))?;
                for (w, p) in t.path.iter().enumerate() {
                    fin(&p.tcp, format!("{at}.path[{w}].tcp"))?;
                    fin(&p.q, format!("{at}.path[{w}].q"))?;
                }
            }
            for (w, p) in r.end.iter().enumerate() {
                fin(&p.tcp, format!("robots[{i}].end[{w}].tcp"))?;
                fin(&p.q, format!("robots[{i}].end[{w}].q"))?;
            }
            for (k, g) in r.gates.iter().enumerate() {
                let at = format!("robots[{i}].gates[{k}]");
                if !(g.at.is_finite() && g.at >= 0.0 && g.until.is_finite() && g.until >= 0.0) {
                    return bad(format!("{at}: times must be finite and ≥ 0"));
                }
                if g.other == r.robot || !self.robots.iter().any(|o| o.robot == g.other) {
                    return bad(format!(
                        "{at}: waits for '{}', not another robot of the plan",
                        g.other
                    ));
                }
                if k > 0 && r.gates[k - 1].at > g.at {
                    return bad(format!(
                        "{at}: gates out of order (at {} after {})",
                        g.at,
                        r.gates[k - 1].at
                    ));
                }
            }
        }
        Ok(())
    }

    /// Encodes the plan as pretty JSON.
    pub fn encode(&self) -> Vec<u8> {
        // Serialising these plain structs cannot fail.
        serde_json::to_vec_pretty(self).unwrap_or_default()
    }

    /// Writes the plan atomically: to a temporary file in the same directory, then renamed,
    /// so a reader never sees half a plan and a failed write leaves the old file intact.
    pub fn write_atomic(&self, path: &Path) -> Result<(), PlanError> {
        let io = |e| PlanError::Io { path: path.display().to_string(), source: e };
        let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let tmp = dir.join(format!(
            ".{}.tmp{}",
            path.file_name().map(|n| n.to_string_lossy()).unwrap_or_default(),
            std::process::id()
        ));
        let mut f = std::fs::File::create(&tmp).map_err(io)?;
        let r = f.write_all(&self.encode()).and_then(|_| f.sync_all());
        if let Err(e) = r {
            let _ = std::fs::remove_file(&tmp);
            return Err(io(e));
        }
        std::fs::rename(&tmp, path).map_err(io)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Plan {
        Plan {
            format: PLAN_FORMAT,
            cell_name: "c".into(),
            cell_hash: "abc".into(),
            robots: vec![RobotPlan {
                robot: "r1".into(),
                start: [0.0; 6],
                tasks: vec![Task {
                    joint: "1".into(),
                    reversal_before: false,
                    path: vec![Waypoint { tcp: [0.1, 0.2, 0.3], q: [0.0; 6] }],
                    approach_q: [0.0; 6],
                    weld_q: [0.1; 6],
                }],
                end: vec![],
                gates: vec![],
                lead_in: 0,
            }],
            predicted_cell_time: 3.5,
            time_model: TimeModel::Limits,
            cell_path: None,
            version: 1,
            frozen: Vec::new(),
            left_out: Vec::new(),
        }
    }

    #[test]
    fn round_trip() {
        let p = sample();
        assert_eq!(Plan::decode(&p.encode(), "abc").unwrap(), p);
    }

    #[test]
    fn a_paper_timed_plan_decodes_but_is_not_executable() {
        let mut p = sample();
        assert!(p.check_executable().is_ok());
        p.time_model = TimeModel::Paper;
        let text = String::from_utf8(p.encode()).unwrap();
        assert!(text.contains("\"time_model\": \"paper\""), "{text}");
        let back = Plan::decode(text.as_bytes(), "abc").unwrap();
        assert!(matches!(back.check_executable(), Err(PlanError::NotExecutable)));
        // An unknown model is a syntax error, not a default.
        let odd = text.replace("\"paper\"", "\"fast\"");
        assert!(matches!(Plan::decode(odd.as_bytes(), "abc"), Err(PlanError::Syntax(_))));
    }

    #[test]
    fn refuses_other_cell_version_trailing_and_unknown() {
        let p = sample();
        assert!(matches!(Plan::decode(&p.encode(), "xyz"), Err(PlanError::WrongCell { .. })));
        let mut v = p.clone();
        v.format = 1;
        assert!(matches!(Plan::decode(&v.encode(), "abc"), Err(PlanError::Version { found: 1 })));
        let mut bytes = p.encode();
        bytes.extend_from_slice(b" {}");
        assert!(matches!(Plan::decode(&bytes, "abc"), Err(PlanError::Syntax(_))));
        let text = String::from_utf8(p.encode()).unwrap().replacen(
            "\"format\"",
            "\"colour\": 1, \"format\"",
            1,
        );
        assert!(matches!(Plan::decode(text.as_bytes(), "abc"), Err(PlanError::Syntax(_))));
    }

    #[test]
    fn gates_must_wait_for_another_robot_of_the_plan_in_order_and_at_finite_times() {
        let mut p = sample();
        let mut r2 = p.robots[0].clone();
        r2.robot = "r2".into();
        p.robots.push(r2);
        let gate = |at: f64, other: &str, until: f64| Gate { at, other: other.into(), until };
        p.robots[0].gates = vec![gate(1.0, "r2", 2.0), gate(3.0, "r2", 4.0)];
        assert!(p.validate().is_ok());
        for (gates, what) in [
            (vec![gate(1.0, "r1", 2.0)], "not another robot"),
            (vec![gate(1.0, "r9", 2.0)], "not another robot"),
            (vec![gate(3.0, "r2", 4.0), gate(1.0, "r2", 2.0)], "out of order"),
            (vec![gate(f64::NAN, "r2", 2.0)], "finite"),
            (vec![gate(1.0, "r2", -1.0)], "finite"),
        ] {
            let mut q = p.clone();
            q.robots[0].gates = gates;
            let e = q.validate().unwrap_err().to_string();
            assert!(e.contains("robots[0].gates[") && e.contains(what), "{e}");
        }
    }

    #[test]
    fn atomic_write_replaces_whole_file() {
        let dir = std::env::temp_dir().join(format!("weldcell-plan-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("plan.json");
        sample().write_atomic(&f).unwrap();
        let back = Plan::decode(&std::fs::read(&f).unwrap(), "abc").unwrap();
        assert_eq!(back, sample());
        let leftovers = std::fs::read_dir(&dir).unwrap().count();
        assert_eq!(leftovers, 1, "no temporary file left behind");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
