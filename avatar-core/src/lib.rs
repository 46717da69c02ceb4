//! What every avatar process shares besides messages and the robot model: the typed
//! configuration ([`config`]), real-time set-up and absolute-time waits ([`rt`]), orderly shutdown
//! on SIGINT/SIGTERM ([`shutdown`]), a preallocated latency histogram ([`histogram`]) and the
//! command-line options the processes share ([`cli`]).

pub mod alloc_count;
pub mod annex_b;
pub mod bench;
pub mod cli;
pub mod config;
pub mod event_log;
pub mod histogram;
pub mod lifecycle;
pub mod quantile;
pub mod record_batch;
pub mod rng;
pub mod row_major;
pub mod rt;
pub mod runtime;
pub mod shutdown;
pub mod summary;
pub mod token;
pub mod whole_file;
