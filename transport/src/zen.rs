//! Zenoh resources of a cell: key expressions and the session configuration.
//!
//! Keys: `weldcell/<cell>/robot/<index>/pose` (agent → coordinator, [`weldcell_proto::wire::PoseSample`]
//! encoding), `weldcell/<cell>/robot/<index>/command` (coordinator → agent,
//! [`weldcell_proto::wire::LeaseSample`] encoding), `weldcell/<cell>/clearance` and
//! `weldcell/<cell>/events` (coordinator → monitors, [`weldcell_proto::status`] encodings), liveliness
//! tokens `weldcell/<cell>/alive/<role>/<id>`.
//! The payloads are the documented little-endian layouts of [`weldcell_proto::wire`], so a stock Zenoh
//! client in any language can decode them.
//!
//! Sessions are peers with multicast and gossip scouting off: they meet only at the endpoints
//! given (the coordinator listens, remote agents connect), so a test never talks to anything
//! it did not start.

/// Key of robot `robot`'s poses.
pub fn pose_key(cell: &str, robot: usize) -> String {
    format!("weldcell/{cell}/robot/{robot}/pose")
}

/// The prefix of every robot key of cell `cell` (for [`robot_of_pose_key`]).
pub fn robot_prefix(cell: &str) -> String {
    format!("weldcell/{cell}/robot/")
}

/// The robot index a pose key names (`<robot_prefix>N/pose`), or `None` for any other key: a
/// received key is network input.
pub fn robot_of_pose_key(robot_prefix: &str, key: &str) -> Option<usize> {
    let n = key.strip_prefix(robot_prefix)?.strip_suffix("/pose")?;
    // Digits only: `parse` would also take a leading '+'.
    if n.is_empty() || !n.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    n.parse().ok()
}

/// Key of robot `robot`'s leases.
pub fn command_key(cell: &str, robot: usize) -> String {
    format!("weldcell/{cell}/robot/{robot}/command")
}

/// Key of the coordinator's status ([`weldcell_proto::status::StatusSample`] encoding).
pub fn status_key(cell: &str) -> String {
    format!("weldcell/{cell}/clearance")
}

/// Key of the cell events ([`weldcell_proto::status::EventSample`] encoding).
pub fn event_key(cell: &str) -> String {
    format!("weldcell/{cell}/events")
}

/// Key of the coordinator's plan queryable: a remote agent started without a plan file gets
/// the plan here (the plan file's JSON; the agent checks it against its cell's hash).
pub fn plan_key(cell: &str) -> String {
    format!("weldcell/{cell}/plan")
}

/// Key of the operator's commands ([`weldcell_proto::wire::OperatorSample`] encoding).
pub fn operator_key(cell: &str) -> String {
    format!("weldcell/{cell}/operator")
}

/// Liveliness token of a role.
pub fn alive_key(cell: &str, role: &str, id: &str) -> String {
    format!("weldcell/{cell}/alive/{role}/{id}")
}

/// Zenoh's access-control decisions that denied a message in this process: counted by the
/// binary's log subscriber from Zenoh's own trace of each decision
/// ([`ACL_TARGET`], "… is unauthorized to …"), read by the coordinator for its summary.
pub static ACL_DENIALS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// The `tracing` target of Zenoh's access-control decisions.
pub const ACL_TARGET: &str = "zenoh::net::routing::interceptor::access_control";

/// The words of Zenoh's trace of a denied message.
pub const ACL_DENIED: &str = "is unauthorized to";

/// Access-control denials counted so far in this process (see [`ACL_DENIALS`]).
pub fn acl_denials() -> u64 {
    ACL_DENIALS.load(std::sync::atomic::Ordering::Relaxed)
}

/// Whether a Zenoh endpoint (`proto/address`, as `--listen` takes it) can only be reached from
/// this host: a unix socket, or an IP loopback address (127.0.0.0/8, ::1, `localhost`). An
/// address that cannot be read counts as reachable from elsewhere.
pub fn is_loopback(endpoint: &str) -> bool {
    let ep = endpoint.split('#').next().unwrap_or_default();
    let Some((proto, addr)) = ep.split_once('/') else { return false };
    if proto.starts_with("unixsock") {
        return true;
    }
    // host:port, [v6]:port
    let host = match addr.strip_prefix('[') {
        Some(rest) => rest.split(']').next().unwrap_or_default(),
        None => addr.rsplit_once(':').map_or(addr, |(h, _)| h),
    };
    host.eq_ignore_ascii_case("localhost")
        || host.parse::<std::net::IpAddr>().is_ok_and(|ip| ip.is_loopback())
}

/// A peer configuration that listens on `listen` and connects to `connect` endpoints only
/// (e.g. `tcp/127.0.0.1:7447`), with a 1 s link lease.
pub fn config(listen: &[String], connect: &[String]) -> Result<zenoh::Config, String> {
    secure_config(listen, connect, None, None)
}

/// The TLS material of one process: the cell's CA and this role's certificate and private key,
/// as `weldcell certs DIR` writes them: `DIR/ca.pem`, `DIR/<role>.pem`, `DIR/<role>.key`.
/// Roles are `coordinator`, `agent-<robot id>` and `monitor`; each certificate's common name is
/// its role, which is what the coordinator's access control matches on.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Tls {
    /// Directory of the PEM files.
    pub dir: std::path::PathBuf,
    /// This process's role (the file stem and the certificate's common name).
    pub role: String,
}

impl Tls {
    /// The material of `role` in `dir`, checked to exist and be readable.
    pub fn new(dir: &std::path::Path, role: &str) -> Result<Tls, String> {
        let t = Tls { dir: dir.to_path_buf(), role: role.to_string() };
        for f in [t.ca(), t.cert(), t.key()] {
            std::fs::File::open(&f).map_err(|e| {
                format!(
                    "TLS file {} for role '{role}': {e} (make them with `weldcell certs`)",
                    f.display()
                )
            })?;
        }
        Ok(t)
    }
    /// The CA certificate.
    pub fn ca(&self) -> std::path::PathBuf {
        self.dir.join("ca.pem")
    }
    /// This role's certificate.
    pub fn cert(&self) -> std::path::PathBuf {
        self.dir.join(format!("{}.pem", self.role))
    }
    /// This role's private key.
    pub fn key(&self) -> std::path::PathBuf {
        self.dir.join(format!("{}.key", self.role))
    }
}

/// The role name of robot `id`'s agent (its certificate's common name).
pub fn agent_role(id: &str) -> String {
    format!("agent-{id}")
}

/// The coordinator's access control for cell `cell` with robots `(index, id)`: deny by
/// default; the agent of robot `id` (common name `agent-<id>`) may put only on its own pose key,
/// subscribe only to its own command key and declare only its own liveliness token; a monitor
/// (`monitor`) may subscribe to the cell's keys and put on none; a `coordinator` identity
/// (a standby or a tool of the cell's operator) may put commands, status, events and operator
/// commands (never poses) and do everything else on the cell's keys. The
/// rules also name what the coordinator sends each identity (egress), since a router forwards
/// only what the access control allows; every identity learns where the cell's subscribers
/// are, so that a denied put is denied by the rule on it, not by the sender's ignorance.
pub fn access_control(cell: &str, robots: &[(usize, String)]) -> String {
    let mut rules = Vec::new();
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    let rule = |id: &str, messages: &[&str], flow: &str, keys: &[String]| {
        format!(
            r#"{{"id":"{id}","messages":[{}],"flows":["{flow}"],"permission":"allow","key_exprs":[{}]}}"#,
            messages.iter().map(|m| format!("\"{m}\"")).collect::<Vec<_>>().join(","),
            keys.iter().map(|k| format!("\"{k}\"")).collect::<Vec<_>>().join(",")
        )
    };
    for (index, id) in robots {
        let role = agent_role(id);
        let r_in = format!("{role}-in");
        let r_in_cmd = format!("{role}-in-cmd");
        let r_in_alive = format!("{role}-in-alive");
        let r_out_pose = format!("{role}-out-pose");
        let r_out_cmd = format!("{role}-out-cmd");
        rules.push(rule(&r_in, &["put"], "ingress", &[pose_key(cell, *index)]));
        rules.push(rule(
            &r_in_cmd,
            &["declare_subscriber"],
            "ingress",
            &[command_key(cell, *index)],
        ));
        rules.push(rule(
            &r_in_alive,
            &["liveliness_token"],
            "ingress",
            &[alive_key(cell, "agent", id)],
        ));
        // Where the cell's subscribers are (so that a client sends at all; what it may send is
        // the ingress rules' business).
        rules.push(rule(
            &r_out_pose,
            &["declare_subscriber"],
            "egress",
            &[format!("weldcell/{cell}/**")],
        ));
        rules.push(rule(&r_out_cmd, &["put"], "egress", &[command_key(cell, *index)]));
        let r_plan_in = format!("{role}-plan-in");
        let r_plan_out = format!("{role}-plan-out");
        rules.push(rule(&r_plan_in, &["query"], "ingress", &[plan_key(cell)]));
        rules.push(rule(&r_plan_out, &["reply", "declare_queryable"], "egress", &[plan_key(cell)]));
        subjects.push(format!(r#"{{"id":"{role}","cert_common_names":["{role}"]}}"#));
        policies.push(format!(
            r#"{{"rules":["{r_in}","{r_in_cmd}","{r_in_alive}","{r_out_pose}","{r_out_cmd}","{r_plan_in}","{r_plan_out}"],"subjects":["{role}"]}}"#
        ));
    }
    let all = [format!("weldcell/{cell}/**")];
    rules.push(rule(
        "monitor-in",
        &["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"],
        "ingress",
        &all,
    ));
    rules.push(rule(
        "monitor-out",
        &["put", "liveliness_token", "reply", "declare_subscriber"],
        "egress",
        &all,
    ));
    subjects.push(r#"{"id":"monitor","cert_common_names":["monitor"]}"#.to_string());
    // The operator (`weldcell pause | resume | stop`): a monitor that may also put its
    // commands on the operator key.
    rules.push(rule("operator-in-cmd", &["put"], "ingress", &[operator_key(cell)]));
    subjects.push(r#"{"id":"operator","cert_common_names":["operator"]}"#.to_string());
    policies.push(
        r#"{"rules":["monitor-in","monitor-out","operator-in-cmd"],"subjects":["operator"]}"#
            .to_string(),
    );
    policies.push(r#"{"rules":["monitor-in","monitor-out"],"subjects":["monitor"]}"#.to_string());
    // A `coordinator` identity (a standby, a tool of the cell's operator) may put what a
    // coordinator sends — commands, status, events, operator commands — and never a robot's
    // poses: only the robot's own agent reports where it is.
    let coordinator_puts = vec![
        format!("weldcell/{cell}/robot/*/command"),
        status_key(cell),
        event_key(cell),
        operator_key(cell),
    ];
    rules.push(rule("coordinator-in-put", &["put", "delete"], "ingress", &coordinator_puts));
    let every = [
        "declare_subscriber",
        "query",
        "reply",
        "declare_queryable",
        "liveliness_token",
        "liveliness_query",
        "declare_liveliness_subscriber",
    ];
    rules.push(rule("coordinator-in", &every, "ingress", &all));
    let mut every_out = every.to_vec();
    every_out.extend(["put", "delete"]);
    rules.push(rule("coordinator-out", &every_out, "egress", &all));
    subjects.push(r#"{"id":"coordinator","cert_common_names":["coordinator"]}"#.to_string());
    policies.push(
        r#"{"rules":["coordinator-in-put","coordinator-in","coordinator-out"],"subjects":["coordinator"]}"#
            .to_string(),
    );
    format!(
        r#"{{"enabled":true,"default_permission":"deny","rules":[{}],"subjects":[{}],"policies":[{}]}}"#,
        rules.join(","),
        subjects.join(","),
        policies.join(",")
    )
}

/// [`config`] with, when `tls` is given, TLS with mutual authentication on every link (over
/// QUIC: the endpoints must then be `quic/HOST:PORT`; a process without a certificate of the
/// cell's CA cannot connect; such a session is a client of the coordinator), and, when `acl`
/// is given ([`access_control`]), router mode with that access control: the coordinator routes
/// between the cell's remote processes and enforces who may put and subscribe on which key.
pub fn secure_config(
    listen: &[String],
    connect: &[String],
    tls: Option<&Tls>,
    acl: Option<String>,
) -> Result<zenoh::Config, String> {
    let mut c = zenoh::Config::default();
    let list = |v: &[String]| {
        format!("[{}]", v.iter().map(|e| format!("\"{e}\"")).collect::<Vec<_>>().join(","))
    };
    // Secure cells are a star: the coordinator routes (and enforces the access control), the
    // agents and monitors are its clients — a Zenoh router forwards between its clients, but
    // does not broker between peers that could meet directly.
    let mode = match (&acl, tls) {
        (Some(_), _) => "\"router\"",
        (None, Some(_)) => "\"client\"",
        (None, None) => "\"peer\"",
    };
    let mut keys: Vec<(&str, String)> = vec![
        ("mode", mode.to_string()),
        ("scouting/multicast/enabled", "false".into()),
        ("scouting/gossip/enabled", "false".into()),
        ("listen/endpoints", list(listen)),
        ("connect/endpoints", list(connect)),
        ("transport/link/tx/lease", "1000".into()),
        ("transport/link/tx/keep_alive", "4".into()),
    ];
    if tls.is_some() && acl.is_none() {
        // A client waits up to 30 s for the coordinator, then gives up with an error.
        keys.push(("connect/timeout_ms", "30000".into()));
        keys.push(("connect/exit_on_failure", "true".into()));
    }
    if let Some(t) = tls {
        for e in listen.iter().chain(connect) {
            if !e.starts_with("quic/") {
                return Err(format!(
                    "endpoint '{e}': with TLS every endpoint must be quic/HOST:PORT (Zenoh's TLS over QUIC)"
                ));
            }
        }
        let path = |p: std::path::PathBuf| format!("{:?}", p.display().to_string());
        keys.extend([
            ("transport/link/tls/root_ca_certificate", path(t.ca())),
            ("transport/link/tls/listen_certificate", path(t.cert())),
            ("transport/link/tls/listen_private_key", path(t.key())),
            ("transport/link/tls/connect_certificate", path(t.cert())),
            ("transport/link/tls/connect_private_key", path(t.key())),
            ("transport/link/tls/enable_mtls", "true".into()),
            ("transport/link/tls/verify_name_on_connect", "true".into()),
        ]);
    }
    if let Some(acl) = acl {
        keys.push(("access_control", acl));
    }
    for (k, v) in keys {
        c.insert_json5(k, &v).map_err(|e| format!("zenoh config {k} = {v}: {e}"))?;
    }
    Ok(c)
}
