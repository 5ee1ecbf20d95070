//! The waits of one decision as a graph, kept free of cycles.
//!
//! An edge `a → b` says that robot `a` is held for robot `b`: by a gate of the plan (`b` is the
//! gate's other robot) or by the wait rule of the pair. The graph is rebuilt on every decision
//! from the gates in force, then the pairs add their waits one by one; a wait that would close
//! a cycle (its mover already waits, through others, for its waiter) is turned round, which
//! cannot close one (that would need a cycle already). So no set of robots ever waits for
//! each other in a ring, on any decision, for any number of robots: some robot of every
//! conflict is a mover. With two robots a cycle cannot form and nothing is turned round.

/// Who is held for whom on one decision.
#[derive(Clone, Debug)]
pub(crate) struct WaitGraph {
    out: Vec<Vec<usize>>,
}

impl WaitGraph {
    /// No waits among `n` robots.
    pub(crate) fn new(n: usize) -> WaitGraph {
        WaitGraph { out: vec![Vec::new(); n] }
    }

    /// `a` waits for `b`.
    pub(crate) fn add(&mut self, a: usize, b: usize) {
        if !self.out[a].contains(&b) {
            self.out[a].push(b);
        }
    }

    /// `a` no longer waits for `b`.
    pub(crate) fn remove(&mut self, a: usize, b: usize) {
        self.out[a].retain(|&x| x != b);
    }

    /// Whether `r` waits for any robot.
    pub(crate) fn waits_for_any(&self, r: usize) -> bool {
        !self.out[r].is_empty()
    }

    /// Whether `from` waits, directly or through others, for `to`.
    pub(crate) fn reaches(&self, from: usize, to: usize) -> bool {
        let mut seen = vec![false; self.out.len()];
        let mut stack = vec![from];
        while let Some(r) = stack.pop() {
            if r == to {
                return true;
            }
            if std::mem::replace(&mut seen[r], true) {
                continue;
            }
            stack.extend(self.out[r].iter().copied());
        }
        false
    }

    /// Whether the graph has a cycle (a test's invariant: never).
    #[cfg(test)]
    pub(crate) fn has_cycle(&self) -> bool {
        (0..self.out.len()).any(|a| self.out[a].iter().any(|&b| self.reaches(b, a)))
    }
}

/// The cycles among held gates: `held[r]` is the gate holding robot `r`, `other(g)` the robot
/// gate `g` waits for. Returns one robot per cycle to release, the one with the most work left
/// (`remaining`), the first found on ties; a cycle is found from its lowest robot, walking
/// the gates.
pub(crate) fn gate_cycles(
    held: &[Option<usize>],
    other: impl Fn(usize) -> usize,
    remaining: impl Fn(usize) -> f64,
) -> Vec<usize> {
    let n = held.len();
    let mut release = Vec::new();
    let mut in_cycle = vec![false; n];
    for a in 0..n {
        if in_cycle[a] {
            continue;
        }
        // Walk from a at most n gates; a cycle through a returns to it.
        let mut path = vec![a];
        let mut r = a;
        let mut closed = false;
        while let Some(g) = held[r] {
            r = other(g);
            if r == a {
                closed = true;
                break;
            }
            if r >= n || path.contains(&r) || path.len() > n {
                break;
            }
            path.push(r);
        }
        if !closed {
            continue;
        }
        let mut pick = path[0];
        for &r in &path {
            in_cycle[r] = true;
            if remaining(r) > remaining(pick) {
                pick = r;
            }
        }
        release.push(pick);
    }
    release
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reachability_follows_edges_and_cycles_are_seen() {
        let mut g = WaitGraph::new(4);
        g.add(0, 1);
        g.add(1, 2);
        assert!(g.reaches(0, 2));
        assert!(!g.reaches(2, 0));
        assert!(!g.has_cycle());
        g.add(2, 0);
        assert!(g.has_cycle());
        g.remove(2, 0);
        assert!(!g.has_cycle());
    }

    #[test]
    fn a_ring_of_three_gates_releases_the_robot_with_most_work() {
        // 0 waits for 1, 1 for 2, 2 for 0 (gate g = robot's own index, other = g + 1 mod 3).
        let held = [Some(0), Some(1), Some(2), None];
        let rem = [5.0, 9.0, 7.0, 0.0];
        assert_eq!(gate_cycles(&held, |g| (g + 1) % 3, |r| rem[r]), vec![1]);
        // Two robots waiting for each other: the first on a tie, as the two-robot rule did.
        let held = [Some(0), Some(1)];
        assert_eq!(gate_cycles(&held, |g| 1 - g, |_| 1.0), vec![0]);
        // A chain is no cycle.
        let held = [Some(0), Some(1), None];
        assert!(gate_cycles(&held, |g| g + 1, |_| 1.0).is_empty());
    }
}
