//! The live terminal dashboard (ratatui): every robot's state and weld progress, the gun–gun
//! and robot–robot clearance against d_safe (gauges and a sparkline), each robot's clearance
//! to the workpiece against d_ws (a gauge each), the live counts and the latest events.
//! Redraws at 10 Hz from the newest samples, and at once when an event arrives (a violation
//! is on screen as soon as it is received, not up to a frame later); counts come from the
//! coordinator, so dropped frames lose nothing.

use std::time::{Duration, Instant};

use ratatui::crossterm::event::{self, Event, KeyCode, KeyModifiers};
use ratatui::layout::{Constraint, Layout};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::Line;
use ratatui::widgets::{
    Block, Borders, Gauge, LineGauge, List, ListItem, Paragraph, Row, Sparkline, Table,
};
use weldcell_proto::status::{ENDED, INTERRUPTED, RobotState};

use crate::source::Source;
use crate::view::View;

/// Runs the dashboard until `q`, Esc or Ctrl-C. `feed` receives every sample too (recording).
pub fn run(
    src: &Source,
    view: &mut View,
    mut feed: impl FnMut(u64, &crate::source::Msg),
) -> Result<(), crate::MonitorError> {
    let mut term = ratatui::init();
    let res = (|| -> Result<(), crate::MonitorError> {
        let mut buf = Vec::new();
        let mut corrupt = 0;
        let mut last_draw: Option<Instant> = None;
        loop {
            buf.clear();
            src.poll(&mut buf, &mut corrupt)?;
            view.corrupt = corrupt;
            let mut news = false;
            for (at, m) in &buf {
                view.take(*at, m);
                feed(*at, m);
                news |= matches!(m, crate::source::Msg::Event(_));
            }
            if news || last_draw.is_none_or(|t| t.elapsed() >= Duration::from_millis(100)) {
                last_draw = Some(Instant::now());
                term.draw(|f| draw(f, view))?;
            }
            if event::poll(Duration::from_millis(5))?
                && let Event::Key(k) = event::read()?
                && (matches!(k.code, KeyCode::Char('q') | KeyCode::Esc)
                    || (k.code == KeyCode::Char('c')
                        && k.modifiers.contains(KeyModifiers::CONTROL)))
            {
                return Ok(());
            }
        }
    })();
    ratatui::restore();
    res
}

fn state_style(s: RobotState) -> Style {
    match s {
        RobotState::Moving | RobotState::AtJoint => Style::default().fg(Color::Green),
        RobotState::Waiting | RobotState::Held => Style::default().fg(Color::Yellow),
        RobotState::Stopped | RobotState::Lost => Style::default().fg(Color::Red),
        RobotState::Done => Style::default().fg(Color::Cyan),
        RobotState::Idle => Style::default(),
    }
}

/// The colour of a clearance `d` against its `limit` and hold `margin`.
fn clearance_color(d: f64, limit: f64, margin: f64) -> Color {
    if d < limit {
        Color::Red
    } else if d < margin {
        Color::Yellow
    } else {
        Color::Green
    }
}

/// A gauge of clearance `d` (m) on a scale of `full` (m); NaN or infinite reads as clear.
fn clearance_gauge<'a>(title: String, d: f64, full: f64, color: Color, label: String) -> Gauge<'a> {
    let ratio = if d.is_finite() { (d / full).clamp(0.0, 1.0) } else { 1.0 };
    Gauge::default()
        .block(Block::default().borders(Borders::ALL).title(title))
        .gauge_style(Style::default().fg(color))
        .ratio(ratio)
        .label(label)
}

/// Metres as millimetres, or "-" when unknown (beyond the range the coordinator computes).
fn mm(d: f64) -> String {
    if d.is_finite() { format!("{:.1} mm", d * 1e3) } else { "-".into() }
}

/// Draws the dashboard of `v` into `f`.
pub fn draw(f: &mut ratatui::Frame, v: &View) {
    let n = v.status.map_or(v.ids.len(), |s| s.n_robots as usize);
    let [title, table, guns, robots, workpiece, spark, counts, events] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Length(2 + n as u16 + 1),
        Constraint::Length(3),
        Constraint::Length(3),
        Constraint::Length(2 + n as u16),
        Constraint::Length(5),
        Constraint::Length(1),
        Constraint::Min(3),
    ])
    .areas(f.area());
    let Some(s) = &v.status else {
        f.render_widget(
            Paragraph::new(format!(
                "weldcell monitor — cell {}: waiting for the coordinator… (q quits)",
                v.cell
            )),
            title,
        );
        return;
    };
    let phase = if s.flags & INTERRUPTED != 0 {
        "INTERRUPTED"
    } else if s.flags & ENDED != 0 {
        "ENDED"
    } else {
        "running"
    };
    f.render_widget(
        Paragraph::new(format!(
            "weldcell monitor — cell {} — t = {:.2} s — {phase} (q quits)",
            v.cell,
            s.t_ns as f64 * 1e-9
        ))
        .style(Style::default().add_modifier(Modifier::BOLD)),
        title,
    );
    let rows: Vec<Row> = (0..n)
        .map(|r| {
            let x = &s.robots[r];
            let st = RobotState::from_u8(x.state).unwrap_or(RobotState::Idle);
            // A robot out of the cell (its `robot_out` event) says so, in red.
            let style = if v.out_reason(r).is_some() {
                Style::default().fg(Color::Red).add_modifier(Modifier::BOLD)
            } else {
                state_style(st)
            };
            Row::new(vec![
                v.ids.get(r).cloned().unwrap_or_default(),
                v.state_name(r),
                format!("{}/{}", x.welds, x.tasks),
                format!("{:.0} %", x.speed * 100.0),
                mm(x.workpiece_clearance),
                format!("{:.1} s", x.remaining),
            ])
            .style(style)
        })
        .collect();
    f.render_widget(
        Table::new(
            rows,
            [
                Constraint::Length(8),
                Constraint::Length(14),
                Constraint::Length(8),
                Constraint::Length(7),
                Constraint::Length(12),
                Constraint::Length(10),
            ],
        )
        .header(Row::new(vec!["robot", "state", "welds", "speed", "workpiece", "left"]))
        .block(Block::default().borders(Borders::ALL).title("robots")),
        table,
    );
    let full = (s.margin * 2.0).max(s.d_safe * 2.0);
    for (area, name, d, min) in [
        (guns, "gun–gun", s.gun_clearance, s.min_gun_clearance),
        (robots, "robot–robot", s.robot_clearance, s.min_robot_clearance),
    ] {
        f.render_widget(
            clearance_gauge(
                format!("{name} clearance (d_safe {:.3} m)", s.d_safe),
                d,
                full,
                clearance_color(d, s.d_safe, s.margin),
                format!(
                    "{d:.3} m (d_safe {:.3}, margin {:.3}; smallest {min:.3})",
                    s.d_safe, s.margin
                ),
            ),
            area,
        );
    }
    // Each robot's gun and arm to the workpiece against d_ws (air moves; at a joint the torch
    // touches the part by design and the coordinator reports no clearance).
    let block = Block::default()
        .borders(Borders::ALL)
        .title(format!("gun/arm–workpiece clearance (d_ws {:.1} mm)", v.d_ws * 1e3));
    let inner = block.inner(workpiece);
    f.render_widget(block, workpiece);
    let lines = Layout::vertical(vec![Constraint::Length(1); n]).split(inner);
    for (r, area) in lines.iter().enumerate() {
        let d = s.robots[r].workpiece_clearance;
        let color = clearance_color(d, v.d_ws, 2.0 * v.d_ws);
        let ratio = if d.is_finite() { (d / (6.0 * v.d_ws)).clamp(0.0, 1.0) } else { 1.0 };
        f.render_widget(
            LineGauge::default()
                .filled_style(Style::default().fg(color))
                .ratio(ratio)
                .label(format!("{:<6} {:>9}", v.ids.get(r).cloned().unwrap_or_default(), mm(d))),
            *area,
        );
    }
    let hist: Vec<u64> = v
        .gun_history
        .iter()
        .map(|x| if x.is_finite() { (x * 1000.0).min(2000.0) as u64 } else { 0 })
        .collect();
    f.render_widget(
        Sparkline::default()
            .block(
                Block::default().borders(Borders::ALL).title(format!(
                    "gun–gun clearance history (mm; d_safe {:.0} mm)",
                    s.d_safe * 1e3
                )),
            )
            .data(&hist)
            .style(Style::default().fg(Color::Cyan)),
        spark,
    );
    f.render_widget(
        Paragraph::new(Line::from(format!(
            "violations {}   waits {}   events {}   rejected {}   corrupt {}   poses {}",
            s.violations,
            s.waits,
            s.events,
            s.rejected,
            s.corrupt + v.corrupt,
            s.poses
        ))),
        counts,
    );
    let items: Vec<ListItem> =
        v.events.iter().rev().map(|(_, e)| ListItem::new(v.event_line(e))).collect();
    f.render_widget(
        List::new(items).block(Block::default().borders(Borders::ALL).title("events")),
        events,
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;
    use weldcell_proto::status::{EventKind, EventSample, RobotStatus, StatusSample};

    use crate::source::Msg;

    /// The screen as lines of text, and its buffer (for colours).
    fn render(v: &View) -> (Vec<String>, ratatui::buffer::Buffer) {
        let mut term = Terminal::new(TestBackend::new(110, 40)).unwrap();
        term.draw(|f| draw(f, v)).unwrap();
        let buf = term.backend().buffer().clone();
        let lines = (0..buf.area.height)
            .map(|y| (0..buf.area.width).map(|x| buf[(x, y)].symbol()).collect::<String>())
            .collect();
        (lines, buf)
    }

    fn status(seq: u64, gun: f64, robot: f64, wp: [f64; 2], violations: u64) -> StatusSample {
        let mut robots = [RobotStatus::default(); weldcell_proto::status::MAX_ROBOTS];
        for (r, x) in robots.iter_mut().take(2).enumerate() {
            x.state = [RobotState::Moving, RobotState::Waiting][r] as u8;
            x.welds = [3, 7][r];
            x.tasks = [18, 13][r];
            x.speed = 1.0;
            x.workpiece_clearance = wp[r];
        }
        StatusSample {
            n_robots: 2,
            session: 9,
            seq,
            t_ns: 4_000_000_000,
            violations,
            waits: 2,
            events: 3,
            robot_clearance: robot,
            gun_clearance: gun,
            min_robot_clearance: robot,
            min_gun_clearance: gun,
            d_safe: 0.15,
            margin: 0.25,
            robots,
            ..StatusSample::default()
        }
        .sealed()
    }

    fn color_of(lines: &[String], buf: &ratatui::buffer::Buffer, needle: &str) -> Color {
        let y = lines.iter().position(|l| l.contains(needle)).unwrap_or_else(|| {
            panic!("no line with {needle:?}:\n{}", lines.join("\n"));
        });
        // The gauge's filled part starts at the block's inner left edge.
        buf[(1, y as u16)].style().fg.unwrap_or(Color::Reset)
    }

    #[test]
    fn the_dashboard_shows_states_welds_both_clearances_the_counts_and_a_violation() {
        let mut v = View::new("demo", vec!["r1".into(), "r2".into()], 0.01);
        v.take(1, &Msg::Status(status(1, 0.42, 0.40, [0.030, f64::INFINITY], 0)));
        let (lines, buf) = render(&v);
        let text = lines.join("\n");
        for want in [
            "cell demo",
            "moving",
            "waiting",
            "3/18",
            "7/13",
            "30.0 mm",
            "gun–gun clearance (d_safe 0.150 m)",
            "0.420 m",
            "robot–robot clearance",
            "0.400 m",
            "gun/arm–workpiece clearance (d_ws 10.0 mm)",
            "violations 0",
        ] {
            assert!(text.contains(want), "{want:?} not on screen:\n{text}");
        }
        assert_eq!(color_of(&lines, &buf, "0.420 m (d_safe"), Color::Green);
        // The guns close in under d_safe; one violation event arrives.
        v.take(2, &Msg::Status(status(2, 0.12, 0.11, [0.004, 0.05], 1)));
        let e = EventSample {
            event: EventKind::Violation as u8,
            robot: 0,
            other: 1,
            session: 9,
            seq: 4,
            t_ns: 4_100_000_000,
            value: 0.11,
            limit: 0.15,
            count: 1,
            ..EventSample::default()
        }
        .sealed();
        v.take(3, &Msg::Event(e));
        let (lines, buf) = render(&v);
        let text = lines.join("\n");
        assert!(text.contains("violations 1"), "{text}");
        assert!(
            text.contains("violation") && text.contains("r1 – r2: 0.110 m < 0.150 m"),
            "{text}"
        );
        assert_eq!(color_of(&lines, &buf, "0.120 m (d_safe"), Color::Red, "gun–gun under d_safe");
        // r1's gun at 4 mm from the part is under d_ws = 10 mm: red; r2's 50 mm is clear.
        let gauge = |id: &str, d: &str| {
            lines.iter().position(|l| l.contains(id) && l.contains(d) && l.contains('─')).unwrap()
        };
        let y = gauge("r1", "4.0 mm");
        let red = (0..buf.area.width).any(|x| buf[(x, y as u16)].style().fg == Some(Color::Red));
        assert!(red, "r1's workpiece gauge is red:\n{text}");
        let y = gauge("r2", "50.0 mm");
        let red = (0..buf.area.width).any(|x| buf[(x, y as u16)].style().fg == Some(Color::Red));
        assert!(!red, "r2's workpiece gauge is not red:\n{text}");
    }

    #[test]
    fn the_once_snapshot_text_names_both_robots_the_clearances_and_the_counts() {
        let mut v = View::new("demo", vec!["r1".into(), "r2".into()], 0.01);
        assert!(v.text().contains("cell demo: no status received"));
        v.take(1, &Msg::Status(status(1, 0.12, 0.11, [0.004, f64::INFINITY], 1)));
        let t = v.text();
        for want in [
            "cell demo — coordinator session id 0000000000000009, t = 4.00 s, running",
            "r1       moving           3/18",
            "r2       waiting          7/13",
            "0.0040 m",
            "clearance robot–robot 0.110 m, gun–gun 0.120 m (d_safe 0.150 m",
            "violations 1, waits 2, events 3",
        ] {
            assert!(t.contains(want), "{want:?} not in:\n{t}");
        }
        let j = v.json();
        assert_eq!(j["violations"], 1);
        assert_eq!(j["robots"][1]["workpiece_clearance_m"], serde_json::Value::Null);
    }

    /// A robot out (its `robot_out` event) shows as out on its row, in red, in the snapshot
    /// text and JSON; the replan's events are listed with their versions.
    #[test]
    fn a_robot_out_shows_on_its_row_and_the_replan_in_the_events() {
        use weldcell_proto::status::{NONE, OutReason};
        let mut v = View::new("demo", vec!["r1".into(), "r2".into()], 0.01);
        v.take(1, &Msg::Status(status(1, 0.42, 0.40, [0.030, 0.05], 0)));
        let ev = |seq: u64, event: EventKind, robot: u8, other: u8, value: f64, count: u64| {
            EventSample {
                event: event as u8,
                robot,
                other,
                session: 9,
                seq,
                t_ns: 4_200_000_000,
                value,
                limit: 0.25,
                count,
                ..EventSample::default()
            }
            .sealed()
        };
        v.take(2, &Msg::Event(ev(1, EventKind::RobotOut, 0, OutReason::Retired as u8, 0.0, 2)));
        v.take(3, &Msg::Event(ev(2, EventKind::Replanned, NONE, 6, 0.61, 2)));
        let (lines, buf) = render(&v);
        let text = lines.join("\n");
        for want in [
            "out (retired)",
            "robot_out        r1 out (retired), plan v2",
            "replanned        plan v2 in force: 6 welds moved, 0.61 s (planner 0.25 s)",
        ] {
            assert!(text.contains(want), "{want:?} not on screen:\n{text}");
        }
        let y = lines.iter().position(|l| l.contains("out (retired)")).unwrap();
        let x = lines[y].find("r1").unwrap();
        assert_eq!(buf[(x as u16, y as u16)].style().fg, Some(Color::Red), "{text}");
        assert!(lines[y + 1].contains("waiting"), "r2 is not out:\n{text}");
        let t = v.text();
        assert!(t.contains("r1       out (retired)    3/18"), "{t}");
        let j = v.json();
        assert_eq!(j["robots"][0]["out"], "retired");
        assert_eq!(j["robots"][0]["state"], "moving", "the coordinator's state, unchanged");
        assert_eq!(j["robots"][1]["out"], serde_json::Value::Null);
        let last = j["last_events"].as_array().unwrap();
        assert!(last[1].as_str().unwrap().contains("plan v2 in force"), "{j}");
        // Another coordinator session: its robots out are its own.
        let mut next = status(1, 0.42, 0.40, [0.030, 0.05], 0);
        next.session = 10;
        v.take(4, &Msg::Status(next.sealed()));
        assert_eq!(v.state_name(0), "moving");
    }

    #[test]
    fn before_the_first_status_the_dashboard_says_it_is_waiting() {
        let v = View::new("demo", vec!["r1".into(), "r2".into()], 0.01);
        let (lines, _) = render(&v);
        assert!(lines[0].contains("waiting for the coordinator"), "{}", lines[0]);
    }
}
