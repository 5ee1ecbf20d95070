//! iceoryx2 resources of a cell: one node per process, one pose service and one command
//! service per robot (a deadline is per service), and one event service that wakes the
//! coordinator when a pose is published.
//!
//! Service names: `weldcell/<cell>/robot/<index>/pose`, `weldcell/<cell>/robot/<index>/command`,
//! `weldcell/<cell>/wake`, and for monitors `weldcell/<cell>/clearance` (status) and
//! `weldcell/<cell>/events`. Every process of a cell uses the same iceoryx2 prefix, so two cells
//! (or two tests) under different prefixes never see each other's shared memory.

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use weldcell_proto::status::{EventSample, StatusSample};
use weldcell_proto::wire::{LeaseSample, PoseSample};

/// An iceoryx2 failure: which operation failed and iceoryx2's report of it. iceoryx2's own
/// error types are many and not all `Send + Sync`; this one is, so it crosses threads and
/// goes into any error enum.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("iceoryx2 {what}: {detail}")]
pub struct IceError {
    /// The operation (a function of this module, or what the caller did).
    pub what: String,
    /// iceoryx2's (or the OS's) report.
    pub detail: String,
}

/// Turns any displayable failure into an [`IceError`] that names the operation.
pub trait IceResult<T> {
    /// This result with its error as an [`IceError`] of operation `what`.
    fn ice(self, what: &str) -> Result<T, IceError>;
}

impl<T, E: core::fmt::Display> IceResult<T> for Result<T, E> {
    fn ice(self, what: &str) -> Result<T, IceError> {
        self.map_err(|e| IceError { what: what.to_string(), detail: e.to_string() })
    }
}

/// The event id agents notify after publishing a pose.
pub const POSE_PUBLISHED: EventId = EventId::new(1);

/// The iceoryx2 configuration for `prefix` (empty: iceoryx2's default).
pub fn config(prefix: &str) -> Result<Config, IceError> {
    let mut cfg = Config::global_config().clone();
    if !prefix.is_empty() {
        cfg.global.prefix = FileName::new(prefix.as_bytes()).ice(&format!("prefix '{prefix}'"))?;
    }
    Ok(cfg)
}

/// The prefix `weldcell run` uses for cell `cell` unless told otherwise, and where
/// `weldcell monitor` looks: `wc_<cell>_`.
pub fn default_prefix(cell: &str) -> String {
    format!("wc_{cell}_")
}

/// A node named `name` under `prefix`; then [`restrict_to_owner`].
pub fn node(name: &str, prefix: &str) -> Result<Node<ipc::Service>, IceError> {
    let node = NodeBuilder::new()
        .name(&name.try_into().ice("node")?)
        .config(&config(prefix)?)
        .create::<ipc::Service>()
        .ice("node")?;
    if !prefix.is_empty() {
        restrict_to_owner(prefix)?;
    }
    Ok(node)
}

/// Takes group and other access off the cell's shared memory under `prefix` that this user
/// owns. iceoryx2 creates its services' shared memory for the owner only, but one segment per
/// prefix — the node counter, `<prefix>…_node….global_mgmt` — for everyone (mode 0666), so
/// that users could share a prefix; a cell's prefix is the cell's own, so it is the owner's
/// too. Returns the files changed.
pub fn restrict_to_owner(prefix: &str) -> Result<usize, IceError> {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    let uid = std::fs::metadata("/proc/self").ice("restrict_to_owner")?.uid();
    let mut changed = 0;
    let Ok(dir) = std::fs::read_dir("/dev/shm") else { return Ok(0) };
    for e in dir.flatten() {
        if !e.file_name().to_string_lossy().starts_with(prefix) {
            continue;
        }
        let Ok(m) = e.metadata() else { continue };
        if m.uid() == uid && m.permissions().mode() & 0o077 != 0 {
            let mode = m.permissions().mode() & 0o700;
            std::fs::set_permissions(e.path(), std::fs::Permissions::from_mode(mode))
                .ice(&format!("restricting {}", e.path().display()))?;
            changed += 1;
        }
    }
    Ok(changed)
}

fn service_name(cell: &str, what: &str) -> Result<ServiceName, IceError> {
    format!("weldcell/{cell}/{what}").as_str().try_into().ice("service_name")
}

/// Poses a subscriber can fall behind by before the oldest is dropped: 2 s at 500 Hz, so a
/// recorder descheduled for a while still records every pose.
pub const POSE_BUFFER: usize = 1024;

/// Publisher of robot `robot`'s poses (the agent).
pub fn pose_publisher(
    node: &Node<ipc::Service>,
    cell: &str,
    robot: usize,
) -> Result<Publisher<ipc::Service, PoseSample, ()>, IceError> {
    pose_service(node, cell, robot)?.publisher_builder().create().ice("pose_publisher")
}

/// Subscriber to robot `robot`'s poses (the coordinator, a monitor).
pub fn pose_subscriber(
    node: &Node<ipc::Service>,
    cell: &str,
    robot: usize,
) -> Result<Subscriber<ipc::Service, PoseSample, ()>, IceError> {
    pose_service(node, cell, robot)?.subscriber_builder().create().ice("pose_subscriber")
}

fn pose_service(
    node: &Node<ipc::Service>,
    cell: &str,
    robot: usize,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, PoseSample, ()>,
    IceError,
> {
    node.service_builder(&service_name(cell, &format!("robot/{robot}/pose"))?)
        .publish_subscribe::<PoseSample>()
        .max_publishers(2)
        .max_subscribers(8)
        .history_size(1)
        .subscriber_max_buffer_size(POSE_BUFFER)
        .enable_safe_overflow(true)
        .open_or_create()
        .ice("pose_service")
}

fn command_service(
    node: &Node<ipc::Service>,
    cell: &str,
    robot: usize,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, LeaseSample, ()>,
    IceError,
> {
    node.service_builder(&service_name(cell, &format!("robot/{robot}/command"))?)
        .publish_subscribe::<LeaseSample>()
        .max_publishers(2)
        .max_subscribers(8)
        .history_size(1)
        .subscriber_max_buffer_size(64)
        .enable_safe_overflow(true)
        .open_or_create()
        .ice("command_service")
}

/// Publisher of robot `robot`'s leases (the coordinator).
pub fn command_publisher(
    node: &Node<ipc::Service>,
    cell: &str,
    robot: usize,
) -> Result<Publisher<ipc::Service, LeaseSample, ()>, IceError> {
    command_service(node, cell, robot)?.publisher_builder().create().ice("command_publisher")
}

/// Subscriber to robot `robot`'s leases (the agent).
pub fn command_subscriber(
    node: &Node<ipc::Service>,
    cell: &str,
    robot: usize,
) -> Result<Subscriber<ipc::Service, LeaseSample, ()>, IceError> {
    command_service(node, cell, robot)?.subscriber_builder().create().ice("command_subscriber")
}

/// The coordinator's status service `weldcell/<cell>/clearance` (history 1: a monitor that
/// attaches late gets the latest status at once).
pub fn status_service(
    node: &Node<ipc::Service>,
    cell: &str,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, StatusSample, ()>,
    IceError,
> {
    node.service_builder(&service_name(cell, "clearance")?)
        .publish_subscribe::<StatusSample>()
        .max_publishers(2)
        .max_subscribers(8)
        .history_size(1)
        .subscriber_max_buffer_size(64)
        .enable_safe_overflow(true)
        .open_or_create()
        .ice("status_service")
}

/// Events kept for a monitor that attaches late.
pub const EVENT_HISTORY: usize = 256;

/// The cell event service `weldcell/<cell>/events`: a history of [`EVENT_HISTORY`] events and
/// a deep buffer, so a recorder that drains every few ms misses none.
pub fn event_service(
    node: &Node<ipc::Service>,
    cell: &str,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, EventSample, ()>,
    IceError,
> {
    node.service_builder(&service_name(cell, "events")?)
        .publish_subscribe::<EventSample>()
        .max_publishers(2)
        .max_subscribers(8)
        .history_size(EVENT_HISTORY)
        .subscriber_max_buffer_size(4096)
        .enable_safe_overflow(true)
        .open_or_create()
        .ice("event_service")
}

/// The operator's command service `weldcell/<cell>/operator` (`weldcell pause | resume |
/// stop` publish, the coordinator subscribes).
pub fn operator_service(
    node: &Node<ipc::Service>,
    cell: &str,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<
        ipc::Service,
        weldcell_proto::wire::OperatorSample,
        (),
    >,
    IceError,
> {
    node.service_builder(&service_name(cell, "operator")?)
        .publish_subscribe::<weldcell_proto::wire::OperatorSample>()
        .max_publishers(4)
        .max_subscribers(2)
        .history_size(0)
        .subscriber_max_buffer_size(16)
        .open_or_create()
        .ice("operator_service")
}

/// Robot `robot`'s lease event `weldcell/<cell>/robot/<index>/leased`: the coordinator
/// notifies it after each lease it publishes, so that an agent can wait for its lease
/// event-driven (the runtime benchmark's agents do).
pub fn lease_event_service(
    node: &Node<ipc::Service>,
    cell: &str,
    robot: usize,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, IceError> {
    node.service_builder(&service_name(cell, &format!("robot/{robot}/leased"))?)
        .event()
        .max_notifiers(4)
        .max_listeners(4)
        .open_or_create()
        .ice("lease_event_service")
}

/// Real-time priority of the coordinator's decision loop (iceoryx2's 0–255 scale, mapped onto
/// SCHED_FIFO's range): above the agents, so a decision is never queued behind a pose.
pub const PRIORITY_COORDINATOR: u8 = 160;
/// Real-time priority of an agent's loop.
pub const PRIORITY_AGENT: u8 = 128;

/// Puts the calling thread (a role's main loop; threads it starts later inherit it) on the
/// real-time FIFO scheduler at `priority`. The loops block between passes (WaitSet, timed
/// waits), so they cannot starve the machine. Needs root or CAP_SYS_NICE.
pub fn realtime(priority: u8) -> Result<(), String> {
    use iceoryx2_bb_posix::process::Process;
    use iceoryx2_bb_posix::scheduler::Scheduler;
    let mut p = Process::from_self();
    p.set_scheduler(Scheduler::Fifo).map_err(|e| format!("SCHED_FIFO: {e:?}"))?;
    p.set_priority(priority).map_err(|e| format!("priority {priority}: {e:?}"))
}

/// iceoryx2's own log at errors only, unless `IOX2_LOG_LEVEL` asks for more: it otherwise warns
/// on every process start that no config file was loaded (the defaults are what a cell uses).
pub fn quiet_logs() {
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
}

/// The coordinator's wake-up event service.
pub fn wake_service(
    node: &Node<ipc::Service>,
    cell: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, IceError> {
    node.service_builder(&service_name(cell, "wake")?)
        .event()
        .max_notifiers(16)
        .max_listeners(4)
        .open_or_create()
        .ice("wake_service")
}

/// The plan in force, `weldcell/<cell>/plan`: the plan file's JSON bytes, published by the
/// coordinator after a replan (history 1: an agent that looks late still finds the latest).
/// An agent takes a plan from here only for the version its leases name, and checks it as a
/// plan file is checked.
pub fn plan_service(
    node: &Node<ipc::Service>,
    cell: &str,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, [u8], ()>,
    IceError,
> {
    node.service_builder(&service_name(cell, "plan")?)
        .publish_subscribe::<[u8]>()
        .max_publishers(2)
        .max_subscribers(16)
        .history_size(1)
        .subscriber_max_buffer_size(2)
        .enable_safe_overflow(true)
        .open_or_create()
        .ice("plan_service")
}

/// The publisher of [`plan_service`] (the coordinator): slices of any length (the first
/// plan's size, grown as needed).
pub fn plan_publisher(
    node: &Node<ipc::Service>,
    cell: &str,
    first_len: usize,
) -> Result<Publisher<ipc::Service, [u8], ()>, IceError> {
    plan_service(node, cell)?
        .publisher_builder()
        .initial_max_slice_len(first_len.max(1))
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .create()
        .ice("plan_publisher")
}

/// Publishes `bytes` on a [`plan_publisher`].
pub fn publish_plan(
    publisher: &Publisher<ipc::Service, [u8], ()>,
    bytes: &[u8],
) -> Result<(), IceError> {
    publisher
        .loan_slice_uninit(bytes.len())
        .ice("plan loan")?
        .write_from_slice(bytes)
        .send()
        .ice("plan send")?;
    Ok(())
}

/// What [`cleanup`] removed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Cleanup {
    /// Dead nodes whose resources were removed.
    pub dead_nodes: usize,
    /// Nodes still alive under the prefix (nothing else is removed then).
    pub alive_nodes: usize,
    /// Of those, the cell's own roles (coordinator, agents), not monitors.
    pub alive_cell_nodes: usize,
    /// Leftover files removed from /dev/shm, the node counter below not included.
    pub shm_files: usize,
    /// Whether the prefix's `node.<version>.global_mgmt` segment was removed: iceoryx2 0.10's
    /// per-domain node counter, created without ownership so that it outlives every node by
    /// design (`GlobalManagementSegment`); every clean run leaves it, so it is no leak.
    pub node_counter: bool,
}

/// Removes what the cell's processes under `prefix` left behind: the resources of dead nodes
/// (iceoryx2's own stale-resource cleanup), then, when no node of the prefix is alive, the
/// prefix's remaining `/dev/shm` segments (iceoryx2 leaves a 16-byte `global_mgmt` one per
/// prefix). Never touches other prefixes.
pub fn cleanup(prefix: &str) -> Result<Cleanup, IceError> {
    let cfg = config(prefix)?;
    let mut out = Cleanup::default();
    Node::<ipc::Service>::list(&cfg, |state| {
        match state {
            NodeState::Dead(view) => {
                out.dead_nodes += usize::from(view.try_remove_stale_resources().is_ok())
            }
            NodeState::Alive(view) => {
                out.alive_nodes += 1;
                use iceoryx2::node::NodeView;
                let name = view.details().as_ref().map(|d| d.name().as_str().to_string());
                if name.is_some_and(|n| n == "coordinator" || n.starts_with("agent_")) {
                    out.alive_cell_nodes += 1;
                }
            }
            _ => {}
        }
        CallbackProgression::Continue
    })
    .ice("listing nodes")?;
    if out.alive_nodes == 0
        && !prefix.is_empty()
        && let Ok(dir) = std::fs::read_dir("/dev/shm")
    {
        for e in dir.flatten() {
            let name = e.file_name();
            let name = name.to_string_lossy();
            if name.starts_with(prefix) && std::fs::remove_file(e.path()).is_ok() {
                if name.ends_with(".global_mgmt") {
                    out.node_counter = true;
                } else {
                    out.shm_files += 1;
                }
            }
        }
    }
    Ok(out)
}
