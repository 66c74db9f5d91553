//! Routes iceoryx2's own log output into `tracing` (target `iceoryx2`).
//!
//! iceoryx2's default logger prints to the console. Cargo features cannot switch it here: the
//! `tracing` feature of iceoryx2 defines the same `#[no_mangle]` default-logger symbol as the
//! default `console` feature, so enabling both (which feature unification would do as soon as
//! any crate uses the default features) fails to link. Instead the logger is replaced at run
//! time with [`iceoryx2::prelude::set_logger`], before the first iceoryx2 call.

use std::sync::Once;

use iceoryx2_log::{Log, LogLevel};
use tracing::level_filters::LevelFilter;

struct TracingForwarder;

impl Log for TracingForwarder {
    fn log(&self, log_level: LogLevel, origin: core::fmt::Arguments, formatted_message: core::fmt::Arguments) {
        match log_level {
            LogLevel::Trace => {
                tracing::trace!(target: "iceoryx2", origin = %origin, "{formatted_message}")
            }
            LogLevel::Debug => {
                tracing::debug!(target: "iceoryx2", origin = %origin, "{formatted_message}")
            }
            LogLevel::Info => {
                tracing::info!(target: "iceoryx2", origin = %origin, "{formatted_message}")
            }
            LogLevel::Warn => {
                tracing::warn!(target: "iceoryx2", origin = %origin, "{formatted_message}")
            }
            LogLevel::Error | LogLevel::Fatal => {
                tracing::error!(target: "iceoryx2", origin = %origin, "{formatted_message}")
            }
        }
    }
}

static FORWARDER: TracingForwarder = TracingForwarder;
static INIT: Once = Once::new();

/// Installs the iceoryx2 → `tracing` forwarder (idempotent; [`super::Endpoint::open`] calls
/// it). iceoryx2's level follows the `tracing` maximum level at the time of the first call:
/// install the `tracing` subscriber first. Without a subscriber the level is `Warn`.
pub fn init_logging() {
    INIT.call_once(|| {
        let level = match LevelFilter::current() {
            LevelFilter::TRACE => LogLevel::Trace,
            LevelFilter::DEBUG => LogLevel::Debug,
            LevelFilter::INFO => LogLevel::Info,
            LevelFilter::WARN => LogLevel::Warn,
            LevelFilter::ERROR => LogLevel::Error,
            _ => LogLevel::Warn,
        };
        // `false` means some iceoryx2 code logged before us; the console logger stays then.
        if !iceoryx2::prelude::set_logger(&FORWARDER) {
            tracing::debug!("iceoryx2 logger was already initialised; logs stay on the console");
        }
        // Some iceoryx2 builders consult the global config, which warns once that no config
        // file exists. We configure everything in code, so load it quietly up front.
        iceoryx2::prelude::set_log_level(LogLevel::Error);
        let _ = iceoryx2::config::Config::global_config();
        iceoryx2::prelude::set_log_level(level);
    });
}
