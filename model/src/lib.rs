//! The welding cell model shared by the planner, the coordinator and the agents: the cell
//! description (`cell.toml`), robot kinematics from URDF with closed-form OPW inverse
//! kinematics (numerical for other 6-axis arms), the capsule collision model, the workpiece
//! mesh, and f64 clearance queries.
//!
//! Loading ([`Cell::load`]) validates everything and builds the model once; every error names
//! the file and the field or line ([`CellError`]).

pub mod bench;
pub mod capsule_fit;
pub mod cell;
pub mod clearance;
pub mod config;
pub mod error;
pub mod files;
pub mod geometry;
pub mod ik;
pub mod joints;
pub mod kinematics;
pub mod mesh_io;
pub mod motion;
pub mod parallel;
pub mod parry;
pub mod robot;
pub mod stats;
pub mod summary;
pub mod urdf;
pub mod workpiece;

pub use cell::{Cell, Reach};
pub use error::{CellError, ErrorKind};
pub use kinematics::{DOF, Joints};
