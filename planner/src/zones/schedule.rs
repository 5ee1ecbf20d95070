//! Sides for fine zones from one timed schedule of every robot.
//!
//! Prioritised planning through the tiles: the robots in a priority order, each given the
//! fastest progress over time (one sample per step, or standing) that keeps its state with
//! every robot planned before it out of every tile of the pair, each tile reaching down to
//! where a robot held before it stands. A tile is then passed first by the robot the schedule
//! brings through it first, and the other robot's hold is where the schedule has it standing
//! or earlier: every gate's release comes in the schedule before the held robot goes on, so
//! the gates' precedence graph follows the schedule's time and has no cycle.

/// A tile as the robot being planned meets it: the other robot's index among the planned
/// ones, the planned robot's samples `lo..=hi` and the other's.
pub(super) struct Obstacle {
    pub other: usize,
    pub mine: [usize; 2],
    pub theirs: [usize; 2],
}

/// Progress (sample) at time step `t` of a schedule that ends standing at its last sample.
pub(super) fn at(schedule: &[usize], t: usize) -> usize {
    schedule.get(t).or(schedule.last()).copied().unwrap_or(0)
}

/// The fastest progress of a robot with `n` samples from its first sample to its last (one
/// sample per step, or standing) whose state with each planned robot (`planned[other]`'s
/// progress per step, standing at its end after) keeps out of every obstacle, at every step
/// and for good after it arrives; `None` when there is none. Among the fastest, the one that
/// goes on as early as it can (it stands just before a tile, not far ahead of it).
pub(super) fn fastest(
    n: usize,
    obstacles: &[Obstacle],
    planned: &[Vec<usize>],
) -> Option<Vec<usize>> {
    if n == 0 {
        return Some(vec![0]);
    }
    // Once every planned robot stands at its end, nothing changes: n more steps suffice.
    let horizon = planned.iter().map(Vec::len).max().unwrap_or(0) + n + 1;
    let mut reach = vec![false; horizon * n];
    let mut row = vec![false; n];
    let blocked = |t: usize, row: &mut Vec<bool>| {
        row.fill(false);
        for o in obstacles {
            let theirs = at(&planned[o.other], t);
            if (o.theirs[0]..=o.theirs[1]).contains(&theirs) {
                row[o.mine[0]..=o.mine[1].min(n - 1)].fill(true);
            }
        }
    };
    blocked(0, &mut row);
    if row[0] {
        return None;
    }
    reach[0] = true;
    // The last step at which the end is blocked: the robot arrives after it, to stay.
    let mut end_blocked = row[n - 1].then_some(0);
    for t in 1..horizon {
        blocked(t, &mut row);
        if row[n - 1] {
            end_blocked = Some(t);
        }
        let (before, now) = reach.split_at_mut(t * n);
        let prev = &before[(t - 1) * n..];
        let mut any = false;
        for p in 0..n {
            now[p] = !row[p] && (prev[p] || (p > 0 && prev[p - 1]));
            any |= now[p];
        }
        if !any {
            return None;
        }
    }
    let from = end_blocked.map_or(0, |t| t + 1);
    let arrive = (from..horizon).find(|&t| reach[t * n + n - 1])?;
    // Back from the arrival: standing where the robot could already be, so it went on early.
    let mut s = vec![0usize; arrive + 1];
    let mut p = n - 1;
    for t in (1..=arrive).rev() {
        s[t] = p;
        if !reach[(t - 1) * n + p] {
            p -= 1;
        }
    }
    s[0] = p;
    Some(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_robot_alone_goes_straight_through() {
        assert_eq!(fastest(4, &[], &[]), Some(vec![0, 1, 2, 3]));
    }

    #[test]
    fn a_robot_stands_before_a_tile_until_the_other_is_past_it() {
        // The other goes 0..=9 in ten steps; the tile: mine 3..=5 while theirs is 2..=6.
        let other: Vec<usize> = (0..10).collect();
        let o = [Obstacle { other: 0, mine: [3, 5], theirs: [2, 6] }];
        let s = fastest(8, &o, std::slice::from_ref(&other)).unwrap();
        for (t, &p) in s.iter().enumerate() {
            let q = at(&other, t);
            assert!(!((3..=5).contains(&p) && (2..=6).contains(&q)), "t {t}: {p}, {q}");
        }
        // Through the tile first would need sample 6 by step 2: impossible, so it stands
        // at 2 until the other is at 7 (step 7), then goes on: at its end at step 11.
        assert_eq!(s, vec![0, 1, 2, 2, 2, 2, 2, 3, 4, 5, 6, 7]);
    }

    #[test]
    fn a_robot_that_cannot_wait_anywhere_has_no_schedule() {
        // The other stands at 0 for good, and the tile covers my start.
        let o = [Obstacle { other: 0, mine: [0, 2], theirs: [0, 0] }];
        assert_eq!(fastest(5, &o, &[vec![0]]), None);
        // Or my end, where I would stand for good.
        let o = [Obstacle { other: 0, mine: [3, 4], theirs: [0, 0] }];
        assert_eq!(fastest(5, &o, &[vec![0]]), None);
    }
}
