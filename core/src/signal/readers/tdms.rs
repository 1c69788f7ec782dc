//! NI TDMS (LabVIEW): segments of a 28-byte lead-in (`TDSm`, the table of contents, the
//! version, the offsets of the next segment and of the raw data), metadata (objects by path
//! `/'group'/'channel'`, their raw data index and properties) and raw data, in chunks,
//! contiguous per channel or interleaved. Little- or big-endian per segment.
//!
//! Read: every numeric data type (integers, single and double floats, with or without unit),
//! booleans as 0 and 1; objects that reuse the previous segment's index; segments without
//! metadata that repeat the previous layout. Channels of strings, timestamps and complex or
//! extended floats are left out. DAQmx raw data is refused. The properties `wf_increment`
//! (s, the sample rate is its inverse), `wf_start_time` and `unit_string` give each channel's
//! rate, start time and unit.
//!
//! The file is walked twice: the metadata first, so that every channel's samples are allocated
//! once at their final length, then the raw data. From a file on disk
//! ([`super::read_recording_file`]) the raw data is read a segment at a time, so the peak
//! memory is the samples and one segment, not the file beside them.

use std::borrow::Cow;
use std::collections::HashMap;

use super::bytes::{ByteCursor, Numeric};
use super::recording::{RecordedChannel, Recording};
use super::{ReadError, ReadOptions};

const LEAD_IN: usize = 28;
const TOC_META_DATA: u32 = 1 << 1;
const TOC_NEW_OBJ_LIST: u32 = 1 << 2;
const TOC_RAW_DATA: u32 = 1 << 3;
const TOC_INTERLEAVED: u32 = 1 << 5;
const TOC_BIG_ENDIAN: u32 = 1 << 6;
const TOC_DAQMX: u32 = 1 << 7;
/// Seconds from 1904-01-01 (LabVIEW's epoch) to 1970-01-01.
const LABVIEW_EPOCH_TO_UNIX_S: i64 = 2_082_844_800;

/// A TDMS data type, as far as this reader tells them apart.
#[derive(Debug, Clone, Copy, PartialEq)]
enum DataType {
    Number(Numeric),
    Bool,
    /// Read past, not kept: strings (size per chunk from the index), timestamps, complex and
    /// extended floats.
    Skipped {
        size: usize,
    },
    String,
}

impl DataType {
    fn from_code(code: u32) -> Option<Self> {
        Some(match code {
            1 => Self::Number(Numeric::I8),
            2 => Self::Number(Numeric::I16),
            3 => Self::Number(Numeric::I32),
            4 => Self::Number(Numeric::I64),
            5 => Self::Number(Numeric::U8),
            6 => Self::Number(Numeric::U16),
            7 => Self::Number(Numeric::U32),
            8 => Self::Number(Numeric::U64),
            9 | 0x19 => Self::Number(Numeric::F32),
            10 | 0x1A => Self::Number(Numeric::F64),
            0x21 => Self::Bool,
            11 | 0x1B | 0x44 | 0x10_000D => Self::Skipped { size: 16 },
            0x08_000C => Self::Skipped { size: 8 },
            0x20 => Self::String,
            _ => return None,
        })
    }
}

/// One object (a channel, a group or the file) and what has been learnt of it.
#[derive(Debug, Default)]
struct Object {
    path: String,
    data_type: Option<DataType>,
    /// Values per chunk (the last raw data index).
    values: u64,
    /// Bytes per chunk of a string channel.
    string_bytes: u64,
    increment_s: Option<f64>,
    start_time: Option<String>,
    unit: Option<String>,
    samples: Vec<f64>,
    /// Values counted in the first pass.
    total: usize,
}

impl Object {
    fn chunk_bytes(&self) -> u64 {
        match self.data_type {
            Some(DataType::Number(n)) => self.values * n.size() as u64,
            Some(DataType::Bool) => self.values,
            Some(DataType::Skipped { size }) => self.values * size as u64,
            Some(DataType::String) => self.string_bytes,
            None => 0,
        }
    }
}

/// The raw data of one segment: where it is and which objects' values it holds, in order.
struct RawData {
    start: usize,
    end: usize,
    big_endian: bool,
    interleaved: bool,
    /// Each object with data, in the segment's order.
    layout: Vec<Slot>,
}

/// One object's values in each chunk of a segment.
#[derive(Debug, Clone, Copy)]
struct Slot {
    object: usize,
    values: u64,
    data_type: DataType,
    /// Bytes per chunk.
    bytes: u64,
}

#[derive(Default)]
struct Objects {
    list: Vec<Object>,
    by_path: HashMap<String, usize>,
    /// The objects with raw data in the current segment, in order.
    active: Vec<usize>,
}

impl Objects {
    fn index(&mut self, path: &str) -> usize {
        if let Some(&k) = self.by_path.get(path) {
            return k;
        }
        self.list.push(Object {
            path: path.to_owned(),
            ..Object::default()
        });
        self.by_path.insert(path.to_owned(), self.list.len() - 1);
        self.list.len() - 1
    }
}

/// Where a TDMS file's bytes come from: memory, or a file read a segment at a time (so that
/// a large file is never held whole beside its samples).
pub(super) trait ByteSource {
    fn length(&self) -> usize;
    /// `len` bytes from `at`; fewer only at the end of the source.
    fn bytes(&self, at: usize, len: usize) -> Result<Cow<'_, [u8]>, ReadError>;
}

impl ByteSource for &[u8] {
    fn length(&self) -> usize {
        self.len()
    }

    fn bytes(&self, at: usize, len: usize) -> Result<Cow<'_, [u8]>, ReadError> {
        let end = at.saturating_add(len).min(self.len());
        Ok(Cow::Borrowed(&self[at.min(end)..end]))
    }
}

impl ByteSource for std::fs::File {
    fn length(&self) -> usize {
        self.metadata().map_or(0, |m| m.len() as usize)
    }

    fn bytes(&self, at: usize, len: usize) -> Result<Cow<'_, [u8]>, ReadError> {
        use std::os::unix::fs::FileExt;
        let len = len.min(self.length().saturating_sub(at));
        let mut buffer = vec![0; len];
        self.read_exact_at(&mut buffer, at as u64)
            .map_err(|e| ReadError::Malformed {
                format: "TDMS",
                offset: at,
                reason: format!("reading the file: {e}"),
            })?;
        Ok(Cow::Owned(buffer))
    }
}

/// Reads every channel of a TDMS file in memory.
pub(super) fn read(bytes: &[u8], options: &ReadOptions) -> Result<Recording, ReadError> {
    read_from(bytes, options)
}

/// Reads every channel of a TDMS file from `source`.
pub(super) fn read_from(
    source: impl ByteSource,
    options: &ReadOptions,
) -> Result<Recording, ReadError> {
    let mut objects = Objects::default();
    let mut segments = Vec::new();
    let mut at = 0;
    while at < source.length() {
        let (raw, next) = segment(&source, at, &mut objects)?;
        if let Some(raw) = raw {
            count(&raw, &mut objects.list, options)?;
            segments.push(raw);
        }
        at = next;
    }
    for object in &mut objects.list {
        object.samples.reserve_exact(object.total);
    }
    for raw in &segments {
        let data = source.bytes(raw.start, raw.end - raw.start)?;
        decode(&data, raw, &mut objects.list);
    }
    channels(objects.list)
}

/// Reads the lead-in and metadata of the segment at `at`; returns its raw data, if any, and
/// the offset of the next segment.
fn segment(
    source: &impl ByteSource,
    at: usize,
    objects: &mut Objects,
) -> Result<(Option<RawData>, usize), ReadError> {
    let file_length = source.length();
    let lead_in = source.bytes(at, LEAD_IN)?;
    let mut lead = ByteCursor::new(&lead_in, at, "TDMS");
    let tag = lead.take(4, "lead-in tag")?;
    if tag != b"TDSm" {
        return Err(lead.error_at(
            at,
            format!("lead-in: the tag is {tag:?}, not \"TDSm\" (not a TDMS segment)"),
        ));
    }
    let toc = lead.u32("lead-in table of contents")?;
    lead.big_endian = toc & TOC_BIG_ENDIAN != 0;
    let version_at = lead.offset();
    let version = lead.u32("lead-in version")?;
    if !(4712..=4713).contains(&version) {
        return Err(lead.error_at(
            version_at,
            format!("lead-in: version {version}, not 4712 or 4713"),
        ));
    }
    let next = lead.u64("lead-in next segment offset")?;
    let raw_offset = lead.u64("lead-in raw data offset")?;
    let body = at + LEAD_IN;
    let end = if next == u64::MAX {
        file_length
    } else {
        body.checked_add(usize::try_from(next).unwrap_or(usize::MAX))
            .filter(|&e| e <= file_length)
            .ok_or_else(|| {
                lead.error_at(
                    at + 12,
                    format!(
                        "lead-in: the segment's {next} bytes run past the end of the file ({} bytes after the lead-in; truncated)",
                        file_length - body
                    ),
                )
            })?
    };
    let raw_start = usize::try_from(raw_offset)
        .ok()
        .and_then(|r| body.checked_add(r))
        .filter(|&r| r <= end)
        .ok_or_else(|| {
            lead.error_at(
                at + 20,
                format!("lead-in: raw data offset {raw_offset} lies past the segment's end"),
            )
        })?;
    if toc & TOC_DAQMX != 0 {
        return Err(lead.error_at(at + 4, "DAQmx raw data is not supported"));
    }
    if toc & TOC_META_DATA != 0 {
        let metadata_bytes = source.bytes(body, raw_start - body)?;
        let mut meta = ByteCursor::new(&metadata_bytes, body, "TDMS");
        meta.big_endian = lead.big_endian;
        metadata(&mut meta, objects, toc & TOC_NEW_OBJ_LIST != 0)?;
    }
    let raw = (toc & TOC_RAW_DATA != 0).then(|| RawData {
        start: raw_start,
        end,
        big_endian: lead.big_endian,
        interleaved: toc & TOC_INTERLEAVED != 0,
        layout: objects
            .active
            .iter()
            .filter_map(|&k| {
                let object = &objects.list[k];
                Some(Slot {
                    object: k,
                    values: object.values,
                    data_type: object.data_type?,
                    bytes: object.chunk_bytes(),
                })
            })
            .collect(),
    });
    Ok((raw, end))
}

/// Reads a segment's metadata: its objects, their raw data indices and properties.
fn metadata(
    meta: &mut ByteCursor<'_>,
    objects: &mut Objects,
    new_list: bool,
) -> Result<(), ReadError> {
    if new_list {
        objects.active.clear();
    }
    let count = meta.u32("number of objects")?;
    for _ in 0..count {
        let length = meta.u32("object path length")? as usize;
        let path = meta.utf8(length, "object path")?;
        let k = objects.index(&path);
        raw_data_index(meta, objects, k)?;
        let properties = meta.u32("number of properties")?;
        for _ in 0..properties {
            property(meta, &mut objects.list[k])?;
        }
    }
    Ok(())
}

/// Reads an object's raw data index and updates the segment's list of objects with data.
fn raw_data_index(
    meta: &mut ByteCursor<'_>,
    objects: &mut Objects,
    k: usize,
) -> Result<(), ReadError> {
    let at = meta.offset();
    let index = meta.u32("raw data index")?;
    let path = objects.list[k].path.clone();
    let has_data = match index {
        0xFFFF_FFFF => false,
        0 => {
            if objects.list[k].data_type.is_none() {
                return Err(meta.error_at(
                    at,
                    format!("channel {path}: its raw data index repeats a previous segment's, but none came before"),
                ));
            }
            true
        }
        0x6912_0000 | 0x6913_0000 => {
            return Err(meta.error_at(
                at,
                format!("channel {path}: DAQmx raw data is not supported"),
            ));
        }
        _ => {
            let type_at = meta.offset();
            let code = meta.u32("data type")?;
            let data_type = DataType::from_code(code).ok_or_else(|| {
                meta.error_at(
                    type_at,
                    format!("channel {path}: data type {code:#x} is not a TDMS data type"),
                )
            })?;
            let dimension = meta.u32("array dimension")?;
            if dimension != 1 {
                return Err(meta.error(format!(
                    "channel {path}: array dimension {dimension}, not 1"
                )));
            }
            let object = &mut objects.list[k];
            object.values = meta.u64("number of values")?;
            if data_type == DataType::String {
                object.string_bytes = meta.u64("total size of the strings")?;
            }
            object.data_type = Some(data_type);
            true
        }
    };
    let position = objects.active.iter().position(|&a| a == k);
    match (has_data, position) {
        (true, None) => objects.active.push(k),
        (false, Some(p)) => {
            objects.active.remove(p);
        }
        _ => {}
    }
    Ok(())
}

/// Reads one property; keeps those that describe a waveform.
fn property(meta: &mut ByteCursor<'_>, object: &mut Object) -> Result<(), ReadError> {
    let length = meta.u32("property name length")? as usize;
    let name = meta.utf8(length, "property name")?;
    let type_at = meta.offset();
    let code = meta.u32("property data type")?;
    let what = format!("property {name} of {}", object.path);
    match DataType::from_code(code) {
        Some(DataType::String) => {
            let length = meta.u32(&what)? as usize;
            let text = meta.utf8(length, &what)?;
            if name == "unit_string" && !text.is_empty() {
                object.unit = Some(text);
            }
        }
        Some(DataType::Number(n)) => {
            let value = n.decode(meta.take(n.size(), &what)?, meta.big_endian);
            if name == "wf_increment" {
                object.increment_s = Some(value);
            }
        }
        Some(DataType::Bool) => {
            meta.take(1, &what)?;
        }
        Some(DataType::Skipped { size }) if code == 0x44 => {
            let fraction = meta.u64(&what)?;
            let seconds = meta.i64(&what)?;
            if name == "wf_start_time" {
                object.start_time = timestamp(seconds, fraction);
            }
            debug_assert_eq!(size, 16);
        }
        Some(DataType::Skipped { size }) => {
            meta.take(size, &what)?;
        }
        None => {
            return Err(meta.error_at(
                type_at,
                format!("{what}: data type {code:#x} is not a TDMS data type"),
            ));
        }
    }
    Ok(())
}

/// A TDMS timestamp (seconds since 1904-01-01 UTC and 2⁻⁶⁴ s fractions) in RFC 3339.
fn timestamp(seconds: i64, fraction: u64) -> Option<String> {
    let unix = seconds.checked_sub(LABVIEW_EPOCH_TO_UNIX_S)?;
    let nanos = ((fraction as f64) / 2f64.powi(64) * 1e9) as i128;
    let time =
        time::OffsetDateTime::from_unix_timestamp_nanos(i128::from(unix) * 1_000_000_000 + nanos)
            .ok()?;
    time.format(&time::format_description::well_known::Rfc3339)
        .ok()
}

/// Counts a segment's values per object (the first pass), checking that its raw data is a
/// whole number of chunks and that no channel grows past the cap.
fn count(raw: &RawData, objects: &mut [Object], options: &ReadOptions) -> Result<(), ReadError> {
    let chunk: u64 = raw.layout.iter().map(|s| s.bytes).sum();
    let length = (raw.end - raw.start) as u64;
    if chunk == 0 {
        return Ok(());
    }
    if !length.is_multiple_of(chunk) {
        return Err(ReadError::Malformed {
            format: "TDMS",
            offset: raw.start,
            reason: format!(
                "raw data of {length} bytes is not a whole number of chunks of {chunk} bytes (truncated, or a data type or count is wrong)"
            ),
        });
    }
    if raw.interleaved && raw.layout.iter().any(|s| s.values != raw.layout[0].values) {
        return Err(ReadError::Malformed {
            format: "TDMS",
            offset: raw.start,
            reason: "interleaved raw data whose channels hold different numbers of values".into(),
        });
    }
    let chunks = length / chunk;
    for slot in &raw.layout {
        let object = &mut objects[slot.object];
        object.total += usize::try_from(slot.values * chunks).unwrap_or(usize::MAX);
        if object.total > options.max_samples {
            return Err(ReadError::TooLong {
                max: options.max_samples,
            });
        }
    }
    Ok(())
}

/// Decodes the values of one slot in `block` onto its object's samples.
fn push_values(slot: &Slot, block: &[u8], big_endian: bool, samples: &mut Vec<f64>) {
    match slot.data_type {
        DataType::Number(n) => n.decode_into(block, big_endian, samples),
        DataType::Bool => samples.extend(block.iter().map(|&b| f64::from(u8::from(b != 0)))),
        DataType::Skipped { .. } | DataType::String => {}
    }
}

/// Decodes a segment's raw data (the second pass; `count` checked its layout).
fn decode(data: &[u8], raw: &RawData, objects: &mut [Object]) {
    let chunk: u64 = raw.layout.iter().map(|s| s.bytes).sum();
    if chunk == 0 {
        return;
    }
    for chunk in data.chunks_exact(chunk as usize) {
        let mut at = 0;
        if raw.interleaved {
            let sizes: Vec<usize> = raw
                .layout
                .iter()
                .map(|s| (s.bytes / s.values.max(1)) as usize)
                .collect();
            for _ in 0..raw.layout[0].values {
                for (slot, &size) in raw.layout.iter().zip(&sizes) {
                    let value = &chunk[at..at + size];
                    push_values(
                        slot,
                        value,
                        raw.big_endian,
                        &mut objects[slot.object].samples,
                    );
                    at += size;
                }
            }
        } else {
            for slot in &raw.layout {
                let block = &chunk[at..at + slot.bytes as usize];
                push_values(
                    slot,
                    block,
                    raw.big_endian,
                    &mut objects[slot.object].samples,
                );
                at += slot.bytes as usize;
            }
        }
    }
}

/// The numeric channels, with their group, rate, start time and unit.
fn channels(objects: Vec<Object>) -> Result<Recording, ReadError> {
    let mut recording = Recording::default();
    for object in objects {
        if !matches!(object.data_type, Some(DataType::Number(_) | DataType::Bool)) {
            continue;
        }
        let parts = path_parts(&object.path).ok_or_else(|| ReadError::BadChannel {
            format: "TDMS",
            channel: object.path.clone(),
            reason: "the object path is not /'group'/'channel'".into(),
        })?;
        let [group, name] = parts;
        let sample_rate_hz = match object.increment_s {
            Some(dt) if dt.is_finite() && dt > 0.0 => Some(1.0 / dt),
            Some(dt) => {
                return Err(ReadError::BadChannel {
                    format: "TDMS",
                    channel: format!("{group}/{name}"),
                    reason: format!("wf_increment is {dt} s, not a positive time step"),
                });
            }
            None => None,
        };
        recording.channels.push(RecordedChannel {
            name,
            group: Some(group),
            samples: object.samples,
            sample_rate_hz,
            start_time: object.start_time,
            unit: object.unit,
        });
    }
    Ok(recording)
}

/// `/'group'/'channel'` as [group, channel], with `''` read as `'`.
fn path_parts(path: &str) -> Option<[String; 2]> {
    let mut parts = Vec::new();
    let mut rest = path;
    while !rest.is_empty() {
        rest = rest.strip_prefix("/'")?;
        let mut name = String::new();
        loop {
            let quote = rest.find('\'')?;
            name.push_str(&rest[..quote]);
            rest = &rest[quote + 1..];
            match rest.strip_prefix('\'') {
                Some(after) => {
                    name.push('\'');
                    rest = after;
                }
                None => break,
            }
        }
        parts.push(name);
    }
    let [group, channel]: [String; 2] = parts.try_into().ok()?;
    Some([group, channel])
}
