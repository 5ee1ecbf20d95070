//! The weld accounting of accepted poses: welds done, welds interrupted, and the poses that
//! come after End.

use super::{Core, RobotState};
use crate::output::*;

impl Core {
    /// Welds done and interrupted, from robot `robot`'s accepted pose: a weld count that grew
    /// is a weld done; progress that jumped from inside a weld's dwell past its end without
    /// the count growing is a weld interrupted. A restart skips the rest of the dwell (its new
    /// session resumes at the dwell's end), and so does an agent told End (`cut_by_end`);
    /// otherwise the progress must be clearly past the end: a pose a hair short of it has
    /// simply not counted the weld yet.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn account_welds(
        s: &mut RobotState,
        last_progress: &mut Option<(f64, u32, u64)>,
        dwells: &[(f64, f64)],
        interrupted: &mut u64,
        robot: usize,
        pose: &crate::event::Pose,
        now: f64,
        cut_by_end: bool,
        plan_version: u32,
        out: &mut Output,
    ) {
        if pose.welds > s.welds {
            s.welds = pose.welds;
            out.events.push(CellEvent::WeldDone { robot, welds: pose.welds, t: now });
        }
        if pose.plan_version != plan_version {
            // Progress on another plan's timeline says nothing about this plan's dwells.
            return;
        }
        if let Some((p0, w0, s0)) = *last_progress {
            const EPS: f64 = 1e-6;
            let past = |e: f64| {
                if s0 == pose.session && !cut_by_end {
                    pose.progress > e + EPS
                } else {
                    pose.progress >= e - EPS
                }
            };
            let cut = dwells.iter().any(|&(a, e)| p0 > a + EPS && p0 < e - EPS && past(e));
            if cut && pose.welds <= w0 {
                *interrupted += 1;
                out.events.push(CellEvent::WeldInterrupted { robot, weld: w0 + 1, t: now });
            }
        }
        *last_progress = Some((pose.progress, pose.welds, pose.session));
    }

    /// A pose that arrived after every robot was sent End: only its welds are accounted (an
    /// agent cuts the weld it dwells in when End arrives and reports the progress past it; see
    /// the weld accounting of every pose). No lease, no judgement: the cell has ended. A pose of another
    /// session than the robot's, or not newer than its last, is ignored.
    pub fn after_end(&mut self, robot: usize, pose: &crate::event::Pose, now: f64) -> Output {
        let mut out = Output::default();
        let s = &mut self.robots[robot];
        if s.session != Some(pose.session) || s.last.is_some_and(|(_, p)| pose.seq <= p.seq) {
            return out;
        }
        s.last = Some((now, *pose));
        Self::account_welds(
            s,
            &mut self.last_progress[robot],
            &self.dwells[robot],
            &mut self.interrupted,
            robot,
            pose,
            now,
            true,
            self.plan_version,
            &mut out,
        );
        out
    }
}
