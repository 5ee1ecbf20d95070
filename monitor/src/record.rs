//! Foxglove: the live WebSocket view and the MCAP recording, fed the same channels.
//!
//! Channels (JSON with a JSON schema unless noted; log time = receipt here, Unix ns):
//! - `/weldcell/status` — clearances (robot–robot, gun–gun, d_safe, margin, each robot's
//!   workpiece clearance), counters and robot states: plottable, e.g.
//!   `/weldcell/status.robot_clearance_m`.
//! - `/weldcell/events` — every cell event, with its sequence number; a robot out and a
//!   replan also by name: `version`, and `why` (`robot_out`, `replan_failed`) or `moved`,
//!   `took_s` and `planner_s` (`replanned`).
//! - `/weldcell/robot/<id>/pose` — every pose: session, sequence number, the agent's clock,
//!   joint angles, state, welds.
//! - `/scene` (foxglove.SceneUpdate) — robot capsules (a gun turns red inside the hold margin of
//!   the other robot or under d_ws from the part), the workpiece mesh and the planned TCP paths; `/tf` (foxglove.FrameTransforms) — every
//!   link frame. Both at most every [`SCENE_PERIOD`].

use crate::MonitorError;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use foxglove::messages::{
    Color, CylinderPrimitive, FrameTransform, FrameTransforms, LinePrimitive, Point3, Pose,
    Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, TriangleListPrimitive,
    Vector3,
};
use foxglove::{Channel, Context, McapWriter, RawChannel, Schema, WebSocketServer};
use nalgebra::{UnitQuaternion, Vector3 as V3};
use weldcell_model::Cell;
use weldcell_model::kinematics::Joints;
use weldcell_model::robot::PosedRobot;
use weldcell_proto::status::{EventKind, NONE, OutReason, ReplanFailure, RobotState};

use crate::source::Msg;

/// The 3-D scene is refreshed at most this often (wall clock).
pub const SCENE_PERIOD: Duration = Duration::from_millis(50);
/// The static parts (workpiece, planned paths) are re-sent this often for late viewers.
pub const STATIC_PERIOD: Duration = Duration::from_secs(2);

const STATUS_SCHEMA: &str = r#"{"type":"object","properties":{"t_s":{"type":"number"},"robot_clearance_m":{"type":["number","null"]},"gun_clearance_m":{"type":["number","null"]},"d_safe_m":{"type":"number"},"margin_m":{"type":["number","null"]},"min_robot_clearance_m":{"type":["number","null"]},"violations":{"type":"integer"},"waits":{"type":"integer"},"events":{"type":"integer"},"ended":{"type":"boolean"},"robots":{"type":"array","items":{"type":"object","properties":{"id":{"type":"string"},"state":{"type":"string"},"welds":{"type":"integer"},"speed":{"type":"number"},"workpiece_clearance_m":{"type":["number","null"]}}}}}}"#;
const EVENT_SCHEMA: &str = r#"{"type":"object","properties":{"seq":{"type":"integer"},"event":{"type":"string"},"robot":{"type":["string","null"]},"other":{"type":["string","null"]},"t_s":{"type":"number"},"value_m":{"type":["number","null"]},"limit_m":{"type":["number","null"]},"count":{"type":"integer"},"wall_ns":{"type":"integer"},"version":{"type":"integer"},"why":{"type":"string"},"moved":{"type":"integer"},"took_s":{"type":["number","null"]},"planner_s":{"type":["number","null"]}}}"#;
const POSE_SCHEMA: &str = r#"{"type":"object","properties":{"robot":{"type":"string"},"session":{"type":"integer"},"seq":{"type":"integer"},"t_s":{"type":"number"},"q":{"type":"array","items":{"type":"number"}},"state":{"type":"integer"},"welds":{"type":"integer"},"progress_s":{"type":"number"}}}"#;

/// Messages written, per channel topic.
pub type Counts = BTreeMap<String, u64>;

/// Where recorded and live data go.
pub struct Recorder<'a> {
    cell: &'a Cell,
    ctx: Arc<Context>,
    mcap: Option<(foxglove::McapWriterHandle<std::io::BufWriter<std::fs::File>>, PathBuf, PathBuf)>,
    ws: Option<foxglove::WebSocketServerHandle>,
    status: Arc<RawChannel>,
    events: Arc<RawChannel>,
    poses: Vec<Arc<RawChannel>>,
    scene: Channel<SceneUpdate>,
    tf: Channel<FrameTransforms>,
    paths: Vec<Vec<[f64; 3]>>,
    q: Vec<Option<Joints>>,
    /// Per robot: its gun is under its margin (drawn red).
    hot: Vec<bool>,
    last_scene: Option<Instant>,
    last_static: Option<Instant>,
    counts: Counts,
}

fn raw(
    ctx: &Arc<Context>,
    topic: &str,
    name: &str,
    schema: &'static str,
) -> Result<Arc<RawChannel>, MonitorError> {
    ctx.channel_builder(topic)
        .message_encoding("json")
        .schema(Schema::new(name, "jsonschema", schema.as_bytes()))
        .build_raw()
        .map_err(|e| MonitorError::Foxglove(format!("foxglove channel {topic}: {e}")))
}

impl<'a> Recorder<'a> {
    /// Records to `mcap` (written as `<file>.part`, renamed when closed) and/or serves a live
    /// Foxglove WebSocket on `ws` (`host:port`). `paths`: the planned TCP paths to show.
    pub fn new(
        cell: &'a Cell,
        mcap: Option<&Path>,
        ws: Option<&str>,
        paths: Vec<Vec<[f64; 3]>>,
    ) -> Result<Recorder<'a>, MonitorError> {
        let ctx = Context::new();
        let mcap = match mcap {
            Some(p) => {
                let part = p.with_extension("mcap.part");
                let _ = std::fs::remove_file(&part);
                let h = McapWriter::new()
                    .context(&ctx)
                    .create_new_buffered_file(&part)
                    .map_err(|e| MonitorError::Foxglove(format!("{}: {e}", part.display())))?;
                Some((h, part, p.to_path_buf()))
            }
            None => None,
        };
        let ws = match ws {
            Some(addr) => {
                let (host, port) = addr
                    .rsplit_once(':')
                    .and_then(|(h, p)| Some((h.to_string(), p.parse::<u16>().ok()?)))
                    .ok_or_else(|| {
                        MonitorError::Config(format!("--foxglove {addr}: expected HOST:PORT"))
                    })?;
                Some(
                    WebSocketServer::new()
                        .name(format!("weldcell {}", cell.name))
                        .context(&ctx)
                        .bind(host, port)
                        .start_blocking()
                        .map_err(|e| {
                            MonitorError::Foxglove(format!("foxglove server on {addr}: {e}"))
                        })?,
                )
            }
            None => None,
        };
        let status = raw(&ctx, "/weldcell/status", "weldcell.Status", STATUS_SCHEMA)?;
        let events = raw(&ctx, "/weldcell/events", "weldcell.Event", EVENT_SCHEMA)?;
        let poses = cell
            .robots
            .iter()
            .map(|r| {
                raw(&ctx, &format!("/weldcell/robot/{}/pose", r.id), "weldcell.Pose", POSE_SCHEMA)
            })
            .collect::<Result<_, _>>()?;
        let scene = ctx.channel_builder("/scene").build::<SceneUpdate>();
        let tf = ctx.channel_builder("/tf").build::<FrameTransforms>();
        Ok(Recorder {
            cell,
            ctx,
            mcap,
            ws,
            status,
            events,
            poses,
            scene,
            tf,
            paths,
            q: vec![None; cell.robots.len()],
            hot: vec![false; cell.robots.len()],
            last_scene: None,
            last_static: None,
            counts: Counts::new(),
        })
    }

    fn log_json(&mut self, which: Which, v: &serde_json::Value, at: u64) {
        let ch = match which {
            Which::Status => &self.status,
            Which::Events => &self.events,
            Which::Pose(r) => &self.poses[r],
        };
        ch.log_with_meta(
            v.to_string().as_bytes(),
            foxglove::PartialMetadata { log_time: Some(at) },
        );
        *self.counts.entry(ch.topic().to_string()).or_default() += 1;
    }

    /// Takes one received sample.
    pub fn take(&mut self, at: u64, m: &Msg) {
        let id = |r: u8| -> String {
            if r == NONE {
                "workpiece".into()
            } else {
                self.cell.robots.get(r as usize).map_or_else(|| format!("#{r}"), |x| x.id.clone())
            }
        };
        match m {
            Msg::Status(s) => {
                let robots: Vec<_> = (0..s.n_robots as usize)
                    .map(|r| {
                        let x = &s.robots[r];
                        serde_json::json!({
                            "id": id(r as u8),
                            "state": RobotState::from_u8(x.state).map_or("?", RobotState::name),
                            "welds": x.welds, "speed": x.speed,
                            "workpiece_clearance_m": x.workpiece_clearance,
                        })
                    })
                    .collect();
                let v = serde_json::json!({
                    "t_s": s.t_ns as f64 * 1e-9,
                    "robot_clearance_m": s.robot_clearance,
                    "gun_clearance_m": s.gun_clearance,
                    "d_safe_m": s.d_safe,
                    "margin_m": s.margin,
                    "min_robot_clearance_m": s.min_robot_clearance,
                    "violations": s.violations,
                    "waits": s.waits,
                    "events": s.events,
                    "ended": s.flags & weldcell_proto::status::ENDED != 0,
                    "robots": robots,
                });
                // A gun is hot when its robot is inside the hold margin of the other robot
                // (gun–gun or any link pair) or its gun/arm is under d_ws from the part.
                let near = s.gun_clearance < s.margin || s.robot_clearance < s.margin;
                for (r, h) in self.hot.iter_mut().enumerate() {
                    *h = near
                        || s.robots
                            .get(r)
                            .is_some_and(|x| x.workpiece_clearance < self.cell.process.d_ws);
                }
                self.log_json(Which::Status, &v, at);
            }
            Msg::Event(e) => {
                // 255 is "none": no robot (operator, deadlock and end events), and in `other`
                // the workpiece for a violation; an operator event's `other` is its command.
                let kind = e.event_kind();
                let robot = (e.robot != NONE).then(|| id(e.robot));
                let other = match kind {
                    Some(EventKind::Operator) => weldcell_proto::wire::OperatorCommand::from_wire(
                        u32::from(e.other),
                    )
                    .map(|c| match c.robot() {
                        Some(r) => format!("{} {}", c.name(), id(r.min(254) as u8)),
                        None => c.name().to_string(),
                    }),
                    Some(EventKind::Violation | EventKind::ViolationEnd) => Some(id(e.other)),
                    Some(EventKind::RobotOut) => Some(OutReason::from_u8(e.other).name().into()),
                    Some(EventKind::ReplanFailed) => {
                        Some(ReplanFailure::from_u8(e.other).name().into())
                    }
                    Some(EventKind::Replanned) => None,
                    _ => (e.other != NONE).then(|| id(e.other)),
                };
                // A replan's times are seconds, not metres: under their own names.
                let metres = kind != Some(EventKind::Replanned);
                let mut v = serde_json::json!({
                    "seq": e.seq,
                    "event": kind.map_or("?", EventKind::name),
                    "robot": robot,
                    "other": other,
                    "t_s": e.t_ns as f64 * 1e-9,
                    "value_m": if metres { e.value } else { f64::NAN },
                    "limit_m": if metres { e.limit } else { f64::NAN },
                    "count": e.count,
                    "wall_ns": e.wall_ns,
                });
                if let Some(k) = kind.filter(|k| {
                    matches!(
                        k,
                        EventKind::RobotOut | EventKind::Replanned | EventKind::ReplanFailed
                    )
                }) {
                    v["version"] = e.count.into();
                    if k == EventKind::Replanned {
                        v["moved"] = e.other.into();
                        v["took_s"] = e.value.into();
                        v["planner_s"] = e.limit.into();
                    } else {
                        v["why"] = other.clone().into();
                    }
                }
                self.log_json(Which::Events, &v, at);
            }
            Msg::Pose(p) => {
                let r = p.robot as usize;
                if r >= self.poses.len() {
                    return;
                }
                let v = serde_json::json!({
                    "robot": self.cell.robots[r].id,
                    "session": p.session,
                    "seq": p.seq,
                    "t_s": p.t_ns as f64 * 1e-9,
                    "q": p.q,
                    "state": p.state,
                    "welds": p.welds_done,
                    "progress_s": p.progress,
                });
                self.q[r] = Some(p.q);
                self.log_json(Which::Pose(r), &v, at);
                self.scene(at);
            }
        }
    }

    fn scene(&mut self, at: u64) {
        if self.last_scene.is_some_and(|t| t.elapsed() < SCENE_PERIOD) {
            return;
        }
        self.last_scene = Some(Instant::now());
        let ts = Some(Timestamp::new((at / 1_000_000_000) as u32, (at % 1_000_000_000) as u32));
        let mut entities = Vec::new();
        let mut frames = Vec::new();
        let mut links = Vec::new();
        let mut posed = PosedRobot::default();
        for (r, robot) in self.cell.robots.iter().enumerate() {
            let Some(q) = self.q[r] else { continue };
            robot.chain.link_poses(&q, &mut links);
            for (i, l) in links.iter().enumerate() {
                let w = robot.base * l;
                let t = w.translation.vector;
                let o = w.rotation;
                frames.push(FrameTransform {
                    timestamp: ts,
                    parent_frame_id: "world".into(),
                    child_frame_id: format!("{}/link_{i}", robot.id),
                    translation: Some(Vector3 { x: t.x, y: t.y, z: t.z }),
                    rotation: Some(Quaternion { x: o.i, y: o.j, z: o.k, w: o.w }),
                });
            }
            robot.pose_capsules(&q, &mut links, &mut posed);
            let mut cylinders = Vec::new();
            let mut spheres = Vec::new();
            for (c, def) in posed.caps.iter().zip(&robot.capsules) {
                let color = if def.gun && self.hot[r] {
                    Color { r: 1.0, g: 0.1, b: 0.1, a: 0.9 }
                } else if def.gun {
                    Color { r: 0.9, g: 0.7, b: 0.1, a: 0.9 }
                } else {
                    Color { r: 0.3, g: 0.5, b: 0.8, a: 0.6 }
                };
                let axis = c.b - c.a;
                let len = axis.norm();
                let mid = c.a + axis * 0.5;
                let rot = if len > 1e-9 {
                    UnitQuaternion::rotation_between(&V3::z(), &(axis / len)).unwrap_or_else(|| {
                        UnitQuaternion::from_axis_angle(&V3::x_axis(), std::f64::consts::PI)
                    })
                } else {
                    UnitQuaternion::identity()
                };
                let pose = |p: nalgebra::Point3<f64>, o: UnitQuaternion<f64>| Pose {
                    position: Some(Vector3 { x: p.x, y: p.y, z: p.z }),
                    orientation: Some(Quaternion { x: o.i, y: o.j, z: o.k, w: o.w }),
                };
                let d = 2.0 * c.radius;
                cylinders.push(CylinderPrimitive {
                    pose: Some(pose(mid, rot)),
                    size: Some(Vector3 { x: d, y: d, z: len }),
                    bottom_scale: 1.0,
                    top_scale: 1.0,
                    color: Some(color),
                });
                for p in [c.a, c.b] {
                    spheres.push(SpherePrimitive {
                        pose: Some(pose(p, UnitQuaternion::identity())),
                        size: Some(Vector3 { x: d, y: d, z: d }),
                        color: Some(color),
                    });
                }
            }
            entities.push(SceneEntity {
                timestamp: ts,
                frame_id: "world".into(),
                id: format!("{}/capsules", robot.id),
                cylinders,
                spheres,
                ..Default::default()
            });
        }
        if self.last_static.is_none_or(|t| t.elapsed() > STATIC_PERIOD) {
            self.last_static = Some(Instant::now());
            let m = &self.cell.workpiece.mesh;
            entities.push(SceneEntity {
                timestamp: ts,
                frame_id: "world".into(),
                id: "workpiece".into(),
                triangles: vec![TriangleListPrimitive {
                    pose: None,
                    points: m.vertices.iter().map(|v| Point3 { x: v.x, y: v.y, z: v.z }).collect(),
                    color: Some(Color { r: 0.6, g: 0.6, b: 0.65, a: 1.0 }),
                    colors: Vec::new(),
                    indices: m.triangles.iter().flatten().copied().collect(),
                }],
                ..Default::default()
            });
            for (r, path) in self.paths.iter().enumerate() {
                entities.push(SceneEntity {
                    timestamp: ts,
                    frame_id: "world".into(),
                    id: format!(
                        "{}/planned_path",
                        self.cell.robots.get(r).map_or("?", |x| x.id.as_str())
                    ),
                    lines: vec![LinePrimitive {
                        r#type: 0,
                        thickness: 2.0,
                        scale_invariant: true,
                        points: path.iter().map(|p| Point3 { x: p[0], y: p[1], z: p[2] }).collect(),
                        color: Some(Color { r: 0.2, g: 0.9, b: 0.3, a: 1.0 }),
                        ..Default::default()
                    }],
                    ..Default::default()
                });
            }
        }
        let meta = foxglove::PartialMetadata { log_time: Some(at) };
        self.tf.log_with_meta(&FrameTransforms { transforms: frames }, meta);
        self.scene.log_with_meta(&SceneUpdate { entities, deletions: Vec::new() }, meta);
        *self.counts.entry("/tf".into()).or_default() += 1;
        *self.counts.entry("/scene".into()).or_default() += 1;
    }

    /// Closes the recording (renaming it into place) and stops the live server; returns the
    /// messages written per topic.
    pub fn finish(self) -> Result<Counts, MonitorError> {
        if let Some((h, part, path)) = self.mcap {
            h.close()
                .map_err(|e| MonitorError::Foxglove(format!("closing {}: {e}", part.display())))?;
            std::fs::rename(&part, &path).map_err(|e| {
                MonitorError::Foxglove(format!("{} → {}: {e}", part.display(), path.display()))
            })?;
        }
        if let Some(ws) = self.ws {
            ws.stop().wait_blocking();
        }
        drop(self.ctx);
        Ok(self.counts)
    }
}

#[derive(Clone, Copy)]
enum Which {
    Status,
    Events,
    Pose(usize),
}
