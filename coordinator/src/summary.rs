//! The run summary the coordinator prints (or writes) at the end of a run.

/// What the run did.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSummary {
    /// Welds reported done, per robot of the plan.
    pub welds: Vec<u32>,
    /// Cell time when every robot was done (s).
    pub cell_time: f64,
    /// The limits the run was judged against (m): robot–robot, and arm and gun to the
    /// workpiece in air moves.
    pub d_safe: f64,
    /// See `d_safe`.
    pub d_ws: f64,
    /// Waits started.
    pub waits: u64,
    /// Time spent waiting, both robots' added (s, cell time).
    pub wait_s: f64,
    /// Welds reported interrupted (cut off mid-dwell).
    pub welds_interrupted: u64,
    /// Violations.
    pub violations: u64,
    /// Smallest robot–robot clearance (m).
    pub min_robot_clearance: f64,
    /// Smallest gun–gun clearance (m).
    pub min_gun_clearance: f64,
    /// Smallest gun/arm–workpiece clearance in air moves (m).
    pub min_workpiece_clearance: f64,
    /// Samples rejected by CRC/version checks.
    pub corrupt: u64,
    /// Poses rejected by the core (session, order).
    pub rejected: u64,
    /// Poses processed.
    pub poses: u64,
    /// Leases sent.
    pub leases: u64,
    /// The run was interrupted (SIGINT/SIGTERM): every robot was sent Stop.
    pub interrupted: bool,
    /// The loop spun on its wake-up event (`--busy-poll`) instead of blocking.
    pub busy_poll: bool,
    /// An operator stopped the cell (`weldcell stop`): every robot was sent Stop, then End.
    pub stopped_by_operator: bool,
    /// Operator commands refused: sent over Zenoh without TLS, where the sender has no
    /// identity (see `CoordArgs::allow_unauthenticated_control`).
    pub operator_refused: u64,
    /// Messages Zenoh's access control denied in this process (puts of a role on a key that
    /// is not its own, with TLS): each one a sample that never reached the cell.
    pub acl_denied: u64,
    /// Robots declared lost (silent past the loss timeout).
    pub agents_lost: u64,
    /// The longest time between two poses of one robot at the coordinator (s, cell time).
    pub longest_pose_gap: f64,
    /// The timing the run was judged with (s, cell time; [`weldcell_safety::Config`] at the
    /// run's time scale): lease, deadline, loss timeout.
    pub timing: (f64, f64, f64),
    /// The core's time per pose decision (ns): median and 99th percentile.
    pub step_ns: (u64, u64),
    /// The same over the poses whose joint angles changed since the robot's previous pose
    /// (the decisions that compute geometry; a robot standing still reuses its last).
    pub step_moved_ns: (u64, u64),
    /// Of those, the part before the leases are sent ([`weldcell_safety::Core::step_leases`]; the
    /// workpiece judgement follows them).
    pub lease_moved_ns: (u64, u64),
    /// CPU time of the coordinator process (s, user + system, every thread).
    pub cpu_s: f64,
    /// The replans of the run, in order.
    pub replans: Vec<crate::replan::ReplanRecord>,
    /// The joints the plan in force at the end leaves out, with the reasons (none before any
    /// replan), and under `--on-loss hold` a retired robot's tasks after its last weld (reason
    /// "r1 retired"): with every other robot that ended done, these are the welds not done.
    pub left_out: Vec<(String, String)>,
}

impl RunSummary {
    /// The summary as JSON (`summary.json`); non-finite numbers (nothing measured) are null.
    pub fn to_json(&self, predicted_cell_time: f64) -> String {
        let replans = self
            .replans
            .iter()
            .map(|r| {
                serde_json::json!({
                    "version": r.version,
                    "reason": r.reason,
                    "at_s": r.at,
                    "took_s": r.took_s,
                    "planner_s": r.planner_s,
                    "compute_s": r.compute_s,
                    "welds_moved": r.moved,
                    "welds": r.welds.iter().cloned().collect::<std::collections::BTreeMap<_, _>>(),
                })
            })
            .collect::<Vec<_>>();
        let v = serde_json::json!({
            "cell_time_s": self.cell_time,
            "d_safe_m": self.d_safe,
            "d_ws_m": self.d_ws,
            "predicted_cell_time_s": predicted_cell_time,
            "welds": self.welds,
            "waits": self.waits,
            "wait_s": self.wait_s,
            "welds_interrupted": self.welds_interrupted,
            "violations": self.violations,
            "min_robot_clearance_m": self.min_robot_clearance,
            "min_gun_clearance_m": self.min_gun_clearance,
            "min_workpiece_clearance_m": self.min_workpiece_clearance,
            "corrupt": self.corrupt,
            "rejected": self.rejected,
            "poses": self.poses,
            "leases": self.leases,
            "interrupted": self.interrupted,
            "busy_poll": self.busy_poll,
            "stopped_by_operator": self.stopped_by_operator,
            "operator_refused": self.operator_refused,
            "acl_denied": self.acl_denied,
            "agents_lost": self.agents_lost,
            "longest_pose_gap_s": self.longest_pose_gap,
            "lease_s": self.timing.0,
            "deadline_s": self.timing.1,
            "loss_timeout_s": self.timing.2,
            "step_ns_p50": self.step_ns.0,
            "step_ns_p99": self.step_ns.1,
            "step_moved_ns_p50": self.step_moved_ns.0,
            "step_moved_ns_p99": self.step_moved_ns.1,
            "lease_moved_ns_p50": self.lease_moved_ns.0,
            "lease_moved_ns_p99": self.lease_moved_ns.1,
            "coordinator_cpu_s": self.cpu_s,
            "replans": replans,
            "welds_not_done": self.left_out.iter().filter(|(_, why)| why != "welded").map(|(j, why)| serde_json::json!({
                "joint": j, "reason": why,
            })).collect::<Vec<_>>(),
        });
        v.to_string()
    }
}

/// The joints of `robot`'s tasks in `plan` after its first `done` welds, each with `why`: the
/// welds of a robot out of the cell that no replan gave to another robot.
pub(crate) fn undone(
    plan: &weldcell_proto::Plan,
    robot: &str,
    done: u32,
    why: &str,
) -> Vec<(String, String)> {
    plan.robots
        .iter()
        .filter(|rp| rp.robot == robot)
        .flat_map(|rp| rp.tasks.iter().skip(done as usize))
        .map(|t| (t.joint.clone(), format!("{robot} {why}")))
        .collect()
}
