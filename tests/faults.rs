//! Fault-injection scenarios over real processes and real transports. Each module is one named
//! fault; its doc comment states the invariants it proves and the bounds it measured. Every
//! scenario checks with the independent oracle of `faults/oracle.rs`:
//! - (I1) the distance never falls under d_safe without a violation event for that moment;
//! - (I2) after the fault, every robot that could be endangered is held or stopped within the
//!   stated bound (on recorded timestamps);
//! - (I3) no weld is lost or done twice, across restarts;
//! - (I4) every process exits cleanly or is reported, and no stale shared memory is left.
//!
//! The audit (`harness::audit`) counts and removes what iceoryx2 left of a scenario's prefix in
//! /dev/shm and, recursively, under /tmp/iceoryx2 (`nodes/`, `services/`): a cell started process
//! by process leaves exactly its node counter (`…_node.0_10_0.global_mgmt`, which iceoryx2 makes
//! without an owner), `weldcell run` nothing; anything else fails the scenario.

#[path = "faults/harness.rs"]
mod harness;

#[path = "faults/oracle.rs"]
mod oracle;

#[path = "faults/s1_agent_killed.rs"]
mod s1_agent_killed;

#[path = "faults/s1c_agent_killed_three_robots.rs"]
mod s1c_agent_killed_three_robots;

#[path = "faults/s2_agent_frozen.rs"]
mod s2_agent_frozen;

#[path = "faults/s2b_cpu_load.rs"]
mod s2b_cpu_load;

#[path = "faults/s3_coordinator_killed.rs"]
mod s3_coordinator_killed;

#[path = "faults/s3c_coordinator_killed_three_robots.rs"]
mod s3c_coordinator_killed_three_robots;

#[path = "faults/s3b_coordinator_frozen.rs"]
mod s3b_coordinator_frozen;

#[path = "faults/s4_planner_crash.rs"]
mod s4_planner_crash;

#[path = "faults/s5_network_cut.rs"]
mod s5_network_cut;

#[path = "faults/s6_message_faults.rs"]
mod s6_message_faults;

#[path = "faults/s7_clock_skew.rs"]
mod s7_clock_skew;

#[path = "faults/s7b_clock_jump.rs"]
mod s7b_clock_jump;

#[path = "faults/s8_forged_poses.rs"]
mod s8_forged_poses;

#[path = "faults/s10_robot_lost_replan.rs"]
mod s10_robot_lost_replan;

#[path = "faults/s10b_lost_while_other_welds.rs"]
mod s10b_lost_while_other_welds;

#[path = "faults/s11_lost_during_replan.rs"]
mod s11_lost_during_replan;

#[path = "faults/s12_stale_plan.rs"]
mod s12_stale_plan;

#[path = "faults/s13_rejoin_after_replan.rs"]
mod s13_rejoin_after_replan;
