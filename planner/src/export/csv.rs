//! The CSV export: the planned timeline the agents follow, sampled (see the parent module).

use weldcell_model::Cell;
use weldcell_proto::plan::Plan;
use weldcell_proto::wire::MotionState;
use weldcell_safety::Timeline;

use super::{ExportError, ExportFile, MAX_ROWS, check, file_stems, fixed};

/// The joint trajectories, one per robot of the plan, sampled at `rate_hz`.
pub fn csv(cell: &Cell, plan: &Plan, rate_hz: f64) -> Result<Vec<ExportFile>, ExportError> {
    if !(rate_hz.is_finite() && rate_hz > 0.0) {
        return Err(ExportError::BadInput(format!(
            "--rate must be a positive number of samples per second, got {rate_hz}"
        )));
    }
    let robots = check(cell, plan)?;
    let lines: Vec<Timeline> = robots
        .iter()
        .zip(&plan.robots)
        .map(|(&r, rp)| Timeline::new(cell, r, rp, plan.time_model))
        .collect();
    for (line, rp) in lines.iter().zip(&plan.robots) {
        let rows = line.total() * rate_hz;
        if rows > MAX_ROWS {
            return Err(ExportError::BadInput(format!(
                "--rate {rate_hz}: robot '{}' would get {rows:.0} rows ({:.3} s of plan), more than {MAX_ROWS:.0}",
                rp.robot,
                line.total()
            )));
        }
    }
    let stems = file_stems(plan);
    Ok(lines
        .iter()
        .zip(&stems)
        .map(|(line, stem)| ExportFile {
            name: format!("{stem}.csv"),
            text: trajectory_csv(line, rate_hz),
        })
        .collect())
}

fn state_name(s: MotionState) -> &'static str {
    match s {
        MotionState::Idle => "idle",
        MotionState::Moving => "moving",
        MotionState::AtJoint => "at_joint",
        MotionState::Held => "held",
        MotionState::Stopped => "stopped",
        MotionState::Done => "done",
    }
}

/// The CSV of one timeline at `rate_hz`.
fn trajectory_csv(line: &Timeline, rate_hz: f64) -> String {
    let total = line.total();
    let n = (total * rate_hz + 1e-9).floor() as u64;
    let mut times: Vec<f64> = (0..=n).map(|k| k as f64 / rate_hz).collect();
    if total - n as f64 / rate_hz > 1e-9 {
        times.push(total);
    }
    let mut s = String::with_capacity(times.len() * 96);
    s.push_str("t_s,q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad,state\n");
    for t in times {
        let (q, st) = line.at(t);
        s.push_str(&fixed(t, 6));
        for v in q {
            s.push(',');
            s.push_str(&fixed(v, 9));
        }
        s.push(',');
        s.push_str(state_name(st));
        s.push('\n');
    }
    s
}
