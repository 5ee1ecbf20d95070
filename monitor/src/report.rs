//! `weldcell report EVENTS_OR_MCAP`: a finished run's summary, a plot of clearance over time
//! with d_safe, waits and violations marked, and a Gantt chart of every robot's moves, welds
//! and waits — SVG, written atomically next to the input (or into `--out`).
//!
//! From an MCAP recording the clearance is the coordinator's status stream (every 10 ms) and
//! the Gantt chart follows the robots' reported states. From an event log alone the
//! clearance is known only at events (waits, violations), and the Gantt chart is rebuilt from
//! `weld_done` (each weld the configured weld time before it), `wait_start`/`wait_end`, and
//! the moves in between.

use weldcell_proto::event_log::{LogEvent, LogRecord};

use crate::MonitorError;
use std::path::{Path, PathBuf};

use plotters::prelude::*;

/// One kind of bar in the Gantt chart.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Span {
    /// Moving (air move, approach, retract).
    Move,
    /// Welding (at the joint).
    Weld,
    /// Waiting for another robot or held.
    Wait,
    /// Stopped or lost.
    Stopped,
}

/// One event as the report reads it.
#[derive(Clone, Debug, PartialEq)]
pub struct Ev {
    /// Sequence number.
    pub seq: u64,
    /// Cell time (s).
    pub t: f64,
    /// `violation`, `wait_start`, …
    pub kind: String,
    /// Robot id (or empty).
    pub robot: String,
    /// The other party (robot id, `workpiece`, or empty).
    pub other: String,
    /// Distance or clearance (m), NaN when none.
    pub value: f64,
}

/// What a run left behind, read back.
#[derive(Clone, Debug, Default)]
pub struct RunData {
    /// Robot ids, in the order first seen.
    pub robots: Vec<String>,
    /// Robot–robot clearance over cell time (s, m).
    pub clearance: Vec<(f64, f64)>,
    /// d_safe (m).
    pub d_safe: f64,
    /// Every event.
    pub events: Vec<Ev>,
    /// Gantt bars: robot index, kind, start, end (s).
    pub spans: Vec<(usize, Span, f64, f64)>,
    /// The clearance curve is complete (MCAP) rather than known at events only.
    pub continuous: bool,
    /// Cell times at which a replanned plan came in force (the Gantt marks each).
    pub replans: Vec<f64>,
}

fn num(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

/// An event of the log, as the report reads it.
fn ev_of_record(r: &LogRecord) -> Ev {
    let (other, value) = match &r.event {
        LogEvent::Violation { other, distance_m, .. } => (other.clone(), *distance_m),
        LogEvent::ViolationEnd { other, min_distance_m, .. } => (other.clone(), *min_distance_m),
        LogEvent::WaitStart { for_robot, clearance_m, .. } => {
            (for_robot.clone(), clearance_m.unwrap_or(f64::NAN))
        }
        _ => (String::new(), f64::NAN),
    };
    Ev {
        seq: r.seq,
        t: r.event.t(),
        kind: r.event.name().to_string(),
        robot: r.event.robot().unwrap_or("").to_string(),
        other,
        value,
    }
}

/// An event of an MCAP recording (the recorder's JSON of the event sample).
fn ev_of(v: &serde_json::Value) -> Ev {
    let s = |k: &str| v.get(k).and_then(|x| x.as_str()).unwrap_or("").to_string();
    let value = ["distance_m", "clearance_m", "min_distance_m", "value_m"]
        .iter()
        .map(|k| v.get(*k).map_or(f64::NAN, num))
        .find(|x| x.is_finite())
        .unwrap_or(f64::NAN);
    Ev {
        seq: v.get("seq").and_then(|x| x.as_u64()).unwrap_or(0),
        t: v.get("t").or_else(|| v.get("t_s")).map_or(f64::NAN, num),
        kind: s("event"),
        robot: s("robot"),
        other: v
            .get("other")
            .or_else(|| v.get("for"))
            .and_then(|x| x.as_str())
            .unwrap_or("")
            .to_string(),
        value,
    }
}

impl RunData {
    fn robot(&mut self, id: &str) -> usize {
        if let Some(k) = self.robots.iter().position(|r| r == id) {
            return k;
        }
        self.robots.push(id.to_string());
        self.robots.len() - 1
    }

    /// Reads an event log (JSON lines). `weld_time`: the cell's weld dwell, for the Gantt bars.
    pub fn from_events(
        text: &str,
        path: &Path,
        d_safe: f64,
        weld_time: f64,
    ) -> Result<RunData, MonitorError> {
        let mut d = RunData { d_safe, ..RunData::default() };
        for (i, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let r: LogRecord = serde_json::from_str(line).map_err(|e| {
                MonitorError::malformed(path, format!("line {}: not an event: {e}", i + 1))
            })?;
            let e = ev_of_record(&r);
            if !e.t.is_finite() {
                return Err(MonitorError::malformed(
                    path,
                    format!("line {}: no time \"t\"", i + 1),
                ));
            }
            d.events.push(e);
        }
        let end = d.events.iter().map(|e| e.t).fold(0.0, f64::max);
        let mut first: Vec<Option<f64>> = Vec::new();
        let mut busy: Vec<Vec<(Span, f64, f64)>> = Vec::new();
        let mut wait_open: Vec<Option<f64>> = Vec::new();
        let evs = d.events.clone();
        for e in &evs {
            if e.robot.is_empty() {
                continue;
            }
            let k = d.robot(&e.robot);
            if first.len() <= k {
                first.resize(k + 1, None);
                busy.resize(k + 1, Vec::new());
                wait_open.resize(k + 1, None);
            }
            first[k].get_or_insert(e.t);
            match e.kind.as_str() {
                "weld_done" => busy[k].push((Span::Weld, e.t - weld_time, e.t)),
                "wait_start" => {
                    wait_open[k].get_or_insert(e.t);
                    if e.value.is_finite() {
                        d.clearance.push((e.t, e.value));
                    }
                }
                "wait_end" => {
                    if let Some(t0) = wait_open[k].take() {
                        busy[k].push((Span::Wait, t0, e.t));
                    }
                }
                "violation" if e.other != "workpiece" && e.value.is_finite() => {
                    d.clearance.push((e.t, e.value))
                }
                "agent_lost" => busy[k].push((Span::Stopped, e.t, e.t)),
                // Out of the cell for the rest of the run.
                "robot_out" => busy[k].push((Span::Stopped, e.t, end)),
                _ => {}
            }
        }
        for k in 0..busy.len() {
            if let Some(t0) = wait_open[k] {
                busy[k].push((Span::Wait, t0, end));
            }
            busy[k].sort_by(|a, b| a.1.total_cmp(&b.1));
            // Moves fill the gaps between the robot's first event and its last weld.
            let last = busy[k].iter().map(|b| b.2).fold(f64::NAN, f64::max);
            let mut t = first[k].unwrap_or(0.0);
            for &(s, a, b) in &busy[k] {
                if a > t {
                    d.spans.push((k, Span::Move, t, a));
                }
                d.spans.push((k, s, a, b));
                t = t.max(b);
            }
            if last.is_finite() && t < last {
                d.spans.push((k, Span::Move, t, last));
            }
        }
        d.clearance.sort_by(|a, b| a.0.total_cmp(&b.0));
        d.replans = d.events.iter().filter(|e| e.kind == "replanned").map(|e| e.t).collect();
        Ok(d)
    }

    /// Reads an MCAP recording of `weldcell monitor --record` / `weldcell run --record`.
    pub fn from_mcap(bytes: &[u8], path: &Path) -> Result<RunData, MonitorError> {
        let mut d = RunData { continuous: true, ..RunData::default() };
        let mut last: Vec<Option<(Span, f64)>> = Vec::new();
        let stream = mcap::MessageStream::new(bytes)
            .map_err(|e| MonitorError::malformed(path, format!("not an MCAP file: {e}")))?;
        let mut t_end = 0.0f64;
        for m in stream {
            let m = m.map_err(|e| MonitorError::malformed(path, format!("corrupt MCAP: {e}")))?;
            let topic = m.channel.topic.as_str();
            if topic != "/weldcell/status" && topic != "/weldcell/events" {
                continue;
            }
            let v: serde_json::Value = serde_json::from_slice(&m.data).map_err(|e| {
                MonitorError::malformed(
                    path,
                    format!("{topic} message {}: not JSON: {e}", m.sequence),
                )
            })?;
            if topic == "/weldcell/events" {
                d.events.push(ev_of(&v));
                continue;
            }
            let t = num(&v["t_s"]);
            t_end = t_end.max(t);
            d.d_safe = num(&v["d_safe_m"]);
            let c = num(&v["robot_clearance_m"]);
            if c.is_finite() {
                d.clearance.push((t, c));
            }
            for r in v["robots"].as_array().into_iter().flatten() {
                let k = d.robot(r["id"].as_str().unwrap_or("?"));
                if last.len() <= k {
                    last.resize(k + 1, None);
                }
                let s = match r["state"].as_str().unwrap_or("") {
                    "moving" => Some(Span::Move),
                    "at joint" => Some(Span::Weld),
                    "waiting" | "held" => Some(Span::Wait),
                    "stopped" | "lost" => Some(Span::Stopped),
                    _ => None,
                };
                match (last[k], s) {
                    (Some((a, t0)), b) if Some(a) != b => {
                        d.spans.push((k, a, t0, t));
                        last[k] = b.map(|b| (b, t));
                    }
                    (None, Some(b)) => last[k] = Some((b, t)),
                    _ => {}
                }
            }
        }
        for (k, l) in last.iter().enumerate() {
            if let Some((a, t0)) = l {
                d.spans.push((k, *a, *t0, t_end));
            }
        }
        d.events.sort_by_key(|e| e.seq);
        d.replans = d.events.iter().filter(|e| e.kind == "replanned").map(|e| e.t).collect();
        Ok(d)
    }

    /// The summary as JSON.
    pub fn summary(&self) -> serde_json::Value {
        let count = |k: &str| self.events.iter().filter(|e| e.kind == k).count();
        let welds: serde_json::Map<String, serde_json::Value> = self
            .robots
            .iter()
            .map(|r| {
                let n =
                    self.events.iter().filter(|e| e.kind == "weld_done" && &e.robot == r).count();
                (r.clone(), n.into())
            })
            .collect();
        let end = self.events.iter().find(|e| e.kind == "end").map(|e| e.t);
        let min = self.clearance.iter().map(|c| c.1).fold(f64::INFINITY, f64::min);
        serde_json::json!({
            "cell_time_s": end.unwrap_or_else(|| self.events.iter().map(|e| e.t).fold(0.0, f64::max)),
            "ended": end.is_some(),
            "events": self.events.len(),
            "violations": count("violation"),
            "waits": count("wait_start"),
            "agents_lost": count("agent_lost"),
            "deadlocks": count("deadlock"),
            "robots_out": self.events.iter().filter(|e| e.kind == "robot_out").map(|e| e.robot.clone()).collect::<Vec<_>>(),
            "replans": count("replanned"),
            "welds": welds,
            "min_robot_clearance_m": if min.is_finite() { serde_json::json!(min) } else { serde_json::Value::Null },
            "clearance_known": if self.continuous { "continuous" } else { "at events only" },
        })
    }

    /// The clearance plot (SVG).
    pub fn clearance_svg(&self) -> Result<String, MonitorError> {
        let mut s = String::new();
        {
            let root = SVGBackend::with_string(&mut s, (1000, 480)).into_drawing_area();
            let e = |x: &dyn std::fmt::Display| MonitorError::Plot(x.to_string());
            root.fill(&WHITE).map_err(|x| e(&x))?;
            let t_max = self
                .events
                .iter()
                .map(|e| e.t)
                .chain(self.clearance.iter().map(|c| c.0))
                .fold(1.0, f64::max);
            let y_max = self
                .clearance
                .iter()
                .map(|c| c.1)
                .filter(|v| v.is_finite())
                .fold(self.d_safe * 3.0, f64::max)
                .min(3.0);
            let mut chart = ChartBuilder::on(&root)
                .caption(
                    format!(
                        "robot–robot clearance ({}) with d_safe, waits and violations",
                        if self.continuous { "coordinator status" } else { "at events" }
                    ),
                    ("sans-serif", 18),
                )
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(60)
                .build_cartesian_2d(0.0..t_max, 0.0..y_max)
                .map_err(|x| e(&x))?;
            chart
                .configure_mesh()
                .x_desc("cell time (s)")
                .y_desc("clearance (m)")
                .draw()
                .map_err(|x| e(&x))?;
            // Waits as shaded bands.
            for &(_, sp, a, b) in &self.spans {
                if sp == Span::Wait && b > a {
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            [(a, 0.0), (b, y_max)],
                            RGBColor(250, 200, 60).mix(0.25).filled(),
                        )))
                        .map_err(|x| e(&x))?;
                }
            }
            if self.continuous {
                chart
                    .draw_series(LineSeries::new(
                        self.clearance.iter().copied(),
                        &RGBColor(30, 60, 200),
                    ))
                    .map_err(|x| e(&x))?
                    .label("robot–robot clearance")
                    .legend(|(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], RGBColor(30, 60, 200))
                    });
            } else {
                chart
                    .draw_series(
                        self.clearance
                            .iter()
                            .map(|&(t, c)| Circle::new((t, c), 3, RGBColor(30, 60, 200).filled())),
                    )
                    .map_err(|x| e(&x))?
                    .label("clearance at an event")
                    .legend(|(x, y)| Circle::new((x + 10, y), 3, RGBColor(30, 60, 200).filled()));
            }
            chart
                .draw_series(LineSeries::new(
                    [(0.0, self.d_safe), (t_max, self.d_safe)],
                    RED.stroke_width(2),
                ))
                .map_err(|x| e(&x))?
                .label("d_safe")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
            let viol: Vec<(f64, f64)> = self
                .events
                .iter()
                .filter(|e| e.kind == "violation")
                .map(|e| (e.t, if e.value.is_finite() { e.value } else { self.d_safe }))
                .collect();
            chart
                .draw_series(viol.iter().map(|&(t, v)| Cross::new((t, v), 6, RED.stroke_width(2))))
                .map_err(|x| e(&x))?
                .label(format!("violation ({})", viol.len()))
                .legend(|(x, y)| Cross::new((x + 10, y), 5, RED));
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(|x| e(&x))?;
            root.present().map_err(|x| e(&x))?;
        }
        Ok(s)
    }

    /// The Gantt chart (SVG): one row per robot.
    pub fn gantt_svg(&self) -> Result<String, MonitorError> {
        let mut s = String::new();
        {
            let n = self.robots.len().max(1);
            let root =
                SVGBackend::with_string(&mut s, (1000, 120 + 60 * n as u32)).into_drawing_area();
            let e = |x: &dyn std::fmt::Display| MonitorError::Plot(x.to_string());
            root.fill(&WHITE).map_err(|x| e(&x))?;
            let t_max = self.spans.iter().map(|s| s.3).fold(1.0, f64::max);
            let names = self.robots.clone();
            let mut chart = ChartBuilder::on(&root)
                .caption(
                    if self.replans.is_empty() {
                        "moves (blue), welds (green), waits (amber), stopped (red)"
                    } else {
                        "moves (blue), welds (green), waits (amber), stopped or out (red), replanned (purple)"
                    },
                    ("sans-serif", 18),
                )
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(60)
                .build_cartesian_2d(0.0..t_max, 0.0..n as f64)
                .map_err(|x| e(&x))?;
            chart
                .configure_mesh()
                .x_desc("cell time (s)")
                .y_labels(n * 2 + 1)
                .y_label_formatter(&|y| {
                    let k = (*y - 0.5).round();
                    if (y - 0.5 - k).abs() < 1e-6 && k >= 0.0 {
                        names.get(k as usize).cloned().unwrap_or_default()
                    } else {
                        String::new()
                    }
                })
                .disable_y_mesh()
                .draw()
                .map_err(|x| e(&x))?;
            for &(k, sp, a, b) in &self.spans {
                let c = match sp {
                    Span::Move => RGBColor(70, 110, 210),
                    Span::Weld => RGBColor(30, 160, 60),
                    Span::Wait => RGBColor(240, 170, 30),
                    Span::Stopped => RGBColor(210, 40, 40),
                };
                let b = if b - a < t_max * 1e-3 { a + t_max * 1e-3 } else { b };
                let y = k as f64;
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(a, y + 0.15), (b, y + 0.85)],
                        c.filled(),
                    )))
                    .map_err(|x| e(&x))?;
            }
            for &t in &self.replans {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(t, 0.0), (t, n as f64)],
                        RGBColor(140, 60, 200).stroke_width(3),
                    )))
                    .map_err(|x| e(&x))?;
            }
            root.present().map_err(|x| e(&x))?;
        }
        Ok(s)
    }
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), MonitorError> {
    let tmp = path.with_extension("svg.part");
    std::fs::write(&tmp, bytes).map_err(MonitorError::io(&tmp))?;
    std::fs::rename(&tmp, path).map_err(MonitorError::io(path))?;
    Ok(())
}

/// Reads `input` (an event log or an MCAP file), writes `<stem>-clearance.svg` and
/// `<stem>-gantt.svg` into `out` (default: next to the input) and returns the summary with
/// the paths written.
pub fn report(
    input: &Path,
    out: Option<&Path>,
    d_safe: f64,
    weld_time: f64,
) -> Result<serde_json::Value, MonitorError> {
    let bytes = std::fs::read(input).map_err(MonitorError::io(input))?;
    let data = if bytes.starts_with(b"\x89MCAP") {
        RunData::from_mcap(&bytes, input)?
    } else {
        let text = std::str::from_utf8(&bytes).map_err(|_| {
            MonitorError::malformed(input, "neither an MCAP file nor a UTF-8 event log")
        })?;
        RunData::from_events(text, input, d_safe, weld_time)?
    };
    if data.events.is_empty() {
        return Err(MonitorError::malformed(input, "no events in it"));
    }
    let dir: PathBuf = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| input.parent().map_or_else(|| PathBuf::from("."), Path::to_path_buf));
    std::fs::create_dir_all(&dir).map_err(MonitorError::io(&dir))?;
    let stem = input.file_stem().map_or_else(|| "run".into(), |s| s.to_string_lossy().to_string());
    let clearance = dir.join(format!("{stem}-clearance.svg"));
    let gantt = dir.join(format!("{stem}-gantt.svg"));
    let c = data.clearance_svg()?;
    let g = data.gantt_svg()?;
    write_atomic(&clearance, c.as_bytes())?;
    write_atomic(&gantt, g.as_bytes())?;
    let mut s = data.summary();
    s["clearance_plot"] = clearance.display().to_string().into();
    s["gantt_chart"] = gantt.display().to_string().into();
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_robot_out_is_red_to_the_end_and_the_replan_is_marked() {
        let log = [
            r#"{"event":"weld_done","t":1.0,"robot":"r1","welds":1,"seq":1,"wall_ns":1}"#,
            r#"{"event":"weld_done","t":1.5,"robot":"r2","welds":1,"seq":2,"wall_ns":2}"#,
            r#"{"event":"agent_lost","t":2.0,"robot":"r1","seq":3,"wall_ns":3}"#,
            r#"{"event":"robot_out","t":2.0,"robot":"r1","why":"lost","q":[0,0,0,0,0,0],"version":2,"seq":4,"wall_ns":4}"#,
            r#"{"event":"replanned","t":2.6,"version":2,"reason":"r1 lost at 2.00 s","took_s":0.6,"welds":{"r1":0,"r2":3},"left_out":[],"seq":5,"wall_ns":5}"#,
            r#"{"event":"weld_done","t":4.0,"robot":"r2","welds":2,"seq":6,"wall_ns":6}"#,
            r#"{"event":"end","t":5.0,"interrupted":false,"failed":false,"seq":7,"wall_ns":7}"#,
        ]
        .join("\n");
        let d = RunData::from_events(&log, Path::new("events.jsonl"), 0.15, 0.5).unwrap();
        assert_eq!(d.replans, vec![2.6]);
        let r1 = d.robots.iter().position(|r| r == "r1").unwrap();
        assert!(
            d.spans
                .iter()
                .any(|&(k, s, a, b)| k == r1 && s == Span::Stopped && a == 2.0 && b == 5.0),
            "{:?}",
            d.spans
        );
        let s = d.summary();
        assert_eq!(s["replans"], 1);
        assert_eq!(s["robots_out"], serde_json::json!(["r1"]));
        assert!(d.gantt_svg().unwrap().contains("replanned (purple)"));
    }
}
