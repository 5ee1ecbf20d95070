//! Diagnostics through `tracing`, to stderr: weldcell's own at `--log-level` (default `info`),
//! or whatever `RUST_LOG` says when the flag is not given; other crates' (Zenoh's) stay off
//! unless `RUST_LOG` asks for them. The roles `weldcell run` starts inherit the filter. Stdout
//! carries only a command's documented result.

use std::sync::OnceLock;

use tracing_subscriber::EnvFilter;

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
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .without_time()
        .with_target(false)
        .with_ansi(false)
        .try_init();
    Ok(())
}

/// The filter in force (`RUST_LOG` syntax), once [`init`] ran.
pub fn filter() -> Option<&'static str> {
    FILTER.get().map(String::as_str)
}
