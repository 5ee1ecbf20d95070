//! Deadlock freedom of the planned waits for any number of robots, by enumeration.
//!
//! A state is each robot's planned work done, on the points where something happens (every
//! gate's `at` and `until`, every robot's end); a robot may go on to its next point unless a
//! gate holds it ([`holds`], the rule every role applies). From the start, every state any
//! interleaving of the robots' moves reaches is visited.
//!
//! **Invariant**: for gates whose order [`check_order`] accepts, in every reachable state that
//! is not the end some robot may move — for 2, 3, 4 and 6 robots, gates made by a schedule and
//! gates drawn at random alike. A ring that [`check_order`] refuses does reach a state where
//! every unfinished robot is held (the enumeration can fail).

use std::collections::{HashSet, VecDeque};

use weldcell_safety::Gate;
use weldcell_safety::gates::{check_order, holds};

/// A small deterministic generator (xorshift64*).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// What the enumeration found: the states visited, and the first state where every
/// unfinished robot is held.
struct Found {
    states: usize,
    stuck: Option<Vec<f64>>,
    held_somewhere: bool,
}

fn enumerate(gates: &[Gate], totals: &[f64]) -> Found {
    let n = totals.len();
    // Each robot's points, in order.
    let points: Vec<Vec<f64>> = (0..n)
        .map(|r| {
            let mut p = vec![0.0, totals[r]];
            for g in gates {
                if g.robot == r {
                    p.push(g.at);
                }
                if g.other == r {
                    p.push(g.until);
                }
            }
            p.retain(|x| (0.0..=totals[r]).contains(x));
            p.sort_by(f64::total_cmp);
            p.dedup();
            p
        })
        .collect();
    let value = |s: &[usize]| -> Vec<f64> { (0..n).map(|r| points[r][s[r]]).collect() };
    let start = vec![0usize; n];
    let mut seen: HashSet<Vec<usize>> = HashSet::from([start.clone()]);
    let mut queue = VecDeque::from([start]);
    let mut found = Found { states: 0, stuck: None, held_somewhere: false };
    while let Some(s) = queue.pop_front() {
        found.states += 1;
        let progress = value(&s);
        let mut moved = false;
        let mut unfinished = false;
        for r in 0..n {
            if s[r] + 1 == points[r].len() {
                continue;
            }
            unfinished = true;
            if gates.iter().any(|g| g.robot == r && holds(g, &progress)) {
                found.held_somewhere = true;
                continue;
            }
            moved = true;
            let mut next = s.clone();
            next[r] += 1;
            if seen.insert(next.clone()) {
                queue.push_back(next);
            }
        }
        if unfinished && !moved && found.stuck.is_none() {
            found.stuck = Some(progress);
        }
    }
    found
}

/// Gates as a schedule makes them: the robots advance in random order, one unit of work at a
/// time, and a robot about to enter a random conflict another robot is inside waits there
/// until that robot has left it; each wait becomes a gate.
fn schedule_gates(rng: &mut Rng, n: usize, len: usize) -> (Vec<Gate>, Vec<f64>) {
    // Conflicts: (a, [a_in, a_out), b, [b_in, b_out)) in units of work.
    let mut conflicts = Vec::new();
    for _ in 0..2 * n {
        let a = rng.below(n);
        let b = (a + 1 + rng.below(n - 1)) % n;
        let (ai, bi) = (1 + rng.below(len - 3), 1 + rng.below(len - 3));
        conflicts.push((a, ai, ai + 2, b, bi, bi + 2));
    }
    let mut at = vec![0usize; n];
    let mut waiting: Vec<Option<(usize, usize)>> = vec![None; n];
    let mut gates = Vec::new();
    let inside = |at: &[usize], r: usize, lo: usize, hi: usize| at[r] >= lo && at[r] < hi;
    for _ in 0..100 * n * len {
        if at.iter().all(|&p| p == len) {
            break;
        }
        let r = rng.below(n);
        if at[r] == len {
            continue;
        }
        // Entering a conflict whose other robot is inside: wait.
        let blocker = conflicts.iter().find_map(|&(a, ai, ao, b, bi, bo)| {
            if a == r && at[r] + 1 == ai && inside(&at, b, bi, bo) {
                Some((b, bo))
            } else if b == r && at[r] + 1 == bi && inside(&at, a, ai, ao) {
                Some((a, ao))
            } else {
                None
            }
        });
        match blocker {
            Some(w) => {
                waiting[r].get_or_insert(w);
            }
            None => {
                if let Some((other, _)) = waiting[r].take() {
                    // Its wait ends now: the gate opens where the other stands.
                    gates.push(Gate { robot: r, at: at[r] as f64, other, until: at[other] as f64 });
                }
                at[r] += 1;
            }
        }
    }
    (gates, vec![len as f64; n])
}

#[test]
fn gates_of_one_schedule_never_hold_every_robot() {
    let mut rng = Rng(0x5eed_0001);
    let mut held = 0;
    for n in [2, 3, 4, 6] {
        for _ in 0..200 {
            let (gates, totals) = schedule_gates(&mut rng, n, 10);
            // Gates from one schedule are in one order ...
            check_order(&gates, n).unwrap_or_else(|e| panic!("{n} robots: {e}"));
            // ... and no interleaving meets a state where every robot is held.
            let f = enumerate(&gates, &totals);
            assert!(f.stuck.is_none(), "{n} robots stuck at {:?} with {gates:?}", f.stuck);
            held += usize::from(f.held_somewhere);
        }
    }
    assert!(held > 100, "only {held} gate sets ever held a robot: the enumeration proves little");
}

#[test]
fn random_gates_in_order_never_hold_every_robot_and_rings_can() {
    let mut rng = Rng(0x5eed_0002);
    let (mut in_order, mut rings, mut stuck_rings) = (0, 0, 0);
    for n in [2, 3, 4] {
        for _ in 0..3000 {
            let k = 1 + rng.below(2 * n);
            let gates: Vec<Gate> = (0..k)
                .map(|_| {
                    let robot = rng.below(n);
                    Gate {
                        robot,
                        at: rng.below(8) as f64,
                        other: (robot + 1 + rng.below(n - 1)) % n,
                        until: 1.0 + rng.below(8) as f64,
                    }
                })
                .collect();
            let f = enumerate(&gates, &vec![10.0; n]);
            match check_order(&gates, n) {
                Ok(()) => {
                    in_order += 1;
                    assert!(f.stuck.is_none(), "accepted gates {gates:?} stuck at {:?}", f.stuck);
                }
                Err(_) => {
                    rings += 1;
                    stuck_rings += usize::from(f.stuck.is_some());
                }
            }
        }
    }
    assert!(in_order > 1000 && rings > 1000, "{in_order} in order, {rings} rings");
    // Not every ring is reachable (a gate may open before its robot gets there), but rings are
    // what holds robots for good.
    assert!(stuck_rings > 100, "only {stuck_rings} of {rings} rings ever held every robot");
}

#[test]
fn a_ring_of_three_holds_every_robot() {
    // 0 waits at 1 for 1 to reach 2; 1 waits at 1 for 2; 2 waits at 1 for 0.
    let g = [
        Gate { robot: 0, at: 1.0, other: 1, until: 2.0 },
        Gate { robot: 1, at: 1.0, other: 2, until: 2.0 },
        Gate { robot: 2, at: 1.0, other: 0, until: 2.0 },
    ];
    assert!(check_order(&g, 3).is_err());
    assert_eq!(enumerate(&g, &[3.0; 3]).stuck, Some(vec![1.0; 3]));
}
