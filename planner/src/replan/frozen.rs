//! The robots out of the cell as obstacles: every other robot keeps the coordinator's margin
//! for the frozen robot's last speed plus the hysteresis from its capsules
//! (`cfg.margin(0, v_frozen) + cfg.hysteresis`, the least the core asks of a robot that
//! stands). A lead-in (the way from where a robot stands onto the plan's paths, which it
//! cannot choose) is held to the rule the core lets a robot within that margin move by: its
//! path keeps `d_safe + 2 · uncertainty` plus the frozen robot's reach at its last speed
//! (`v_frozen · (lease + stop_time)`).

use weldcell_model::Cell;
use weldcell_model::clearance::robot_robot;
use weldcell_model::kinematics::Joints;
use weldcell_model::robot::PosedRobot;
use weldcell_proto::plan::FrozenRobot;
use weldcell_safety::Config;

/// Joint step (rad) at which a straight piece of a path is sampled for the check.
const CHECK_STEP: f64 = 0.01;

/// One frozen robot: its cell index, capsules where it stands, and the clearance others keep.
struct Obstacle {
    r: usize,
    id: String,
    posed: PosedRobot,
    need: f64,
    lead_need: f64,
}

/// The frozen robots of a replan.
pub(super) struct Obstacles {
    list: Vec<Obstacle>,
}

/// Too close: the frozen robot, the clearance found and the clearance needed (m).
#[derive(Clone, Debug)]
pub(super) struct TooClose {
    pub id: String,
    pub d: f64,
    pub need: f64,
}

impl std::fmt::Display for TooClose {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Millimetres, with as many decimals as it takes to tell the two apart (a clearance
        // short by 0.3 mm must not read as the one needed).
        let mut digits = 0;
        while digits < 3
            && format!("{:.*}", digits, self.d * 1e3) == format!("{:.*}", digits, self.need * 1e3)
        {
            digits += 1;
        }
        write!(
            f,
            "{:.*} mm from frozen {} (needs {:.*} mm)",
            digits,
            self.d * 1e3,
            self.id,
            digits,
            self.need * 1e3
        )
    }
}

impl Obstacles {
    /// The obstacles of `frozen` (robots of `cell`; unknown ids are skipped).
    pub(super) fn new(cell: &Cell, frozen: &[FrozenRobot]) -> Obstacles {
        let cfg = Config::for_cell(cell);
        let mut links = Vec::new();
        let list = frozen
            .iter()
            .filter_map(|f| {
                let r = cell.robots.iter().position(|x| x.id == f.robot)?;
                let mut posed = PosedRobot::default();
                cell.robots[r].pose_capsules(&f.q, &mut links, &mut posed);
                Some(Obstacle {
                    r,
                    id: f.robot.clone(),
                    posed,
                    need: cfg.margin(0.0, f.speed) + cfg.hysteresis,
                    lead_need: cfg.d_safe
                        + 2.0 * cfg.uncertainty
                        + f.speed * (cfg.lease + cfg.stop_time),
                })
            })
            .collect();
        Obstacles { list }
    }

    /// The first frozen robot robot `r` at `q` comes too close to (`lead`: by the lead-in
    /// rule).
    fn near(&self, cell: &Cell, r: usize, q: &Joints, lead: bool) -> Option<TooClose> {
        if self.list.is_empty() {
            return None;
        }
        let mut links = Vec::new();
        let mut posed = PosedRobot::default();
        cell.robots[r].pose_capsules(q, &mut links, &mut posed);
        self.list.iter().filter(|o| o.r != r).find_map(|o| {
            let d =
                robot_robot(&cell.robots[r], &posed, &cell.robots[o.r], &o.posed).robot.distance;
            let need = if lead { o.lead_need } else { o.need };
            (d < need).then(|| TooClose { id: o.id.clone(), d, need })
        })
    }

    /// The first configuration of `path` (each straight step sampled at [`CHECK_STEP`]) that
    /// comes too close to a frozen robot.
    pub(super) fn along(&self, cell: &Cell, r: usize, path: &[Joints]) -> Option<TooClose> {
        self.walk(cell, r, path, false)
    }

    /// [`Self::along`] for a lead-in, by the lead-in rule (the module doc).
    pub(super) fn along_lead(&self, cell: &Cell, r: usize, path: &[Joints]) -> Option<TooClose> {
        self.walk(cell, r, path, true)
    }

    fn walk(&self, cell: &Cell, r: usize, path: &[Joints], lead: bool) -> Option<TooClose> {
        if self.list.is_empty() || path.is_empty() {
            return None;
        }
        if let Some(c) = self.near(cell, r, &path[0], lead) {
            return Some(c);
        }
        for w in path.windows(2) {
            let big = (0..6).map(|k| (w[1][k] - w[0][k]).abs()).fold(0.0, f64::max);
            let n = (big / CHECK_STEP).ceil().max(1.0) as usize;
            for s in 1..=n {
                let f = s as f64 / n as f64;
                let q: Joints = std::array::from_fn(|k| w[0][k] + (w[1][k] - w[0][k]) * f);
                if let Some(c) = self.near(cell, r, &q, lead) {
                    return Some(c);
                }
            }
        }
        None
    }

    /// Why robot `r` may not weld joint `j` beside the frozen robots: its approach, weld or
    /// the straight way between them comes too close.
    pub(super) fn joint(&self, cell: &Cell, r: usize, j: usize) -> Option<String> {
        let x = cell.reach[j][r].as_ref().ok()?;
        self.along(cell, r, &[x.approach, x.weld.q])
            .map(|c| format!("its approach or weld configuration comes {c}"))
    }
}

#[cfg(test)]
mod tests {
    use super::TooClose;

    #[test]
    fn a_clearance_just_short_never_reads_as_the_one_needed() {
        let t = |d: f64, need: f64| TooClose { id: "r1".into(), d, need }.to_string();
        assert_eq!(t(0.0281, 0.204), "28 mm from frozen r1 (needs 204 mm)");
        assert_eq!(t(0.20374, 0.204), "203.7 mm from frozen r1 (needs 204.0 mm)");
        assert_eq!(t(0.203996, 0.204), "203.996 mm from frozen r1 (needs 204.000 mm)");
    }
}
