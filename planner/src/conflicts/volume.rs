//! An item's volume: a robot's capsules at joint steps of about [`DQ`] along the item, with
//! the boxes that prune the exact test of whether two volumes come within a margin.

use weldcell_model::geometry::{Capsule, P3, capsule_capsule};
use weldcell_model::kinematics::Joints;
use weldcell_model::robot::{PosedRobot, Robot};

/// Largest joint step between two samples of an item's volume (rad).
pub const DQ: f64 = 0.05;

/// Samples per chunk of an item's volume.
const CHUNK: usize = 4;

#[derive(Clone, Copy, Debug)]
struct Aabb {
    lo: [f64; 3],
    hi: [f64; 3],
}

impl Default for Aabb {
    fn default() -> Self {
        Aabb::EMPTY
    }
}

impl Aabb {
    const EMPTY: Aabb = Aabb { lo: [f64::INFINITY; 3], hi: [f64::NEG_INFINITY; 3] };

    fn add_capsule(&mut self, c: &Capsule) {
        for p in [&c.a, &c.b] {
            for i in 0..3 {
                self.lo[i] = self.lo[i].min(p[i] - c.radius);
                self.hi[i] = self.hi[i].max(p[i] + c.radius);
            }
        }
    }

    fn merge(&mut self, o: &Aabb) {
        for i in 0..3 {
            self.lo[i] = self.lo[i].min(o.lo[i]);
            self.hi[i] = self.hi[i].max(o.hi[i]);
        }
    }

    /// Squared distance between two boxes (0 when they overlap): its root is a lower bound
    /// of the distance of anything inside them.
    fn distance2(&self, o: &Aabb) -> f64 {
        let mut s = 0.0;
        for i in 0..3 {
            let g = (self.lo[i] - o.hi[i]).max(o.lo[i] - self.hi[i]).max(0.0);
            s += g * g;
        }
        s
    }
}

/// One item's sampled volume.
#[derive(Clone, Debug, Default)]
pub(super) struct Volume {
    /// Capsules per sample.
    caps: usize,
    /// Every sample's capsules, `samples × caps`.
    pub(super) poses: Vec<Capsule>,
    /// Per capsule of `poses`: its axis's midpoint and its reach from there (half the axis
    /// plus the radius), for a cheap lower bound on a pair's distance.
    reach: Vec<(P3, f64)>,
    /// Per capsule of `poses`: its box (tighter than the sphere for a long capsule).
    boxes: Vec<Aabb>,
    /// Per chunk: per capsule box (`caps` of them), then the chunk's box.
    chunks: Vec<Aabb>,
    /// Per capsule box of the whole item.
    whole: Vec<Aabb>,
    /// The whole item's box.
    bbox: Aabb,
    /// Planned speed for the margin (m/s).
    pub(super) speed: f64,
}

/// An item's volume, built the first time a pair with it is judged: the samples it is made
/// of are kept, the capsules only once they are needed (most items of a large cell are never
/// judged).
#[derive(Clone, Debug, Default)]
pub(super) struct LazyVolume {
    samples: Vec<Joints>,
    speed: f64,
    built: std::sync::OnceLock<Volume>,
}

impl LazyVolume {
    /// The volume of `samples` at `speed` (m/s), not built yet.
    pub(super) fn new(samples: &[Joints], speed: f64) -> LazyVolume {
        LazyVolume { samples: samples.to_vec(), speed, built: std::sync::OnceLock::new() }
    }

    /// Whether it has no pose.
    pub(super) fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// The volume, built on first use with `robot`'s capsules.
    pub(super) fn get(&self, robot: &Robot) -> &Volume {
        self.built.get_or_init(|| Volume::new(robot, &self.samples, self.speed))
    }
}

impl Volume {
    /// The volume of `dense` (already at [`DQ`] steps: see [`thin`]).
    pub(super) fn new(robot: &Robot, dense: &[Joints], speed: f64) -> Volume {
        let caps = robot.capsules.len();
        let mut links = Vec::new();
        let mut pr = PosedRobot::default();
        let mut poses = Vec::with_capacity(dense.len() * caps);
        for q in dense {
            robot.pose_capsules(q, &mut links, &mut pr);
            poses.extend_from_slice(&pr.caps);
        }
        let n = dense.len();
        let mut chunks = Vec::new();
        let mut whole = vec![Aabb::EMPTY; caps];
        for c0 in (0..n).step_by(CHUNK) {
            let mut per = vec![Aabb::EMPTY; caps];
            for s in c0..(c0 + CHUNK).min(n) {
                for (c, b) in per.iter_mut().enumerate() {
                    b.add_capsule(&poses[s * caps + c]);
                }
            }
            let mut all = Aabb::EMPTY;
            for (c, b) in per.iter().enumerate() {
                all.merge(b);
                whole[c].merge(b);
            }
            chunks.extend(per);
            chunks.push(all);
        }
        let reach = poses.iter().map(Capsule::bounding_sphere).collect();
        let mut bbox = Aabb::EMPTY;
        for b in &whole {
            bbox.merge(b);
        }
        let boxes = poses
            .iter()
            .map(|c| {
                let mut b = Aabb::EMPTY;
                b.add_capsule(c);
                b
            })
            .collect();
        Volume { caps, poses, reach, boxes, chunks, whole, bbox, speed }
    }

    fn samples(&self) -> usize {
        self.poses.len() / self.caps.max(1)
    }

    /// Whether some sample of `self` and some sample of `o` come closer than `th`.
    pub(super) fn near(&self, o: &Volume, th: f64) -> bool {
        if self.poses.is_empty() || o.poses.is_empty() {
            return false;
        }
        if th <= 0.0 {
            // No box is closer than 0, so nothing is closer than th.
            return false;
        }
        let th2 = th * th;
        if self.bbox.distance2(&o.bbox) >= th2 {
            return false;
        }
        let close = self.whole.iter().any(|a| o.whole.iter().any(|b| a.distance2(b) < th2));
        if !close {
            return false;
        }
        let (ca, cb) = (self.caps, o.caps);
        let (na, nb) = (self.samples(), o.samples());
        // The capsules of a chunk of `o` near a whole chunk of `self`.
        let mut ys: Vec<usize> = Vec::with_capacity(cb);
        for (ia, ka) in self.chunks.chunks(ca + 1).enumerate() {
            for (ib, kb) in o.chunks.chunks(cb + 1).enumerate() {
                if ka[ca].distance2(&kb[cb]) >= th2 {
                    continue;
                }
                // Boxes compared squared; a capsule box of one chunk is first compared with
                // the other chunk's box, and only the survivors with each other.
                ys.clear();
                // Gun and wrist first (the last capsules): where two robots meet over a shared
                // part, those are the ones that come close.
                ys.extend((0..cb).rev().filter(|&y| kb[y].distance2(&ka[ca]) < th2));
                for (x, bx) in ka[..ca].iter().enumerate().rev() {
                    if bx.distance2(&kb[cb]) >= th2 {
                        continue;
                    }
                    for &y in &ys {
                        if bx.distance2(&kb[y]) >= th2 {
                            continue;
                        }
                        for sa in ia * CHUNK..((ia + 1) * CHUNK).min(na) {
                            let (ma, ra) = self.reach[sa * ca + x];
                            for sb in ib * CHUNK..((ib + 1) * CHUNK).min(nb) {
                                let (mb, rb) = o.reach[sb * cb + y];
                                // Far: |ma − mb| − ra − rb ≥ th, squared (th + ra + rb > 0).
                                let reach = th + ra + rb;
                                let m2 = (ma - mb).norm_squared();
                                if m2 >= reach * reach {
                                    continue;
                                }
                                // Near: the midpoints lie on the axes, so the capsules are at
                                // most |ma − mb| less both radii apart.
                                let (pa, pb) = (&self.poses[sa * ca + x], &o.poses[sb * cb + y]);
                                let radii = th + pa.radius + pb.radius;
                                if m2 < radii * radii {
                                    return true;
                                }
                                if self.boxes[sa * ca + x].distance2(&o.boxes[sb * cb + y]) >= th2 {
                                    continue;
                                }
                                let d = capsule_capsule(pa, pb).distance;
                                if d < th {
                                    return true;
                                }
                            }
                        }
                    }
                }
            }
        }
        false
    }
}

/// Joint steps of about [`DQ`]: the cost model's samples thinned where they are denser (its
/// collision checks sample finely), interpolated where they are sparser.
pub(super) fn thin(samples: &[Joints]) -> Vec<Joints> {
    let step = |a: &Joints, b: &Joints| (0..6).map(|k| (b[k] - a[k]).abs()).fold(0.0, f64::max);
    let mut dense: Vec<Joints> = Vec::new();
    for (i, q) in samples.iter().enumerate() {
        let Some(a) = dense.last().copied() else {
            dense.push(*q);
            continue;
        };
        let dq = step(&a, q);
        if dq < DQ && i + 1 < samples.len() {
            continue;
        }
        let n = (dq / DQ).ceil().max(1.0) as usize;
        for s in 1..n {
            let f = s as f64 / n as f64;
            dense.push(std::array::from_fn(|k| a[k] + (q[k] - a[k]) * f));
        }
        dense.push(*q);
    }
    dense
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pruned_volume_test_is_exact_on_the_samples() {
        // Paths of both robots of the default cell from near home to somewhere else; `near`
        // (boxes, then capsules) must agree with the brute-force whole-arm clearance over the
        // same sampled poses just above and just below it.
        let cell = weldcell_model::Cell::load_default().expect("default cell");
        let caps = [cell.robots[0].capsules.len(), cell.robots[1].capsules.len()];
        let mut checked = 0;
        for trial in 0..12 {
            let t = trial as f64;
            let q = |r: usize, k: f64| -> Joints {
                let h = cell.robots[r].home;
                std::array::from_fn(|i| h[i] + 0.6 * (1.7 * t + 0.9 * i as f64 + k).sin())
            };
            let va = Volume::new(&cell.robots[0], &thin(&[q(0, 0.0), q(0, 2.0)]), 0.0);
            let vb = Volume::new(&cell.robots[1], &thin(&[q(1, 1.0), q(1, 3.5)]), 0.0);
            let posed = |v: &Volume, s: usize, c: usize| PosedRobot {
                caps: v.poses[s * c..(s + 1) * c].to_vec(),
            };
            let mut min = f64::INFINITY;
            for sa in 0..va.samples() {
                for sb in 0..vb.samples() {
                    let d = weldcell_model::clearance::robot_robot(
                        &cell.robots[0],
                        &posed(&va, sa, caps[0]),
                        &cell.robots[1],
                        &posed(&vb, sb, caps[1]),
                    )
                    .robot
                    .distance;
                    min = min.min(d);
                }
            }
            assert!(va.samples() > 2 && vb.samples() > 2, "paths are sampled");
            if min > 0.0 {
                assert!(!va.near(&vb, min - 1e-6), "trial {trial}: near below the minimum {min}");
                assert!(
                    va.near(&vb, min + 1e-6),
                    "trial {trial}: not near above the minimum {min}"
                );
                checked += 1;
            }
        }
        assert!(checked >= 6, "only {checked} trials had separate robots");
    }
}
