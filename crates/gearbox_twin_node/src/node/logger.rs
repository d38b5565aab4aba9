//! The node's log: lines in the rcutils format on stderr and on `/rosout`.

use std::sync::Mutex;

use ros2_client::rosout::{NodeLoggingHandle, RosoutRaw};

use crate::args::{LogLevel, RosArgs};

/// Log lines to stderr (rcutils format) and to `/rosout`.
pub struct Logger {
    level: LogLevel,
    stdout: bool,
    name: String,
    /// Set once the node exists (and cleared before it goes).
    pub(super) rosout: Mutex<Option<NodeLoggingHandle>>,
}

impl Logger {
    pub(super) fn new(level: LogLevel, stdout: bool, name: String) -> Logger {
        Logger {
            level,
            stdout,
            name,
            rosout: Mutex::new(None),
        }
    }

    /// The logger of the node `fq_name` (fully qualified), at the level and with the outputs
    /// the `--ros-args` ask for.
    pub(super) fn for_node(args: &RosArgs, fq_name: &str) -> Logger {
        let logger_name = fq_name.trim_start_matches('/').replace('/', ".");
        Logger::new(
            args.log_level.unwrap_or(LogLevel::Info),
            !args.disable_stdout,
            logger_name,
        )
    }

    /// Log at `level`.
    pub fn log(&self, level: LogLevel, msg: &str) {
        if level < self.level {
            return;
        }
        if self.stdout {
            let now = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap_or_default();
            eprintln!(
                "[{}] [{}.{:09}] [{}]: {}",
                level.name(),
                now.as_secs(),
                now.subsec_nanos(),
                self.name,
                msg
            );
        }
        if let Some(h) = self.rosout.lock().expect("logger lock").as_ref() {
            let l = match level {
                LogLevel::Debug => ros2_client::ros2::LogLevel::Debug,
                LogLevel::Info => ros2_client::ros2::LogLevel::Info,
                LogLevel::Warn => ros2_client::ros2::LogLevel::Warn,
                LogLevel::Error => ros2_client::ros2::LogLevel::Error,
                LogLevel::Fatal => ros2_client::ros2::LogLevel::Fatal,
            };
            h.rosout_raw(
                ros2_client::builtin_interfaces::Time::now(),
                l,
                &self.name,
                msg,
                file!(),
                "gearbox_twin_node",
                line!(),
            );
        }
    }
    /// Log at INFO.
    pub fn info(&self, msg: &str) {
        self.log(LogLevel::Info, msg)
    }
    /// Log at WARN.
    pub fn warn(&self, msg: &str) {
        self.log(LogLevel::Warn, msg)
    }
}
