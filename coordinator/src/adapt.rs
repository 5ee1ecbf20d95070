//! What the coordinator's loop takes from outside, in its own terms: a pose sample as the
//! core's pose, and whether the Zenoh endpoints may be listened on.

use weldcell_proto::wire::{MotionState, PoseSample};
use weldcell_safety::{Motion, Pose, SpeedBound};

/// Why a Zenoh endpoint cannot be listened on without TLS, if it cannot.
pub fn refuse_listen(listen: &[String], tls: bool, allow: bool) -> Option<String> {
    if tls || allow {
        return None;
    }
    let open: Vec<&String> =
        listen.iter().filter(|e| !weldcell_transport::zen::is_loopback(e)).collect();
    (!open.is_empty()).then(|| {
        format!(
            "--listen {}: other hosts can reach this endpoint, and without --tls nothing tells who sends what; use --tls DIR (weldcell certs), a loopback address, or --allow-unauthenticated-control to accept anyone's commands",
            open.iter().map(|e| e.as_str()).collect::<Vec<_>>().join(", ")
        )
    })
}

/// The motion state and the core's pose of an agent's pose sample; `bound` is the robot's
/// planned speed ahead.
pub(crate) fn pose_of(p: &PoseSample, bound: &SpeedBound) -> (MotionState, Pose) {
    let state = MotionState::from_u8(p.state).unwrap_or(MotionState::Idle);
    let motion = match state {
        MotionState::Moving => Motion::Air,
        MotionState::AtJoint => Motion::AtJoint,
        _ => Motion::Idle,
    };
    let pose = Pose {
        session: p.session,
        seq: p.seq,
        t: p.t_ns as f64 * 1e-9,
        q: p.q,
        remaining: p.remaining,
        progress: p.progress,
        motion,
        v_plan: bound.at(p.progress),
        welds: p.welds_done,
        plan_version: p.plan_version,
    };
    (state, pose)
}
