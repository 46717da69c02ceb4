//! A small MCAP writer and a strict reader for the run log (<https://mcap.dev/spec>, major version 0).
//!
//! The writer produces an **unchunked, uncompressed** file, which the spec allows (its "Multiple
//! Messages with Summary Data" layout):
//!
//! ```text
//! Magic Header [Schema | Channel | Message]* DataEnd    <- data section
//! Schema* Channel* Statistics                            <- summary section, grouped by opcode
//! SummaryOffset*                                         <- summary offset section, one per group
//! Footer Magic
//! ```
//!
//! Schema and Channel records are written into the data section when they are added (so a file cut
//! short by a crash still reads in a streaming reader up to the cut) and repeated in the summary.
//! Both CRCs are computed (CRC-32/IEEE, as zlib): DataEnd's `data_section_crc` covers every byte from
//! the leading magic up to the DataEnd record, the Footer's `summary_crc` every byte from the first
//! summary record through the Footer's `summary_offset_start` field. No Chunk, MessageIndex or
//! ChunkIndex records are written, so readers cannot seek by time; they read the messages in file
//! order, which is fine for a run log (Foxglove, `mcap` CLI and the Python `mcap` reader handle it).
//!
//! Encoding conventions for this project (the caller chooses; the writer does not interpret them):
//!
//! - small, slow topics: schema encoding `"jsonschema"` (schema data: the JSON Schema text) and
//!   message encoding `"json"`;
//! - the 1 kHz binary topics (raw `repr(C)` structs): either no schema (`schema_id` 0) or a Schema
//!   with encoding `""` and empty data whose name is the Rust type, message encoding
//!   `"x-avatar-repr-c"` (the spec asks custom encodings to start with `x-`), and channel metadata
//!   naming the record size and the type, e.g. `[("record_size", "784"), ("rust_type", "shm_types::RobotState")]`.
//!
//! All integers are little-endian; a String is a `u32` byte length and UTF-8; a Map is a `u32`
//! byte length and its entries; every record is `opcode: u8`, `content length: u64`, content.
//!
//! [`McapReader`] reads such a file back (tests, and checks of a run's log): it rejects anything it
//! does not fully understand, and every [`ReadError`] names the byte offset where it went wrong.

// The reader and some accessors are only used by tests outside them.
#![cfg_attr(not(test), allow(dead_code))]

use std::fmt;
use std::io::{self, Write};

/// The 8 bytes that open and close every MCAP file: `0x89 M C A P 0 \r \n`.
pub const MAGIC: [u8; 8] = [0x89, b'M', b'C', b'A', b'P', b'0', b'\r', b'\n'];

/// Record opcodes (spec, "Records").
pub mod op {
    pub const HEADER: u8 = 0x01;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const MESSAGE_INDEX: u8 = 0x07;
    pub const CHUNK_INDEX: u8 = 0x08;
    pub const ATTACHMENT: u8 = 0x09;
    pub const ATTACHMENT_INDEX: u8 = 0x0A;
    pub const STATISTICS: u8 = 0x0B;
    pub const METADATA: u8 = 0x0C;
    pub const METADATA_INDEX: u8 = 0x0D;
    pub const SUMMARY_OFFSET: u8 = 0x0E;
    pub const DATA_END: u8 = 0x0F;
}

/// Bytes before a record's content: opcode (1) and content length (8).
const RECORD_PREFIX: u64 = 9;
/// Content length of a Footer record: summary_start, summary_offset_start, summary_crc.
const FOOTER_LEN: u64 = 8 + 8 + 4;
/// Content length of a Message record without its data: channel_id, sequence, log_time, publish_time.
const MESSAGE_FIXED_LEN: u64 = 2 + 4 + 8 + 8;

// ---------------------------------------------------------------------------------------------
// CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320, init and final XOR 0xFFFFFFFF: zlib's crc32)
// ---------------------------------------------------------------------------------------------

const CRC_TABLE: [u32; 256] = {
    let mut table = [0u32; 256];
    let mut n = 0;
    while n < 256 {
        let mut c = n as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
            k += 1;
        }
        table[n] = c;
        n += 1;
    }
    table
};

/// A running CRC-32/IEEE; `Crc32::new().update(b"123456789").value() == 0xCBF4_3926`.
#[derive(Clone, Copy, Debug)]
pub struct Crc32(u32);

impl Crc32 {
    pub fn new() -> Self {
        Crc32(0xFFFF_FFFF)
    }

    pub fn update(mut self, bytes: &[u8]) -> Self {
        for &b in bytes {
            self.0 = CRC_TABLE[((self.0 ^ b as u32) & 0xFF) as usize] ^ (self.0 >> 8);
        }
        self
    }

    pub fn value(self) -> u32 {
        self.0 ^ 0xFFFF_FFFF
    }
}

/// CRC-32/IEEE of `bytes`.
pub fn crc32(bytes: &[u8]) -> u32 {
    Crc32::new().update(bytes).value()
}

// ---------------------------------------------------------------------------------------------
// Writer
// ---------------------------------------------------------------------------------------------

/// Writes an unchunked MCAP file to `W` (wrap a `File` in a `BufWriter`). Needs no `Seek`: it
/// counts the bytes it writes.
///
/// Schema and channel ids are assigned from 1 in the order they are added. [`McapWriter::finish`]
/// must be called; a writer dropped without it leaves a file with no DataEnd, summary or Footer,
/// whose records up to the last complete one can still be recovered (`mcap recover`).
///
/// `write_message` does not allocate; `add_schema` and `add_channel` do.
pub struct McapWriter<W: Write> {
    w: W,
    /// Bytes written so far, i.e. the offset of the next record.
    pos: u64,
    /// CRC of everything written so far (the data section, leading magic included).
    crc: Crc32,
    /// Serialized Schema records (opcode and length included), index = id - 1.
    schemas: Vec<Vec<u8>>,
    /// Serialized Channel records, index = id - 1.
    channels: Vec<Vec<u8>>,
    /// Messages per channel, index = id - 1.
    channel_message_counts: Vec<u64>,
    message_count: u64,
    message_start_time_ns: u64,
    message_end_time_ns: u64,
}

impl<W: Write> McapWriter<W> {
    /// Writes the leading magic and the Header record.
    ///
    /// `profile`: "" or a custom profile (the spec asks for an `x-` prefix, e.g. `"x-avatar"`);
    /// `library`: the writer's name and version, free text.
    pub fn new(w: W, profile: &str, library: &str) -> io::Result<Self> {
        let mut writer = McapWriter {
            w,
            pos: 0,
            crc: Crc32::new(),
            schemas: Vec::new(),
            channels: Vec::new(),
            channel_message_counts: Vec::new(),
            message_count: 0,
            message_start_time_ns: 0,
            message_end_time_ns: 0,
        };
        writer.put(&MAGIC)?;
        let mut header = Vec::new();
        put_string(&mut header, profile)?;
        put_string(&mut header, library)?;
        writer.put_record(op::HEADER, &header)?;
        Ok(writer)
    }

    /// Writes a Schema record and returns its id (from 1).
    ///
    /// `encoding` "" means "no schema is available" and then `data` must be empty (spec); otherwise
    /// `data` is the schema in that encoding (e.g. `"jsonschema"` and the JSON Schema text).
    /// Fails with `InvalidInput` on non-empty data with an empty encoding, or past 65535 schemas.
    pub fn add_schema(&mut self, name: &str, encoding: &str, data: &[u8]) -> io::Result<u16> {
        if encoding.is_empty() && !data.is_empty() {
            return Err(invalid(format!("schema '{name}': encoding \"\" (no schema) requires empty data")));
        }
        let id = u16::try_from(self.schemas.len() + 1).map_err(|_| invalid("more than 65535 schemas".into()))?;
        let mut content = Vec::with_capacity(2 + 12 + name.len() + encoding.len() + data.len());
        content.extend_from_slice(&id.to_le_bytes());
        put_string(&mut content, name)?;
        put_string(&mut content, encoding)?;
        put_bytes32(&mut content, data)?;
        let record = record_bytes(op::SCHEMA, &content);
        self.put(&record)?;
        self.schemas.push(record);
        Ok(id)
    }

    /// Writes a Channel record and returns its id (from 1).
    ///
    /// `schema_id` is 0 (no schema) or an id returned by [`McapWriter::add_schema`];
    /// `message_encoding` e.g. `"json"` or `"x-avatar-repr-c"`; `metadata` keys must be unique.
    /// Fails with `InvalidInput` on an unknown schema id, a repeated metadata key or past 65535
    /// channels.
    pub fn add_channel(
        &mut self,
        schema_id: u16,
        topic: &str,
        message_encoding: &str,
        metadata: &[(&str, &str)],
    ) -> io::Result<u16> {
        if schema_id as usize > self.schemas.len() {
            return Err(invalid(format!("channel '{topic}': unknown schema id {schema_id}")));
        }
        for (i, (key, _)) in metadata.iter().enumerate() {
            if metadata[..i].iter().any(|(k, _)| k == key) {
                return Err(invalid(format!("channel '{topic}': metadata key '{key}' given twice")));
            }
        }
        let id = u16::try_from(self.channels.len() + 1).map_err(|_| invalid("more than 65535 channels".into()))?;
        let mut content = Vec::new();
        content.extend_from_slice(&id.to_le_bytes());
        content.extend_from_slice(&schema_id.to_le_bytes());
        put_string(&mut content, topic)?;
        put_string(&mut content, message_encoding)?;
        let mut map = Vec::new();
        for (key, value) in metadata {
            put_string(&mut map, key)?;
            put_string(&mut map, value)?;
        }
        put_bytes32(&mut content, &map)?;
        let record = record_bytes(op::CHANNEL, &content);
        self.put(&record)?;
        self.channels.push(record);
        self.channel_message_counts.push(0);
        Ok(id)
    }

    /// Writes a Message record on `channel_id` (an id from [`McapWriter::add_channel`]).
    ///
    /// `sequence`: the publisher's counter (or the recorder's); `log_time_ns`: when it was
    /// recorded; `publish_time_ns`: when it was published (the log time if unknown); both in ns
    /// since an epoch the caller documents. Messages need not be in time order. Fails with
    /// `InvalidInput` on an unknown channel id, and with the underlying writer's errors.
    pub fn write_message(
        &mut self,
        channel_id: u16,
        sequence: u32,
        log_time_ns: u64,
        publish_time_ns: u64,
        data: &[u8],
    ) -> io::Result<()> {
        if channel_id == 0 || channel_id as usize > self.channels.len() {
            return Err(io::Error::new(io::ErrorKind::InvalidInput, "write_message: unknown channel id"));
        }
        let mut head = [0u8; RECORD_PREFIX as usize + MESSAGE_FIXED_LEN as usize];
        head[0] = op::MESSAGE;
        head[1..9].copy_from_slice(&(MESSAGE_FIXED_LEN + data.len() as u64).to_le_bytes());
        head[9..11].copy_from_slice(&channel_id.to_le_bytes());
        head[11..15].copy_from_slice(&sequence.to_le_bytes());
        head[15..23].copy_from_slice(&log_time_ns.to_le_bytes());
        head[23..31].copy_from_slice(&publish_time_ns.to_le_bytes());
        self.put(&head)?;
        self.put(data)?;
        if self.message_count == 0 {
            self.message_start_time_ns = log_time_ns;
            self.message_end_time_ns = log_time_ns;
        } else {
            self.message_start_time_ns = self.message_start_time_ns.min(log_time_ns);
            self.message_end_time_ns = self.message_end_time_ns.max(log_time_ns);
        }
        self.message_count += 1;
        self.channel_message_counts[channel_id as usize - 1] += 1;
        Ok(())
    }

    /// Bytes written so far (the file size if it were cut here).
    pub fn bytes_written(&self) -> u64 {
        self.pos
    }

    /// Messages written so far.
    pub fn message_count(&self) -> u64 {
        self.message_count
    }

    /// Writes DataEnd, the summary section (Schemas, Channels, Statistics), one SummaryOffset per
    /// summary group, the Footer and the closing magic; flushes and returns the inner writer.
    pub fn finish(mut self) -> io::Result<W> {
        let data_section_crc = self.crc.value();
        self.put_record(op::DATA_END, &data_section_crc.to_le_bytes())?;

        let summary_start = self.pos;
        self.crc = Crc32::new();
        let mut offsets: Vec<(u8, u64, u64)> = Vec::new(); // (group_opcode, group_start, group_length)
        let schemas = std::mem::take(&mut self.schemas);
        let channels = std::mem::take(&mut self.channels);
        for (opcode, group) in [(op::SCHEMA, &schemas), (op::CHANNEL, &channels)] {
            let start = self.pos;
            for record in group.iter() {
                self.put(record)?;
            }
            if self.pos > start {
                offsets.push((opcode, start, self.pos - start));
            }
        }

        let mut stats = Vec::new();
        stats.extend_from_slice(&self.message_count.to_le_bytes());
        stats.extend_from_slice(&(schemas.len() as u16).to_le_bytes());
        stats.extend_from_slice(&(channels.len() as u32).to_le_bytes());
        stats.extend_from_slice(&0u32.to_le_bytes()); // attachment_count
        stats.extend_from_slice(&0u32.to_le_bytes()); // metadata_count
        stats.extend_from_slice(&0u32.to_le_bytes()); // chunk_count
        stats.extend_from_slice(&self.message_start_time_ns.to_le_bytes());
        stats.extend_from_slice(&self.message_end_time_ns.to_le_bytes());
        let mut counts = Vec::with_capacity(10 * self.channel_message_counts.len());
        for (i, n) in self.channel_message_counts.iter().enumerate() {
            counts.extend_from_slice(&(i as u16 + 1).to_le_bytes());
            counts.extend_from_slice(&n.to_le_bytes());
        }
        put_bytes32(&mut stats, &counts)?;
        let start = self.pos;
        self.put_record(op::STATISTICS, &stats)?;
        offsets.push((op::STATISTICS, start, self.pos - start));

        let summary_offset_start = self.pos;
        for (opcode, group_start, group_length) in offsets {
            let mut content = [0u8; 17];
            content[0] = opcode;
            content[1..9].copy_from_slice(&group_start.to_le_bytes());
            content[9..17].copy_from_slice(&group_length.to_le_bytes());
            self.put_record(op::SUMMARY_OFFSET, &content)?;
        }

        // Footer: the summary CRC runs through summary_offset_start, so compute it on the way.
        let mut footer = [0u8; RECORD_PREFIX as usize + FOOTER_LEN as usize];
        footer[0] = op::FOOTER;
        footer[1..9].copy_from_slice(&FOOTER_LEN.to_le_bytes());
        footer[9..17].copy_from_slice(&summary_start.to_le_bytes());
        footer[17..25].copy_from_slice(&summary_offset_start.to_le_bytes());
        let summary_crc = self.crc.update(&footer[..25]).value();
        footer[25..29].copy_from_slice(&summary_crc.to_le_bytes());
        self.put(&footer)?;
        self.put(&MAGIC)?;
        self.w.flush()?;
        Ok(self.w)
    }

    fn put(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.w.write_all(bytes)?;
        self.crc = self.crc.update(bytes);
        self.pos += bytes.len() as u64;
        Ok(())
    }

    fn put_record(&mut self, opcode: u8, content: &[u8]) -> io::Result<()> {
        let mut prefix = [0u8; RECORD_PREFIX as usize];
        prefix[0] = opcode;
        prefix[1..].copy_from_slice(&(content.len() as u64).to_le_bytes());
        self.put(&prefix)?;
        self.put(content)
    }
}

fn invalid(message: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, message)
}

fn record_bytes(opcode: u8, content: &[u8]) -> Vec<u8> {
    let mut record = Vec::with_capacity(RECORD_PREFIX as usize + content.len());
    record.push(opcode);
    record.extend_from_slice(&(content.len() as u64).to_le_bytes());
    record.extend_from_slice(content);
    record
}

/// Appends a `u32` byte length and the bytes (the spec's String, Map and length-prefixed Bytes).
fn put_bytes32(out: &mut Vec<u8>, bytes: &[u8]) -> io::Result<()> {
    let len = u32::try_from(bytes.len()).map_err(|_| invalid("field longer than 4 GiB".into()))?;
    out.extend_from_slice(&len.to_le_bytes());
    out.extend_from_slice(bytes);
    Ok(())
}

fn put_string(out: &mut Vec<u8>, s: &str) -> io::Result<()> {
    put_bytes32(out, s.as_bytes())
}

// ---------------------------------------------------------------------------------------------
// Reader
// ---------------------------------------------------------------------------------------------

/// Header record (op 0x01).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Header {
    pub profile: String,
    pub library: String,
}

/// Schema record (op 0x03).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Schema {
    pub id: u16,
    pub name: String,
    pub encoding: String,
    pub data: Vec<u8>,
}

/// Channel record (op 0x04); `metadata` in file order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Channel {
    pub id: u16,
    pub schema_id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub metadata: Vec<(String, String)>,
}

/// Message record (op 0x05); times in ns.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Message {
    pub channel_id: u16,
    pub sequence: u32,
    pub log_time_ns: u64,
    pub publish_time_ns: u64,
    pub data: Vec<u8>,
}

/// Statistics record (op 0x0B); times in ns; `channel_message_counts` in file order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Statistics {
    pub message_count: u64,
    pub schema_count: u16,
    pub channel_count: u32,
    pub attachment_count: u32,
    pub metadata_count: u32,
    pub chunk_count: u32,
    pub message_start_time_ns: u64,
    pub message_end_time_ns: u64,
    pub channel_message_counts: Vec<(u16, u64)>,
}

/// Summary Offset record (op 0x0E): where the summary records with `group_opcode` are.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SummaryOffset {
    pub group_opcode: u8,
    /// Offset from the start of the file of the group's first record.
    pub group_start: u64,
    /// Bytes of all the group's records, prefixes included.
    pub group_length: u64,
}

/// Footer record (op 0x02).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Footer {
    /// Offset of the first summary record; 0 if there is no summary section.
    pub summary_start: u64,
    /// Offset of the first Summary Offset record; 0 if there is none.
    pub summary_offset_start: u64,
    /// CRC-32 from `summary_start` through `summary_offset_start`; 0 if not computed.
    pub summary_crc: u32,
}

/// What went wrong reading an MCAP file, and where.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ReadError {
    /// Byte offset from the start of the file: of the record at fault (its opcode byte), or of the
    /// magic, or of the end of the file when a record is missing.
    pub offset: u64,
    pub kind: ReadErrorKind,
}

/// The kinds of [`ReadError`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ReadErrorKind {
    /// The 8 bytes at `offset` are not the MCAP magic (leading or trailing).
    BadMagic,
    /// The file ends inside the record (or magic) that starts at `offset`; `needed` bytes from
    /// `offset` would have been required.
    Truncated { needed: u64 },
    /// The file ends at `offset` with no Footer record.
    MissingFooter,
    /// A record with `opcode` at a place where the spec does not allow it (`context` says where).
    UnexpectedRecord { opcode: u8, context: &'static str },
    /// A Chunk record: this reader handles only unchunked files.
    ChunkUnsupported,
    /// A field of the record runs past the record's content length (or, for fixed-size records, the
    /// length is wrong).
    BadLength { record: &'static str },
    /// A String field is not UTF-8.
    InvalidUtf8 { record: &'static str },
    /// A stored CRC (`what`: "data section" or "summary") differs from the computed one.
    CrcMismatch { what: &'static str, stored: u32, computed: u32 },
    /// A Schema record with id 0.
    ZeroSchemaId,
    /// A Channel refers to a schema id no earlier Schema record defined.
    UnknownSchema { id: u16 },
    /// A Message (or summary Channel) refers to a channel id no earlier data-section Channel
    /// record defined.
    UnknownChannel { id: u16 },
    /// Statistics list per-channel counts but the summary lacks a copy of Channel `id`, which the
    /// spec then requires.
    MissingSummaryChannel { id: u16 },
    /// Two Schema or Channel records share an id but differ.
    Conflicting { record: &'static str, id: u16 },
    /// A second Statistics record.
    DuplicateStatistics,
    /// Summary records are not grouped by opcode.
    SummaryNotGrouped { opcode: u8 },
    /// A Footer offset field (`field`) does not point where the records are.
    BadFooterOffset { field: &'static str, stored: u64, expected: u64 },
    /// A Summary Offset record for `group_opcode` does not span exactly that group's records.
    BadSummaryOffset { group_opcode: u8 },
    /// A Statistics field disagrees with the records in the file.
    StatisticsMismatch { field: &'static str, stored: u64, counted: u64 },
}

impl fmt::Display for ReadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "MCAP byte {}: ", self.offset)?;
        match &self.kind {
            ReadErrorKind::BadMagic => write!(f, "not the MCAP magic"),
            ReadErrorKind::Truncated { needed } => write!(f, "file ends inside a record of {needed} bytes"),
            ReadErrorKind::MissingFooter => write!(f, "file ends with no Footer record"),
            ReadErrorKind::UnexpectedRecord { opcode, context } => {
                write!(f, "record opcode 0x{opcode:02X} not allowed {context}")
            }
            ReadErrorKind::ChunkUnsupported => write!(f, "Chunk record (only unchunked files are read)"),
            ReadErrorKind::BadLength { record } => write!(f, "{record} record length does not match its fields"),
            ReadErrorKind::InvalidUtf8 { record } => write!(f, "{record} record has a string that is not UTF-8"),
            ReadErrorKind::CrcMismatch { what, stored, computed } => {
                write!(f, "{what} CRC is 0x{stored:08X}, computed 0x{computed:08X}")
            }
            ReadErrorKind::ZeroSchemaId => write!(f, "Schema record with id 0"),
            ReadErrorKind::UnknownSchema { id } => write!(f, "Channel refers to undefined schema {id}"),
            ReadErrorKind::UnknownChannel { id } => write!(f, "refers to undefined channel {id}"),
            ReadErrorKind::MissingSummaryChannel { id } => {
                write!(f, "Statistics count channels but the summary has no copy of Channel {id}")
            }
            ReadErrorKind::Conflicting { record, id } => write!(f, "{record} {id} differs from an earlier one"),
            ReadErrorKind::DuplicateStatistics => write!(f, "second Statistics record"),
            ReadErrorKind::SummaryNotGrouped { opcode } => {
                write!(f, "summary records with opcode 0x{opcode:02X} are not grouped together")
            }
            ReadErrorKind::BadFooterOffset { field, stored, expected } => {
                write!(f, "Footer {field} is {stored}, expected {expected}")
            }
            ReadErrorKind::BadSummaryOffset { group_opcode } => {
                write!(f, "Summary Offset for opcode 0x{group_opcode:02X} does not span that group")
            }
            ReadErrorKind::StatisticsMismatch { field, stored, counted } => {
                write!(f, "Statistics {field} is {stored}, the file has {counted}")
            }
        }
    }
}

impl std::error::Error for ReadError {}

/// An unchunked MCAP file read and checked in full ([`McapReader::from_bytes`]).
///
/// Checks: magic at both ends; Header first; every record length within the file and matching its
/// fields; DataEnd ends the data section and only Schema, Channel, Message, Attachment, Metadata
/// (skipped) and application records (opcode >= 0x80, skipped) come before it; CRCs when non-zero;
/// Schema ids non-zero, Channels and Messages referring to earlier records, repeated records
/// identical; summary records grouped by opcode; Footer offsets and every Summary Offset pointing at
/// the records they name; Statistics agreeing with the records.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct McapReader {
    pub header: Header,
    /// Data-section Schema records, in file order.
    pub schemas: Vec<Schema>,
    /// Data-section Channel records, in file order.
    pub channels: Vec<Channel>,
    /// Messages in file order.
    pub messages: Vec<Message>,
    /// The summary's Statistics record, if any.
    pub statistics: Option<Statistics>,
    pub summary_offsets: Vec<SummaryOffset>,
    /// DataEnd's stored CRC (0: not computed).
    pub data_section_crc: u32,
    /// Offset of the DataEnd record.
    pub data_end_offset: u64,
    pub footer: Footer,
}

/// One record: its offset, opcode and content.
struct Record<'a> {
    offset: u64,
    opcode: u8,
    content: &'a [u8],
}

/// Splits `bytes[pos..]` into its next record.
fn next_record(bytes: &[u8], pos: usize) -> Result<Record<'_>, ReadError> {
    let offset = pos as u64;
    let rest = &bytes[pos..];
    if rest.len() < RECORD_PREFIX as usize {
        return Err(ReadError { offset, kind: ReadErrorKind::Truncated { needed: RECORD_PREFIX } });
    }
    let len = u64::from_le_bytes(rest[1..9].try_into().unwrap());
    let total = len.saturating_add(RECORD_PREFIX);
    if total > rest.len() as u64 {
        return Err(ReadError { offset, kind: ReadErrorKind::Truncated { needed: total } });
    }
    Ok(Record { offset, opcode: rest[0], content: &rest[9..total as usize] })
}

/// A cursor over a record's content that reports errors at the record's offset.
struct Fields<'a> {
    bytes: &'a [u8],
    offset: u64,
    record: &'static str,
}

impl<'a> Fields<'a> {
    fn new(r: &Record<'a>, record: &'static str) -> Self {
        Fields { bytes: r.content, offset: r.offset, record }
    }

    fn err(&self, kind: ReadErrorKind) -> ReadError {
        ReadError { offset: self.offset, kind }
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], ReadError> {
        if self.bytes.len() < n {
            return Err(self.err(ReadErrorKind::BadLength { record: self.record }));
        }
        let (head, tail) = self.bytes.split_at(n);
        self.bytes = tail;
        Ok(head)
    }

    fn u8(&mut self) -> Result<u8, ReadError> {
        Ok(self.take(1)?[0])
    }
    fn u16(&mut self) -> Result<u16, ReadError> {
        Ok(u16::from_le_bytes(self.take(2)?.try_into().unwrap()))
    }
    fn u32(&mut self) -> Result<u32, ReadError> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    fn u64(&mut self) -> Result<u64, ReadError> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }

    /// `u32` length-prefixed bytes (the spec's String, Map, Bytes fields).
    fn bytes32(&mut self) -> Result<&'a [u8], ReadError> {
        let n = self.u32()? as usize;
        self.take(n)
    }

    fn string(&mut self) -> Result<String, ReadError> {
        let b = self.bytes32()?;
        String::from_utf8(b.to_vec()).map_err(|_| self.err(ReadErrorKind::InvalidUtf8 { record: self.record }))
    }

    /// A sub-cursor over a length-prefixed map.
    fn map(&mut self) -> Result<Fields<'a>, ReadError> {
        Ok(Fields { bytes: self.bytes32()?, offset: self.offset, record: self.record })
    }

    /// For records that end with a variable field: no bytes may be left.
    fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }
}

fn parse_schema(r: &Record) -> Result<Schema, ReadError> {
    let mut f = Fields::new(r, "Schema");
    let schema = Schema { id: f.u16()?, name: f.string()?, encoding: f.string()?, data: f.bytes32()?.to_vec() };
    if schema.id == 0 {
        return Err(f.err(ReadErrorKind::ZeroSchemaId));
    }
    Ok(schema)
}

fn parse_channel(r: &Record) -> Result<Channel, ReadError> {
    let mut f = Fields::new(r, "Channel");
    let (id, schema_id, topic, message_encoding) = (f.u16()?, f.u16()?, f.string()?, f.string()?);
    let mut map = f.map()?;
    let mut metadata = Vec::new();
    while !map.is_empty() {
        metadata.push((map.string()?, map.string()?));
    }
    Ok(Channel { id, schema_id, topic, message_encoding, metadata })
}

fn parse_statistics(r: &Record) -> Result<Statistics, ReadError> {
    let mut f = Fields::new(r, "Statistics");
    let mut s = Statistics {
        message_count: f.u64()?,
        schema_count: f.u16()?,
        channel_count: f.u32()?,
        attachment_count: f.u32()?,
        metadata_count: f.u32()?,
        chunk_count: f.u32()?,
        message_start_time_ns: f.u64()?,
        message_end_time_ns: f.u64()?,
        channel_message_counts: Vec::new(),
    };
    let mut map = f.map()?;
    while !map.is_empty() {
        s.channel_message_counts.push((map.u16()?, map.u64()?));
    }
    Ok(s)
}

impl McapReader {
    /// Reads and checks a whole file held in memory (`std::fs::read(path)`).
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, ReadError> {
        let at = |offset: usize, kind| ReadError { offset: offset as u64, kind };
        if bytes.len() < MAGIC.len() {
            return Err(at(0, ReadErrorKind::Truncated { needed: MAGIC.len() as u64 }));
        }
        if bytes[..8] != MAGIC {
            return Err(at(0, ReadErrorKind::BadMagic));
        }
        let mut pos = 8;

        // Header.
        let r = next_record(bytes, pos)?;
        if r.opcode != op::HEADER {
            return Err(at(
                pos,
                ReadErrorKind::UnexpectedRecord { opcode: r.opcode, context: "first (Header expected)" },
            ));
        }
        let mut f = Fields::new(&r, "Header");
        let header = Header { profile: f.string()?, library: f.string()? };
        pos += RECORD_PREFIX as usize + r.content.len();

        // Data section, up to DataEnd.
        let mut schemas: Vec<Schema> = Vec::new();
        let mut channels: Vec<Channel> = Vec::new();
        let mut messages = Vec::new();
        let (mut attachments, mut metadata_records) = (0u64, 0u64);
        let (data_end_offset, data_section_crc, data_end_size) = loop {
            if pos == bytes.len() {
                return Err(at(pos, ReadErrorKind::MissingFooter));
            }
            let r = next_record(bytes, pos)?;
            match r.opcode {
                op::SCHEMA => {
                    let s = parse_schema(&r)?;
                    match schemas.iter().find(|x| x.id == s.id) {
                        Some(x) if *x != s => {
                            return Err(at(pos, ReadErrorKind::Conflicting { record: "Schema", id: s.id }));
                        }
                        Some(_) => {}
                        None => schemas.push(s),
                    }
                }
                op::CHANNEL => {
                    let c = parse_channel(&r)?;
                    if c.schema_id != 0 && !schemas.iter().any(|s| s.id == c.schema_id) {
                        return Err(at(pos, ReadErrorKind::UnknownSchema { id: c.schema_id }));
                    }
                    match channels.iter().find(|x| x.id == c.id) {
                        Some(x) if *x != c => {
                            return Err(at(pos, ReadErrorKind::Conflicting { record: "Channel", id: c.id }));
                        }
                        Some(_) => {}
                        None => channels.push(c),
                    }
                }
                op::MESSAGE => {
                    let mut f = Fields::new(&r, "Message");
                    let m = Message {
                        channel_id: f.u16()?,
                        sequence: f.u32()?,
                        log_time_ns: f.u64()?,
                        publish_time_ns: f.u64()?,
                        data: f.bytes.to_vec(),
                    };
                    if !channels.iter().any(|c| c.id == m.channel_id) {
                        return Err(at(pos, ReadErrorKind::UnknownChannel { id: m.channel_id }));
                    }
                    messages.push(m);
                }
                op::DATA_END => {
                    let mut f = Fields::new(&r, "DataEnd");
                    break (pos, f.u32()?, RECORD_PREFIX as usize + r.content.len());
                }
                op::CHUNK => return Err(at(pos, ReadErrorKind::ChunkUnsupported)),
                op::ATTACHMENT => attachments += 1,
                op::METADATA => metadata_records += 1,
                op::MESSAGE_INDEX => {}
                0x80..=0xFF => {}
                other => {
                    return Err(at(
                        pos,
                        ReadErrorKind::UnexpectedRecord { opcode: other, context: "in the data section" },
                    ));
                }
            }
            pos += RECORD_PREFIX as usize + r.content.len();
        };
        if data_section_crc != 0 {
            let computed = crc32(&bytes[..data_end_offset]);
            if computed != data_section_crc {
                let kind = ReadErrorKind::CrcMismatch { what: "data section", stored: data_section_crc, computed };
                return Err(at(data_end_offset, kind));
            }
        }
        pos += data_end_size;

        // Summary and summary offset sections, up to the Footer.
        let summary_first = pos;
        let mut summary: Vec<(usize, u8, usize)> = Vec::new(); // (offset, opcode, record size)
        let mut statistics = None;
        let mut summary_channels: Vec<u16> = Vec::new();
        let mut summary_offsets: Vec<(usize, SummaryOffset)> = Vec::new();
        let (footer_offset, footer) = loop {
            if pos == bytes.len() {
                return Err(at(pos, ReadErrorKind::MissingFooter));
            }
            let r = next_record(bytes, pos)?;
            let size = RECORD_PREFIX as usize + r.content.len();
            if r.opcode == op::FOOTER {
                if r.content.len() as u64 != FOOTER_LEN {
                    return Err(at(pos, ReadErrorKind::BadLength { record: "Footer" }));
                }
                let mut f = Fields::new(&r, "Footer");
                break (pos, Footer { summary_start: f.u64()?, summary_offset_start: f.u64()?, summary_crc: f.u32()? });
            }
            if r.opcode == op::SUMMARY_OFFSET {
                let mut f = Fields::new(&r, "SummaryOffset");
                let o = SummaryOffset { group_opcode: f.u8()?, group_start: f.u64()?, group_length: f.u64()? };
                summary_offsets.push((pos, o));
            } else {
                if !summary_offsets.is_empty() {
                    let context = "after Summary Offset records";
                    return Err(at(pos, ReadErrorKind::UnexpectedRecord { opcode: r.opcode, context }));
                }
                if let Some(&(_, last, _)) = summary.last()
                    && last != r.opcode
                    && summary.iter().any(|&(_, o, _)| o == r.opcode)
                {
                    return Err(at(pos, ReadErrorKind::SummaryNotGrouped { opcode: r.opcode }));
                }
                match r.opcode {
                    op::SCHEMA => {
                        let s = parse_schema(&r)?;
                        if schemas.iter().find(|x| x.id == s.id) != Some(&s) {
                            return Err(at(pos, ReadErrorKind::Conflicting { record: "Schema", id: s.id }));
                        }
                    }
                    op::CHANNEL => {
                        let c = parse_channel(&r)?;
                        match channels.iter().find(|x| x.id == c.id) {
                            None => return Err(at(pos, ReadErrorKind::UnknownChannel { id: c.id })),
                            Some(x) if *x != c => {
                                return Err(at(pos, ReadErrorKind::Conflicting { record: "Channel", id: c.id }));
                            }
                            Some(_) => summary_channels.push(c.id),
                        }
                    }
                    op::STATISTICS => {
                        if statistics.is_some() {
                            return Err(at(pos, ReadErrorKind::DuplicateStatistics));
                        }
                        statistics = Some((pos, parse_statistics(&r)?));
                    }
                    op::CHUNK_INDEX | op::ATTACHMENT_INDEX | op::METADATA_INDEX | 0x80..=0xFF => {}
                    other => {
                        let context = "in the summary section";
                        return Err(at(pos, ReadErrorKind::UnexpectedRecord { opcode: other, context }));
                    }
                }
                summary.push((pos, r.opcode, size));
            }
            pos += size;
        };
        if bytes.len() - pos - RECORD_PREFIX as usize - FOOTER_LEN as usize != MAGIC.len() {
            let end = footer_offset + (RECORD_PREFIX + FOOTER_LEN) as usize;
            return Err(if bytes.len() - end < MAGIC.len() {
                at(end, ReadErrorKind::Truncated { needed: MAGIC.len() as u64 })
            } else {
                at(end, ReadErrorKind::BadMagic)
            });
        }
        if bytes[bytes.len() - 8..] != MAGIC {
            return Err(at(bytes.len() - 8, ReadErrorKind::BadMagic));
        }

        // Footer offsets and CRC.
        let footer_err = |field, stored, expected: usize| {
            at(footer_offset, ReadErrorKind::BadFooterOffset { field, stored, expected: expected as u64 })
        };
        let expected_summary_start = if summary.is_empty() && summary_offsets.is_empty() { 0 } else { summary_first };
        if footer.summary_start != expected_summary_start as u64 {
            return Err(footer_err("summary_start", footer.summary_start, expected_summary_start));
        }
        let expected_offset_start = summary_offsets.first().map_or(0, |&(o, _)| o);
        if footer.summary_offset_start != expected_offset_start as u64 {
            return Err(footer_err("summary_offset_start", footer.summary_offset_start, expected_offset_start));
        }
        if footer.summary_crc != 0 {
            let from = if expected_summary_start == 0 { footer_offset } else { expected_summary_start };
            let computed = crc32(&bytes[from..footer_offset + 25]);
            if computed != footer.summary_crc {
                let kind = ReadErrorKind::CrcMismatch { what: "summary", stored: footer.summary_crc, computed };
                return Err(at(footer_offset, kind));
            }
        }

        // Every Summary Offset spans exactly the records of its group. An empty group (the Python
        // writer lists one for absent Chunk Indexes) has length 0 and starts inside the summary.
        let summary_end = summary_offsets.first().map_or(footer_offset, |&(o, _)| o) as u64;
        for &(offset, o) in &summary_offsets {
            let group: Vec<_> = summary.iter().filter(|&&(_, op, _)| op == o.group_opcode).collect();
            let length: usize = group.iter().map(|&&(_, _, size)| size).sum();
            let start_ok = match group.first() {
                Some(&&(p, _, _)) => p as u64 == o.group_start,
                None => (summary_first as u64..=summary_end).contains(&o.group_start),
            };
            if !start_ok || length as u64 != o.group_length {
                return Err(at(offset, ReadErrorKind::BadSummaryOffset { group_opcode: o.group_opcode }));
            }
        }

        // Statistics against the records.
        if let Some((offset, s)) = &statistics {
            let mismatch = |field, stored: u64, counted: u64| {
                if stored == counted {
                    Ok(())
                } else {
                    Err(at(*offset, ReadErrorKind::StatisticsMismatch { field, stored, counted }))
                }
            };
            mismatch("message_count", s.message_count, messages.len() as u64)?;
            mismatch("schema_count", s.schema_count as u64, schemas.len() as u64)?;
            mismatch("channel_count", s.channel_count as u64, channels.len() as u64)?;
            mismatch("attachment_count", s.attachment_count as u64, attachments)?;
            mismatch("metadata_count", s.metadata_count as u64, metadata_records)?;
            mismatch("chunk_count", s.chunk_count as u64, 0)?;
            let start = messages.iter().map(|m| m.log_time_ns).min().unwrap_or(0);
            let end = messages.iter().map(|m| m.log_time_ns).max().unwrap_or(0);
            mismatch("message_start_time", s.message_start_time_ns, start)?;
            mismatch("message_end_time", s.message_end_time_ns, end)?;
            if !s.channel_message_counts.is_empty() {
                for c in &channels {
                    if !summary_channels.contains(&c.id) {
                        return Err(at(*offset, ReadErrorKind::MissingSummaryChannel { id: c.id }));
                    }
                }
                let mut listed = 0;
                for &(id, n) in &s.channel_message_counts {
                    let counted = messages.iter().filter(|m| m.channel_id == id).count() as u64;
                    if !channels.iter().any(|c| c.id == id) {
                        return Err(at(*offset, ReadErrorKind::UnknownChannel { id }));
                    }
                    mismatch("channel_message_counts", n, counted)?;
                    listed += n;
                }
                mismatch("channel_message_counts total", listed, messages.len() as u64)?;
            }
        }

        Ok(McapReader {
            header,
            schemas,
            channels,
            messages,
            statistics: statistics.map(|(_, s)| s),
            summary_offsets: summary_offsets.into_iter().map(|(_, o)| o).collect(),
            data_section_crc,
            data_end_offset: data_end_offset as u64,
            footer,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two schemas (JSON Schema and "none"), three channels (JSON; binary with metadata; no
    /// schema), messages interleaved and not in time order.
    fn sample() -> (Vec<u8>, Vec<Message>) {
        let mut w = McapWriter::new(Vec::new(), "x-avatar", "avatar-test").unwrap();
        let json = w.add_schema("RunEvent", "jsonschema", br#"{"type":"object"}"#).unwrap();
        let raw = w.add_schema("shm_types::RobotState", "", b"").unwrap();
        let events = w.add_channel(json, "/events", "json", &[]).unwrap();
        let states =
            w.add_channel(raw, "/robot_state", "x-avatar-repr-c", &[("record_size", "8"), ("rust_type", "X")]).unwrap();
        let loose = w.add_channel(0, "/loose", "x-bytes", &[]).unwrap();
        let mut expected = Vec::new();
        let mut put = |w: &mut McapWriter<Vec<u8>>, ch: u16, seq: u32, t: u64, data: &[u8]| {
            w.write_message(ch, seq, t, t + 7, data).unwrap();
            let m =
                Message { channel_id: ch, sequence: seq, log_time_ns: t, publish_time_ns: t + 7, data: data.to_vec() };
            expected.push(m);
        };
        put(&mut w, events, 0, 5_000, br#"{"event":"start"}"#);
        for i in 0..10u32 {
            put(&mut w, states, i, 1_000_000 * (i as u64 + 1), &(i as u64 * 3).to_le_bytes());
        }
        put(&mut w, loose, 99, 4_000, b""); // earliest log time, written late, empty payload
        put(&mut w, events, 1, 20_000_000, br#"{"event":"stop"}"#);
        (w.finish().unwrap(), expected)
    }

    #[test]
    fn crc32_matches_the_standard_check_value() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
    }

    #[test]
    fn round_trip_keeps_records_content_order_and_times() {
        let (bytes, expected) = sample();
        let r = McapReader::from_bytes(&bytes).unwrap();
        assert_eq!(r.header, Header { profile: "x-avatar".into(), library: "avatar-test".into() });
        assert_eq!(r.schemas.len(), 2);
        assert_eq!((r.schemas[0].id, r.schemas[0].encoding.as_str()), (1, "jsonschema"));
        assert_eq!(r.schemas[0].data, br#"{"type":"object"}"#);
        assert_eq!((r.schemas[1].name.as_str(), r.schemas[1].data.len()), ("shm_types::RobotState", 0));
        let topics: Vec<_> = r.channels.iter().map(|c| (c.id, c.schema_id, c.topic.as_str())).collect();
        assert_eq!(topics, [(1, 1, "/events"), (2, 2, "/robot_state"), (3, 0, "/loose")]);
        assert_eq!(r.channels[1].message_encoding, "x-avatar-repr-c");
        let meta = [("record_size".to_string(), "8".to_string()), ("rust_type".to_string(), "X".to_string())];
        assert_eq!(r.channels[1].metadata, meta);
        assert_eq!(r.messages, expected);
    }

    #[test]
    fn statistics_count_messages_per_channel_and_span_log_times() {
        let (bytes, _) = sample();
        let s = McapReader::from_bytes(&bytes).unwrap().statistics.unwrap();
        assert_eq!((s.message_count, s.schema_count, s.channel_count), (13, 2, 3));
        assert_eq!((s.attachment_count, s.metadata_count, s.chunk_count), (0, 0, 0));
        assert_eq!((s.message_start_time_ns, s.message_end_time_ns), (4_000, 20_000_000));
        assert_eq!(s.channel_message_counts, [(1, 2), (2, 10), (3, 1)]);
    }

    /// Offsets computed here from record sizes, not by the reader.
    #[test]
    fn footer_and_summary_offsets_point_at_their_records() {
        let (bytes, expected) = sample();
        let rec = |content: usize| 9 + content;
        let s = |text: &str| 4 + text.len();
        let header = rec(s("x-avatar") + s("avatar-test"));
        let schemas = rec(2 + s("RunEvent") + s("jsonschema") + s(r#"{"type":"object"}"#))
            + rec(2 + s("shm_types::RobotState") + s("") + 4);
        let meta = 4 + s("record_size") + s("8") + s("rust_type") + s("X");
        let channels = rec(4 + s("/events") + s("json") + 4)
            + rec(4 + s("/robot_state") + s("x-avatar-repr-c") + meta)
            + rec(4 + s("/loose") + s("x-bytes") + 4);
        let messages: usize = expected.iter().map(|m| rec(22 + m.data.len())).sum();
        let data_end = 8 + header + schemas + channels + messages;
        let summary_start = data_end + rec(4);
        let statistics = rec(8 + 2 + 4 * 4 + 8 + 8 + 4 + 3 * 10);
        let summary_offset_start = summary_start + schemas + channels + statistics;
        let footer_at = summary_offset_start + 3 * rec(17);
        assert_eq!(bytes.len(), footer_at + rec(20) + 8);

        assert_eq!(bytes[data_end], op::DATA_END);
        assert_eq!(
            u32::from_le_bytes(bytes[data_end + 9..data_end + 13].try_into().unwrap()),
            crc32(&bytes[..data_end])
        );
        assert_eq!(bytes[footer_at], op::FOOTER);
        let u64_at = |i: usize| u64::from_le_bytes(bytes[i..i + 8].try_into().unwrap());
        assert_eq!(u64_at(footer_at + 9), summary_start as u64);
        assert_eq!(u64_at(footer_at + 17), summary_offset_start as u64);
        let summary_crc = u32::from_le_bytes(bytes[footer_at + 25..footer_at + 29].try_into().unwrap());
        assert_eq!(summary_crc, crc32(&bytes[summary_start..footer_at + 25]));
        let groups = [
            (op::SCHEMA, summary_start, schemas),
            (op::CHANNEL, summary_start + schemas, channels),
            (op::STATISTICS, summary_start + schemas + channels, statistics),
        ];
        for (i, (opcode, start, length)) in groups.into_iter().enumerate() {
            let at = summary_offset_start + i * rec(17);
            assert_eq!((bytes[at], bytes[at + 9]), (op::SUMMARY_OFFSET, opcode));
            assert_eq!((u64_at(at + 10), u64_at(at + 18)), (start as u64, length as u64));
            assert_eq!(bytes[start], opcode);
        }
        assert_eq!(bytes[..8], MAGIC);
        assert_eq!(bytes[bytes.len() - 8..], MAGIC);

        let r = McapReader::from_bytes(&bytes).unwrap();
        assert_eq!(r.data_end_offset, data_end as u64);
        assert_eq!(
            r.footer,
            Footer {
                summary_start: summary_start as u64,
                summary_offset_start: summary_offset_start as u64,
                summary_crc
            }
        );
    }

    #[test]
    fn every_truncation_is_an_error_naming_where_the_file_ends() {
        let (bytes, _) = sample();
        for len in 0..bytes.len() {
            assert!(McapReader::from_bytes(&bytes[..len]).is_err(), "prefix of {len} bytes accepted");
        }
        // Cut inside the second message: reported at that message's offset.
        let r = McapReader::from_bytes(&bytes).unwrap();
        let header_and_defs = r.data_end_offset as usize - r.messages.iter().map(|m| 31 + m.data.len()).sum::<usize>();
        let second = header_and_defs + 31 + r.messages[0].data.len();
        let err = McapReader::from_bytes(&bytes[..second + 20]).unwrap_err();
        assert_eq!(err, ReadError { offset: second as u64, kind: ReadErrorKind::Truncated { needed: 31 + 8 } });
        // Cut between two records (a crash mid-run): no Footer, at the cut.
        let err = McapReader::from_bytes(&bytes[..second]).unwrap_err();
        assert_eq!(err, ReadError { offset: second as u64, kind: ReadErrorKind::MissingFooter });
        assert_eq!(err.to_string(), format!("MCAP byte {second}: file ends with no Footer record"));
    }

    #[test]
    fn every_flipped_byte_is_detected_and_a_payload_flip_is_reported_at_data_end() {
        let (bytes, _) = sample();
        for i in 0..bytes.len() {
            let mut bad = bytes.clone();
            bad[i] ^= 0xFF;
            assert!(McapReader::from_bytes(&bad).is_err(), "flipped byte {i} accepted");
        }
        let r = McapReader::from_bytes(&bytes).unwrap();
        let mut bad = bytes.clone();
        bad[r.data_end_offset as usize - 1] ^= 0x01; // the last message's last payload byte
        let err = McapReader::from_bytes(&bad).unwrap_err();
        assert_eq!(err.offset, r.data_end_offset);
        assert!(matches!(err.kind, ReadErrorKind::CrcMismatch { what: "data section", .. }), "{err}");
    }

    #[test]
    fn zero_crcs_mean_not_computed() {
        let (mut bytes, _) = sample();
        let r = McapReader::from_bytes(&bytes).unwrap();
        let d = r.data_end_offset as usize;
        bytes[d + 9..d + 13].fill(0);
        let f = bytes.len() - 8 - 29;
        bytes[f + 25..f + 29].fill(0);
        let r = McapReader::from_bytes(&bytes).unwrap();
        assert_eq!((r.data_section_crc, r.footer.summary_crc), (0, 0));
        bytes[d - 1] ^= 0x01; // last payload byte: no longer detectable
        assert!(McapReader::from_bytes(&bytes).is_ok());
    }

    #[test]
    fn a_summary_offset_pointing_elsewhere_is_reported_at_its_record() {
        let (mut bytes, _) = sample();
        let r = McapReader::from_bytes(&bytes).unwrap();
        let at = r.footer.summary_offset_start as usize + 9 + 17; // second Summary Offset: Channel group
        assert_eq!(bytes[at + 9], op::CHANNEL);
        bytes[at + 10] += 1; // group_start one byte late
        let f = bytes.len() - 8 - 29;
        bytes[f + 25..f + 29].fill(0); // so that the summary CRC does not catch it first
        let err = McapReader::from_bytes(&bytes).unwrap_err();
        assert_eq!(
            err,
            ReadError { offset: at as u64, kind: ReadErrorKind::BadSummaryOffset { group_opcode: op::CHANNEL } }
        );
    }

    #[test]
    fn an_empty_log_is_valid() {
        let bytes = McapWriter::new(Vec::new(), "", "t").unwrap().finish().unwrap();
        let r = McapReader::from_bytes(&bytes).unwrap();
        assert!(r.schemas.is_empty() && r.channels.is_empty() && r.messages.is_empty());
        let s = r.statistics.unwrap();
        assert_eq!((s.message_count, s.schema_count, s.channel_count), (0, 0, 0));
        assert_eq!((s.message_start_time_ns, s.message_end_time_ns), (0, 0));
        assert!(s.channel_message_counts.is_empty());
        assert_eq!(r.summary_offsets.len(), 1);

        // Channels but no messages: every channel listed with a count of 0.
        let mut w = McapWriter::new(Vec::new(), "", "t").unwrap();
        w.add_channel(0, "/a", "x-bytes", &[]).unwrap();
        w.add_channel(0, "/b", "x-bytes", &[]).unwrap();
        let r = McapReader::from_bytes(&w.finish().unwrap()).unwrap();
        assert_eq!(r.statistics.unwrap().channel_message_counts, [(1, 0), (2, 0)]);
    }

    #[test]
    fn the_writer_refuses_undefined_ids_and_repeated_keys() {
        let mut w = McapWriter::new(Vec::new(), "", "t").unwrap();
        assert_eq!(w.add_channel(1, "/a", "json", &[]).unwrap_err().kind(), io::ErrorKind::InvalidInput);
        let ch = w.add_channel(0, "/a", "json", &[]).unwrap();
        assert_eq!(w.write_message(ch + 1, 0, 0, 0, b"{}").unwrap_err().kind(), io::ErrorKind::InvalidInput);
        assert_eq!(w.write_message(0, 0, 0, 0, b"{}").unwrap_err().kind(), io::ErrorKind::InvalidInput);
        assert!(w.add_channel(0, "/b", "json", &[("k", "1"), ("k", "2")]).is_err());
        assert!(w.add_schema("S", "", b"not empty").is_err());
        let before = w.bytes_written();
        w.write_message(ch, 0, 0, 0, b"{}").unwrap();
        assert_eq!(w.bytes_written() - before, 9 + 22 + 2);
        assert_eq!(w.message_count(), 1);
        let r = McapReader::from_bytes(&w.finish().unwrap()).unwrap();
        assert_eq!(r.channels.len(), 1);
        assert_eq!(r.messages.len(), 1);
    }

    /// A file written by the Python `mcap` package (1.6.0, `Writer(use_chunking=False,
    /// compression=NONE, enable_data_crcs=True)`): one JSON Schema, channel /a (schema 1,
    /// metadata k=v) and /b (no schema), three messages. Its writer lists an empty Chunk Index group.
    #[test]
    fn reads_a_file_written_by_the_python_mcap_writer() {
        let hex = concat!(
            "894d434150300d0a011d0000000000000004000000782d707911000000707974686f6e206d63617020312e362e30032a0000",
            "0000000000010001000000530a0000006a736f6e736368656d61110000007b2274797065223a226f626a656374227d042000",
            "00000000000001000100020000002f61040000006a736f6e0a000000010000006b0100000076041900000000000000020000",
            "00020000002f6207000000782d627974657300000000051d0000000000000001000700000064000000000000005a00000000",
            "0000007b2269223a307d051800000000000000020000000000320000000000000032000000000000000102051d0000000000",
            "000001000800000065000000000000005b000000000000007b2269223a317d0f04000000000000005c7bc67e032a00000000",
            "000000010001000000530a0000006a736f6e736368656d61110000007b2274797065223a226f626a656374227d0420000000",
            "0000000001000100020000002f61040000006a736f6e0a000000010000006b01000000760419000000000000000200000002",
            "0000002f6207000000782d6279746573000000000b4200000000000000030000000000000001000200000000000000000000",
            "0000000000320000000000000065000000000000001400000001000200000000000000020001000000000000000e11000000",
            "0000000003260100000000000033000000000000000e11000000000000000459010000000000004b000000000000000e1100",
            "0000000000000ba4010000000000004b000000000000000e110000000000000008ef0100000000000000000000000000000e",
            "11000000000000000aef0100000000000000000000000000000e11000000000000000def0100000000000000000000000000",
            "000214000000000000002601000000000000ef01000000000000e683f2a2894d434150300d0a",
        );
        let bytes: Vec<u8> =
            (0..hex.len()).step_by(2).map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap()).collect();
        let r = McapReader::from_bytes(&bytes).unwrap();
        assert_eq!(r.header, Header { profile: "x-py".into(), library: "python mcap 1.6.0".into() });
        assert_eq!(
            r.schemas,
            [Schema { id: 1, name: "S".into(), encoding: "jsonschema".into(), data: br#"{"type":"object"}"#.to_vec() }]
        );
        let channels: Vec<_> =
            r.channels.iter().map(|c| (c.id, c.schema_id, c.topic.as_str(), c.metadata.len())).collect();
        assert_eq!(channels, [(1, 1, "/a", 1), (2, 0, "/b", 0)]);
        let messages: Vec<_> = r
            .messages
            .iter()
            .map(|m| (m.channel_id, m.sequence, m.log_time_ns, m.publish_time_ns, &m.data[..]))
            .collect();
        assert_eq!(
            messages,
            [(1, 7, 100, 90, &br#"{"i":0}"#[..]), (2, 0, 50, 50, &[1u8, 2][..]), (1, 8, 101, 91, &br#"{"i":1}"#[..])]
        );
        let s = r.statistics.unwrap();
        assert_eq!((s.message_count, s.message_start_time_ns, s.message_end_time_ns), (3, 50, 101));
        assert_eq!(s.channel_message_counts, [(1, 2), (2, 1)]);
        assert_ne!(r.data_section_crc, 0);
        assert_ne!(r.footer.summary_crc, 0);
    }
}
