//! The walk: two robots' segment chains timed against each other through the conflict
//! table, with each robot's finish, its waits and whether the two deadlock.

use super::{Conflicts, Segment};

/// What a walk gives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Walk {
    /// Each robot's finish time, waits included (s).
    pub finish: [f64; 2],
    /// Each robot's time standing for the other (s).
    pub wait: [f64; 2],
    /// Waits started.
    pub waits: u32,
    /// Both robots stand, each blocked by the other.
    pub deadlock: bool,
}

impl Walk {
    /// The cell time: max of the finishes, or infinity for a deadlock.
    pub fn cell_time(&self) -> f64 {
        if self.deadlock { f64::INFINITY } else { self.finish[0].max(self.finish[1]) }
    }
}

impl Conflicts {
    fn clash(&self, k: usize, mine: u32, theirs: u32) -> bool {
        if k == 0 { self.conflict(mine, theirs) } else { self.conflict(theirs, mine) }
    }

    /// Times the two robots' segment chains against each other (see the module doc of
    /// [`crate::conflicts`]).
    pub fn walk(&self, segs: [&[Segment]; 2]) -> Walk {
        let len = [segs[0].len(), segs[1].len()];
        let total: [f64; 2] = std::array::from_fn(|k| segs[k].iter().map(|s| s.secs).sum());
        let mut done = [0.0f64; 2];
        let mut i = [0usize; 2];
        let mut free = [0.0f64; 2];
        let mut wait = [0.0f64; 2];
        let mut waiting = [false; 2];
        let mut waits = 0u32;
        let home = self.stand_item(0);
        loop {
            let fin = [i[0] >= len[0], i[1] >= len[1]];
            if fin[0] && fin[1] {
                return Walk { finish: free, wait, waits, deadlock: false };
            }
            // The robot to decide: the earlier one; on a tie, the one with more work left.
            let k = if fin[0] || fin[1] {
                usize::from(fin[0])
            } else if free[0] != free[1] {
                usize::from(free[1] < free[0])
            } else {
                usize::from(total[1] - done[1] > total[0] - done[0])
            };
            let o = 1 - k;
            let now = free[k];
            let occ = |o: usize, fin: bool| {
                if free[o] > now {
                    segs[o][i[o] - 1].item
                } else if fin {
                    home
                } else {
                    segs[o][i[o]].stand
                }
            };
            let next = segs[k][i[k]];
            if !self.clash(k, next.item, occ(o, fin[o])) {
                free[k] = now + next.secs;
                done[k] += next.secs;
                i[k] += 1;
                waiting[k] = false;
                continue;
            }
            if free[o] > now {
                // The other is in a conflicting segment: stand until it is through.
                if !waiting[k] {
                    waits += 1;
                    waiting[k] = true;
                }
                wait[k] += free[o] - now;
                free[k] = free[o];
                continue;
            }
            // The other stands too (or is home): let it go first, if it can.
            if !fin[o] && !self.clash(o, segs[o][i[o]].item, next.stand) {
                let s = segs[o][i[o]];
                free[o] = now + s.secs;
                done[o] += s.secs;
                i[o] += 1;
                waiting[o] = false;
                continue;
            }
            return Walk { finish: free, wait, waits, deadlock: true };
        }
    }
}

#[cfg(test)]
mod tests {
    use std::sync::atomic::{AtomicU8, Ordering};

    use weldcell_safety::Config;

    use super::*;
    use crate::conflicts::{CLEAR, CONFLICT};

    /// A table judged in full: `pairs` conflict, every other pair is clear (so the volumes
    /// and the margin are never asked).
    fn table(items: usize, pairs: &[(u32, u32)]) -> Conflicts {
        let cfg = Config {
            d_safe: 0.0,
            d_ws: 0.0,
            lease: 0.0,
            deadline: 0.0,
            loss_timeout: 0.0,
            latency: 0.0,
            stop_time: 0.0,
            uncertainty: 0.0,
            hysteresis: 0.0,
            stall_timeout: 0.0,
            judge_workpiece: false,
        };
        let c = Conflicts {
            joints: 0,
            items: [items, items],
            vols: [vec![], vec![]],
            robots: vec![],
            cfg,
            memo: (0..items * items).map(|_| AtomicU8::new(CLEAR)).collect(),
            work: [vec![], vec![]],
            moves: [vec![], vec![]],
            reversal: vec![],
            pieces: [vec![], vec![]],
            share: [vec![], vec![]],
            live: [items, items],
        };
        for &(a, b) in pairs {
            c.memo[a as usize * items + b as usize].store(CONFLICT, Ordering::Relaxed);
        }
        c
    }

    fn seg(item: u32, stand: u32, secs: f64) -> Segment {
        Segment { item, stand, secs }
    }

    #[test]
    fn without_conflicts_each_robot_finishes_at_its_own_time() {
        let c = table(10, &[]);
        let a = [seg(1, 0, 2.0), seg(2, 3, 1.0)];
        let b = [seg(4, 0, 5.0)];
        let w = c.walk([&a, &b]);
        assert_eq!(w.finish, [3.0, 5.0]);
        assert_eq!(w.waits, 0);
        assert!(!w.deadlock);
    }

    #[test]
    fn a_conflicting_segment_waits_for_the_others_segment_to_end() {
        // Robot 0's second segment (item 2) conflicts with robot 1's only segment (item 4),
        // which runs 0..5 s: robot 0 stands from 2 s to 5 s, then takes 1 s.
        let c = table(10, &[(2, 4)]);
        let a = [seg(1, 0, 2.0), seg(2, 3, 1.0)];
        let b = [seg(4, 0, 5.0)];
        let w = c.walk([&a, &b]);
        assert_eq!(w.finish, [6.0, 5.0]);
        assert_eq!(w.wait, [3.0, 0.0]);
        assert_eq!(w.waits, 1);
        assert_eq!(w.cell_time(), 6.0);
    }

    #[test]
    fn on_a_tie_the_robot_with_more_work_left_goes_first() {
        // Both first segments conflict; robot 1 has more work, so robot 0 waits.
        let c = table(10, &[(1, 4)]);
        let a = [seg(1, 0, 1.0)];
        let b = [seg(4, 0, 3.0)];
        let w = c.walk([&a, &b]);
        assert_eq!(w.finish, [4.0, 3.0]);
        assert_eq!(w.wait, [3.0, 0.0]);
    }

    #[test]
    fn a_robot_without_welds_stays_home_and_the_other_runs_through() {
        let c = table(10, &[]);
        let mut none = vec![seg(1, 0, 1.0)];
        assert_eq!(c.segments(0, &[], &mut none), Some(()));
        assert!(none.is_empty());
        let b = [seg(4, 0, 2.0), seg(5, 6, 1.5)];
        let w = c.walk([&none, &b]);
        assert_eq!(w.finish, [0.0, 3.5]);
        // Robot 1's segment 5 conflicts with robot 0's home stand (item 0): nothing to wait
        // for, so the walk is stuck — a deadlock, not an endless wait.
        let c = table(10, &[(0, 5)]);
        assert!(c.walk([&none, &b]).deadlock);
    }

    #[test]
    fn two_robots_each_standing_in_the_others_way_deadlock() {
        // Robot 0 stands at item 3 and needs item 2; robot 1 stands at item 6 and needs 5;
        // each next segment conflicts with the other's stand.
        let c = table(10, &[(2, 6), (3, 5), (1, 5), (2, 4)]);
        let a = [seg(1, 0, 1.0), seg(2, 3, 1.0)];
        let b = [seg(4, 0, 1.0), seg(5, 6, 1.0)];
        let w = c.walk([&a, &b]);
        assert!(w.deadlock);
        assert_eq!(w.cell_time(), f64::INFINITY);
    }
}
