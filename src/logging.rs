//! Diagnostics through `tracing`, to stderr: weldcell's own at `--log-level` (default `info`),
//! or whatever `RUST_LOG` says when the flag is not given; other crates' (Zenoh's) stay off
//! unless `RUST_LOG` asks for them. The roles `weldcell run` starts inherit the filter. Stdout
//! carries only a command's documented result.

use std::sync::OnceLock;

use tracing_subscriber::EnvFilter;
use tracing_subscriber::filter::Targets;
use tracing_subscriber::prelude::*;

/// The filter in force, for the processes this one starts.
static FILTER: OnceLock<String> = OnceLock::new();

/// Installs the subscriber: `--log-level` if given (a level: error, warn, info, debug,
/// trace, off), else `RUST_LOG`, else `weldcell=info`. A bad `--log-level` is an error.
pub fn init(level: Option<&str>) -> Result<(), String> {
    let directives = match level {
        Some(l) => {
            if l.parse::<tracing_subscriber::filter::LevelFilter>().is_err() {
                return Err(format!(
                    "--log-level {l}: expected error, warn, info, debug, trace or off"
                ));
            }
            format!("weldcell={l}")
        }
        None => std::env::var("RUST_LOG")
            .ok()
            .filter(|f| EnvFilter::try_new(f).is_ok())
            .unwrap_or_else(|| "weldcell=info".to_string()),
    };
    let filter = EnvFilter::try_new(&directives).map_err(|e| format!("log filter: {e}"))?;
    let _ = FILTER.set(directives);
    let fmt = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .without_time()
        .with_target(false)
        .with_ansi(false)
        .with_filter(filter);
    // Zenoh traces each access-control decision; the denials are counted, whatever is printed.
    let acl = AclDenials.with_filter(
        Targets::new().with_target(weldcell_transport::zen::ACL_TARGET, tracing::Level::TRACE),
    );
    let _ = tracing_subscriber::registry().with(fmt).with(acl).try_init();
    Ok(())
}

/// Counts Zenoh's access-control denials into [`weldcell_transport::zen::ACL_DENIALS`].
struct AclDenials;

impl<S: tracing::Subscriber> tracing_subscriber::Layer<S> for AclDenials {
    fn on_event(&self, event: &tracing::Event<'_>, _: tracing_subscriber::layer::Context<'_, S>) {
        struct Message(bool);
        impl tracing::field::Visit for Message {
            fn record_debug(&mut self, f: &tracing::field::Field, v: &dyn std::fmt::Debug) {
                if f.name() == "message" {
                    self.0 |= format!("{v:?}").contains(weldcell_transport::zen::ACL_DENIED);
                }
            }
        }
        let mut m = Message(false);
        event.record(&mut m);
        if m.0 {
            weldcell_transport::zen::ACL_DENIALS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
    }
}

/// The filter in force (`RUST_LOG` syntax), once [`init`] ran.
pub fn filter() -> Option<&'static str> {
    FILTER.get().map(String::as_str)
}
