//! The transports of a weldcell cell: the iceoryx2 services of one host ([`ice`]) and the
//! Zenoh keys, liveliness tokens and TLS settings across hosts ([`zen`]). Both carry the
//! samples of `weldcell-proto` as they are; nothing here decides anything.

mod error;
pub mod ice;
pub mod zen;

pub use error::{ZenohError, ZenohResult};
pub use ice::{IceError, IceResult};
