//! `log.mcap`, the run's log: every topic of the stack, written through the `mcap` crate.
//!
//! Chunked (1 MiB) and zstd-compressed, with message and chunk indexes and statistics, so that
//! Foxglove and the mcap CLI seek by time. The raw channels are lossless: each message is a batch
//! of consecutive `repr(C)` records ([`avatar_core::record_batch`]), 250 ms of a 1 kHz topic, so
//! that the compressor sees each field as a column (a third smaller than one record per
//! message). Compression runs on the supervisor's thread: it must not take a second core from
//! the simulator and the torque loop.

use std::collections::BTreeMap;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use avatar_core::record_batch::{self, BatchEncoder};
use shm_types::services::{
    CAMERA_REPORT, CAMERA_TARGET, CONSOLE_PEN, CONTROLLER_FEEDBACK, PAPER_CALIBRATION, PEN_TARGET, ROBOT_STATE,
    SIM_TRUTH, VIEWPOINT,
};
use shm_types::{
    CameraReport, CameraTarget, ConsolePen, ControllerFeedback, PaperCalibration, PenTarget, RobotState, SimTruth,
    ViewpointReport,
};

/// The raw channels, one per topic of the stack.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Raw {
    State,
    Truth,
    PenTarget,
    Feedback,
    Calibration,
    CameraTarget,
    Viewpoint,
    CameraReport,
    ConsolePen,
}

/// Topic, Rust type, record size and records per batch (about 250 ms of the topic's rate; one for
/// the calibration, a rare event).
const RAW: [(Raw, &str, &str, usize, usize); 9] = [
    (Raw::State, ROBOT_STATE.name, "shm_types::RobotState", size_of::<RobotState>(), 250),
    (Raw::Truth, SIM_TRUTH.name, "shm_types::SimTruth", size_of::<SimTruth>(), 250),
    (Raw::PenTarget, PEN_TARGET.name, "shm_types::PenTarget", size_of::<PenTarget>(), 50),
    (Raw::Feedback, CONTROLLER_FEEDBACK.name, "shm_types::ControllerFeedback", size_of::<ControllerFeedback>(), 250),
    (Raw::Calibration, PAPER_CALIBRATION.name, "shm_types::PaperCalibration", size_of::<PaperCalibration>(), 1),
    (Raw::CameraTarget, CAMERA_TARGET.name, "shm_types::CameraTarget", size_of::<CameraTarget>(), 8),
    (Raw::Viewpoint, VIEWPOINT.name, "shm_types::ViewpointReport", size_of::<ViewpointReport>(), 8),
    (Raw::CameraReport, CAMERA_REPORT.name, "shm_types::CameraReport", size_of::<CameraReport>(), 8),
    (Raw::ConsolePen, CONSOLE_PEN.name, "shm_types::ConsolePen", size_of::<ConsolePen>(), 50),
];

/// An MCAP error as a person reads it: an I/O error is the OS's own message ("No space left on
/// device"), not the crate's wrapper.
fn mcap_error(e: mcap::McapError) -> String {
    match e {
        mcap::McapError::Io(io) => io.to_string(),
        other => other.to_string(),
    }
}

struct RawChannel {
    id: u16,
    sequence: u32,
    batch: BatchEncoder,
}

pub(crate) struct RunLog {
    mcap: mcap::Writer<BufWriter<std::fs::File>>,
    /// `log.mcap`'s path, for the messages.
    path: PathBuf,
    /// The first write error: from then on messages are dropped (the run stops).
    failed: bool,
    raw: Vec<RawChannel>,
    /// Sequence numbers of the other channels, by channel id.
    sequences: BTreeMap<u16, u32>,
    /// One encoded batch, reused.
    scratch: Vec<u8>,
    period_ns: u64,
}

impl RunLog {
    /// Creates `path` with every channel declared.
    pub(crate) fn create(path: &Path, period_ns: u64) -> Result<Self, String> {
        let file = std::fs::File::create(path).map_err(|e| format!("cannot create {}: {e}", path.display()))?;
        let named = |e: mcap::McapError| format!("writing {}: {}", path.display(), mcap_error(e));
        let mut mcap = mcap::WriteOptions::new()
            .profile("x-avatar")
            .library(concat!("avatar supervisor ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0)
            .create(BufWriter::new(file))
            .map_err(named)?;
        let mut raw = Vec::with_capacity(RAW.len());
        for (i, (kind, topic, ty, size, per_batch)) in RAW.into_iter().enumerate() {
            debug_assert_eq!(kind as usize, i);
            let schema = mcap.add_schema(ty, "", b"").map_err(named)?;
            let meta: BTreeMap<String, String> = [
                ("rust_type", ty.to_string()),
                ("record_size", size.to_string()),
                ("layout", "repr(C), little-endian, see shm-types/tests/layout.rs".into()),
                ("batch", "consecutive records, see avatar-core/src/record_batch.rs".into()),
            ]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect();
            let id = mcap.add_channel(schema, topic, record_batch::ENCODING, &meta).map_err(named)?;
            raw.push(RawChannel { id, sequence: 0, batch: BatchEncoder::new(size, per_batch) });
        }
        Ok(Self {
            mcap,
            path: path.to_path_buf(),
            failed: false,
            raw,
            sequences: BTreeMap::new(),
            scratch: Vec::new(),
            period_ns,
        })
    }

    /// Declares a channel `topic` of messages of `T`, with its schema (a Foxglove well-known
    /// schema or one derived with `foxglove::Encode`).
    pub(crate) fn add_channel<T: foxglove::Encode>(&mut self, topic: &str) -> Result<u16, String> {
        let named = |e: mcap::McapError| format!("writing {}: {}", self.path.display(), mcap_error(e));
        let schema =
            T::get_schema().map_or(Ok(0), |s| self.mcap.add_schema(&s.name, &s.encoding, &s.data)).map_err(named)?;
        let id = self.mcap.add_channel(schema, topic, &T::get_message_encoding(), &BTreeMap::new()).map_err(named)?;
        self.sequences.insert(id, 0);
        Ok(id)
    }

    /// Logs one encoded message on a channel from [`add_channel`](Self::add_channel) at log time
    /// `ns`. Errors as [`record`](Self::record).
    pub(crate) fn message(&mut self, channel: u16, ns: u64, bytes: &[u8]) -> Result<(), String> {
        if self.failed {
            return Ok(());
        }
        let sequence = self.sequences.entry(channel).or_default();
        *sequence += 1;
        let header =
            mcap::records::MessageHeader { channel_id: channel, sequence: *sequence, log_time: ns, publish_time: ns };
        self.mcap.write_to_known_channel(&header, bytes).map_err(|e| {
            self.failed = true;
            format!("writing {}: {}", self.path.display(), mcap_error(e))
        })
    }

    /// Logs one record of `channel` at robot tick `tick`. The first failure is returned, naming
    /// the file; after it the log is left as it is and records are dropped.
    pub(crate) fn record(&mut self, channel: Raw, tick: u64, bytes: &[u8]) -> Result<(), String> {
        if self.failed {
            return Ok(());
        }
        // Log time is the robot's (simulated) time, so lockstep logs are reproducible.
        if self.raw[channel as usize].batch.push(bytes, tick * self.period_ns) {
            self.flush(channel as usize)?;
        }
        Ok(())
    }

    fn flush(&mut self, i: usize) -> Result<(), String> {
        let c = &mut self.raw[i];
        if c.batch.is_empty() {
            return Ok(());
        }
        c.sequence += 1;
        let header = mcap::records::MessageHeader {
            channel_id: c.id,
            sequence: c.sequence,
            log_time: c.batch.first_stamp(),
            publish_time: c.batch.first_stamp(),
        };
        c.batch.finish_into(&mut self.scratch);
        self.mcap.write_to_known_channel(&header, &self.scratch).map_err(|e| {
            self.failed = true;
            format!("writing {}: {}", self.path.display(), mcap_error(e))
        })
    }

    /// Writes the last batches and the summary (indexes, statistics) and flushes the file.
    pub(crate) fn finish(mut self) -> Result<(), String> {
        if !self.failed {
            for i in 0..self.raw.len() {
                self.flush(i)?;
            }
        }
        let named = |e: String| format!("{}: {e}", self.path.display());
        let mut mcap = self.mcap;
        mcap.finish().map_err(|e| named(mcap_error(e)))?;
        mcap.into_inner().flush().map_err(|e| named(e.to_string()))
    }
}
