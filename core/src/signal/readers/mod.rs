//! Signal readers: measured vibration signals from CSV, WAV, JSON, NI TDMS, MATLAB v5 and
//! UFF 58 files, one channel ([`read_signal`]) or every channel of a recording
//! ([`read_recording`]).
//!
//! - **CSV** (`csv`): one column of samples, or a time column and value columns; header
//!   optional; comma, semicolon, tab or space separated.
//! - **WAV** (`wav`): PCM 16, 24 and 32 bit (and 8) and 32-bit float; the sample rate from the
//!   header; integer samples scaled to [−1, 1).
//! - **JSON** (`json`): an array of numbers, or `{"samples": [...], "sample_rate_hz": R}`.
//! - **TDMS** (`tdms`): groups of named channels, each with its `wf_increment`,
//!   `wf_start_time` and `unit_string`.
//! - **MAT** (`mat`): MATLAB level 5 (`scipy.io.savemat`, `save -v7`), variables or a struct's
//!   fields as channels, a rate variable `fs` beside them.
//! - **UFF** (`uff`): datasets 58 and 58b, one channel each, named by their first ID line.
//!
//! The sample rate comes from the file (a time column, a WAV header, a JSON field) or is given;
//! when both are there they must agree within 1%.

mod bytes;
mod csv;
mod json;
mod mat;
mod recording;
mod tdms;
mod uff;
mod wav;

pub use recording::{RecordedChannel, Recording};

use serde::{Deserialize, Serialize};

/// Default cap on the samples of one signal.
pub const DEFAULT_MAX_SAMPLES: usize = 20_000_000;

/// A signal file's format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "lowercase")]
pub enum Format {
    /// Comma- or whitespace-separated text: one column per channel, optionally a time column.
    Csv,
    /// RIFF WAVE audio (PCM 8, 16, 24, 32 bit or 32-bit float).
    Wav,
    /// A JSON signal: its samples and sample rate.
    Json,
    /// NI TDMS (LabVIEW).
    Tdms,
    /// MATLAB level 5 MAT-file.
    Mat,
    /// Universal file format, dataset 58 (ASCII or binary).
    Uff,
}

impl Format {
    /// The format from a file name's extension, if it names one.
    pub fn from_name(name: &str) -> Option<Self> {
        let extension = name.rsplit_once('.')?.1.to_ascii_lowercase();
        match extension.as_str() {
            "csv" | "tsv" | "txt" | "dat" => Some(Self::Csv),
            "wav" | "wave" => Some(Self::Wav),
            "json" => Some(Self::Json),
            "tdms" => Some(Self::Tdms),
            "mat" => Some(Self::Mat),
            "uff" | "unv" => Some(Self::Uff),
            _ => None,
        }
    }

    /// The format from the bytes: RIFF is WAV, `TDSm` TDMS, a `MATLAB 5.0 MAT-file` header
    /// MAT, a first line `-1` followed by `58` UFF, `[` or `{` first is JSON, the rest CSV.
    pub fn sniff(bytes: &[u8]) -> Self {
        if bytes.starts_with(b"RIFF") {
            return Self::Wav;
        }
        if bytes.starts_with(b"TDSm") {
            return Self::Tdms;
        }
        if bytes.starts_with(b"MATLAB 5.0 MAT-file") {
            return Self::Mat;
        }
        let mut words = bytes[..bytes.len().min(200)]
            .split(|b| b.is_ascii_whitespace())
            .filter(|w| !w.is_empty());
        let first = words.next();
        let mut after = words.skip_while(|w| *w == b"-1");
        if first == Some(b"-1") && matches!(after.next(), Some(b"58" | b"58b")) {
            return Self::Uff;
        }
        match bytes.iter().find(|b| !b.is_ascii_whitespace()) {
            Some(b'[' | b'{') => Self::Json,
            _ => Self::Csv,
        }
    }
}

/// What to read and what to accept.
#[derive(Debug, Clone, PartialEq)]
pub struct ReadOptions {
    /// The sample rate, Hz, when the file does not carry one (or to check the one it carries).
    pub sample_rate_hz: Option<f64>,
    /// The channel: a column name (CSV header), or an index counting value columns (CSV) or
    /// channels (WAV) from 0. Needed when the file has several; a file of one channel is
    /// read at it.
    pub channel: Option<String>,
    /// The finest frequency resolution asked for, Hz: the signal must be at least
    /// sample rate / resolution samples long.
    pub resolution_hz: Option<f64>,
    /// The most samples accepted.
    pub max_samples: usize,
}

impl Default for ReadOptions {
    fn default() -> Self {
        Self {
            sample_rate_hz: None,
            channel: None,
            resolution_hz: None,
            max_samples: DEFAULT_MAX_SAMPLES,
        }
    }
}

/// A signal read from a file.
#[derive(Debug, Clone, PartialEq)]
pub struct Signal {
    /// The samples, in the sensor's units.
    pub samples: Vec<f64>,
    /// The sample rate, Hz.
    pub sample_rate_hz: f64,
    /// The channel read: its column name, or its index.
    pub channel: String,
}

/// Why a signal could not be read. Rows and columns count from 1, as a spreadsheet shows them.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ReadError {
    /// The file holds no samples.
    #[error("the file holds no samples")]
    Empty,
    /// A text format's file is not UTF-8 text, or could not be read.
    #[error("the file is not text: {reason}")]
    NotText {
        /// Why, in words.
        reason: String,
    },
    /// A cell that is not a number.
    #[error("row {row}, column {column}: {text:?} is not a number")]
    NonNumeric {
        /// The cell's row, from 1.
        row: usize,
        /// The cell's column, from 1.
        column: usize,
        /// The cell's text.
        text: String,
    },
    /// A row with another number of cells than the first.
    #[error("row {row}: {found} cells where the first row has {expected}")]
    RaggedRow {
        /// The row, from 1.
        row: usize,
        /// Cells in the first row.
        expected: usize,
        /// Cells in this row.
        found: usize,
    },
    /// A cell that reads as a number but is not finite (NaN, inf).
    #[error("row {row}, column {column}: {value} is not a finite number")]
    NotFiniteCell {
        /// The cell's row, from 1.
        row: usize,
        /// The cell's column, from 1.
        column: usize,
        /// The value read.
        value: f64,
    },
    /// A sample that is not finite (NaN, inf), in a format without rows.
    #[error("sample {index}: {value} is not a finite number")]
    NotFiniteSample {
        /// The sample's index, from 0.
        index: usize,
        /// The value read.
        value: f64,
    },
    /// A time column whose steps are not uniform.
    #[error(
        "row {row}: the time column steps by {step} s where its mean step is {mean_step} s; the samples must be uniform, each step within 1% of the mean (column {column:?}, read as time because it rises through the file)"
    )]
    NonUniformTime {
        /// The column's header, or its number from 1 without one.
        column: String,
        /// The row where the step is off, from 1.
        row: usize,
        /// The step there, s.
        step: f64,
        /// The column's mean step, s.
        mean_step: f64,
    },
    /// A time column that falls.
    #[error(
        "row {row}: the time column {column:?} falls from {from} s to {to} s; time must rise through the file"
    )]
    TimeNotRising {
        /// The column's header, or its number from 1 without one.
        column: String,
        /// The row where it falls, from 1.
        row: usize,
        /// The time in the row before, s.
        from: f64,
        /// The time in this row, s.
        to: f64,
    },
    /// A file of several channels, and none named.
    #[error(
        "channel: the file has {} channels, {available:?}; say which one to read (by name, or by index from 0)", available.len()
    )]
    ChannelNeeded {
        /// The file's channels, by name.
        available: Vec<String>,
    },
    /// Too few samples for the frequency resolution asked.
    #[error(
        "{samples} samples at {sample_rate_hz} Hz resolve {resolution_hz} Hz at best; {needed} are needed for the {asked_hz} Hz asked"
    )]
    TooFewSamples {
        /// Samples in the signal.
        samples: usize,
        /// Samples needed for the resolution asked.
        needed: usize,
        /// The sample rate, Hz.
        sample_rate_hz: f64,
        /// The best resolution the samples give, Hz.
        resolution_hz: f64,
        /// The resolution asked, Hz.
        asked_hz: f64,
    },
    /// A resolution that is not positive and finite.
    #[error("resolution_hz: must be a positive, finite number, got {value}")]
    BadResolution {
        /// The resolution given, Hz.
        value: f64,
    },
    /// No sample rate, in the file or the request.
    #[error("sample_rate_hz: the file carries no sample rate; give one")]
    MissingSampleRate,
    /// A sample rate that is not positive and finite.
    #[error("sample_rate_hz: must be a positive, finite number, got {value}")]
    BadSampleRate {
        /// The sample rate given or read, Hz.
        value: f64,
    },
    /// A sample rate given that differs from the file's.
    #[error("sample_rate_hz: given as {given} Hz, but the file says {file} Hz")]
    SampleRateConflict {
        /// The sample rate given in the request, Hz.
        given: f64,
        /// The sample rate the file carries, Hz.
        file: f64,
    },
    /// More samples than the configured cap.
    #[error("the signal has more than {max} samples (the configured cap)")]
    TooLong {
        /// The cap, samples.
        max: usize,
    },
    /// A channel name the file does not have.
    #[error("channel: no column named {name:?}; the columns are {available:?}")]
    UnknownChannel {
        /// The name asked.
        name: String,
        /// The file's channels, by name.
        available: Vec<String>,
    },
    /// A channel index past the file's channels.
    #[error("channel: index {index} is out of range; there are {channels} channels")]
    ChannelOutOfRange {
        /// The index asked, from 0.
        index: usize,
        /// Channels in the file.
        channels: usize,
    },
    /// A file that does not parse as WAV.
    #[error("not a readable WAV file: {reason}")]
    Wav {
        /// Why, in words.
        reason: String,
    },
    /// A WAV sample encoding that is not read.
    #[error(
        "WAV with {bits}-bit {format} samples is not supported (PCM 8, 16, 24, 32 bit or 32-bit float)"
    )]
    UnsupportedWav {
        /// Bits per sample.
        bits: u16,
        /// The sample kind: `integer` or `float`.
        format: &'static str,
    },
    /// A file that does not parse as a JSON signal.
    #[error("not a JSON signal: {reason}")]
    Json {
        /// Why, in words.
        reason: String,
    },
    /// A binary file's structure broken at a byte.
    #[error("{format} file, byte {offset}: {reason}")]
    Malformed {
        /// The file's format (`TDMS`).
        format: &'static str,
        /// The byte where it breaks, from 0.
        offset: usize,
        /// What is wrong there.
        reason: String,
    },
    /// A channel of a file that cannot be read as a signal.
    #[error("{format} file, channel {channel:?}: {reason}")]
    BadChannel {
        /// The file's format (`TDMS`).
        format: &'static str,
        /// The channel's name.
        channel: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A channel name that several groups share.
    #[error(
        "channel: {name:?} names several channels; give the group too (group/name), one of {available:?}"
    )]
    AmbiguousChannel {
        /// The name asked.
        name: String,
        /// The channels it could be, as group/name.
        available: Vec<String>,
    },
}

impl ReadError {
    /// The request field the error is about.
    pub fn field(&self) -> &'static str {
        match self {
            Self::MissingSampleRate
            | Self::BadSampleRate { .. }
            | Self::SampleRateConflict { .. } => "sample_rate_hz",
            Self::UnknownChannel { .. }
            | Self::ChannelNeeded { .. }
            | Self::ChannelOutOfRange { .. }
            | Self::AmbiguousChannel { .. } => "channel",
            Self::TooFewSamples { .. } | Self::BadResolution { .. } => "resolution_hz",
            _ => "file",
        }
    }
}

/// Reads a signal in `format` from `bytes`.
pub fn read_signal(
    bytes: &[u8],
    format: Format,
    options: &ReadOptions,
) -> Result<Signal, ReadError> {
    let channel = match format {
        Format::Csv => csv::read(bytes, options)?,
        Format::Wav => wav::read(bytes, options)?,
        Format::Json => json::read(bytes, options)?,
        Format::Tdms | Format::Mat | Format::Uff => {
            let mut recording = read_recording(bytes, format, options)?;
            // The chosen channel itself, not the first of its name: a file may name two alike.
            let chosen = recording.channel(options.channel.as_deref())?;
            let index = recording
                .channels
                .iter()
                .position(|c| std::ptr::eq(c, chosen))
                .expect("the channel is the recording's");
            let channel = recording.channels.swap_remove(index);
            check_finite(&channel.samples)?;
            channel
        }
    };
    let signal = Signal {
        sample_rate_hz: sample_rate(options.sample_rate_hz, channel.sample_rate_hz)?,
        channel: channel.qualified_name(),
        samples: channel.samples,
    };
    check_length(&signal, options)?;
    Ok(signal)
}

/// Reads every channel of a file in `format`. WAV channels are named by index, a JSON
/// signal is one channel `0`. Each channel is capped at `options.max_samples`.
pub fn read_recording(
    bytes: &[u8],
    format: Format,
    options: &ReadOptions,
) -> Result<Recording, ReadError> {
    let recording = match format {
        Format::Csv => csv::read_recording(bytes, options)?,
        Format::Tdms => tdms::read(bytes, options)?,
        Format::Mat => mat::read(bytes, options)?,
        Format::Uff => uff::read(bytes, options)?,
        Format::Wav | Format::Json => {
            let signal = read_signal(bytes, format, options)?;
            let channel = RecordedChannel {
                sample_rate_hz: Some(signal.sample_rate_hz),
                ..RecordedChannel::new(signal.channel, signal.samples)
            };
            Recording {
                channels: vec![channel],
            }
        }
    };
    checked_lengths(recording, options)
}

/// Reads every channel of the file at `path`, its format from the name or the bytes. A TDMS
/// file is read a segment at a time; the other formats whole.
pub fn read_recording_file(
    path: &std::path::Path,
    options: &ReadOptions,
) -> Result<Recording, ReadError> {
    let not_read = |e: std::io::Error| ReadError::NotText {
        reason: format!("{}: {e}", path.display()),
    };
    let mut file = std::fs::File::open(path).map_err(not_read)?;
    let mut head = [0; 4];
    let named = path.to_str().and_then(Format::from_name);
    let sniffed = std::io::Read::read(&mut file, &mut head).map_err(not_read)?;
    if named == Some(Format::Tdms) || (named.is_none() && head[..sniffed] == *b"TDSm") {
        let recording = tdms::read_from(file, options)?;
        return checked_lengths(recording, options);
    }
    let bytes = std::fs::read(path).map_err(not_read)?;
    let format = named.unwrap_or_else(|| Format::sniff(&bytes));
    read_recording(&bytes, format, options)
}

fn checked_lengths(recording: Recording, options: &ReadOptions) -> Result<Recording, ReadError> {
    if recording
        .channels
        .iter()
        .any(|c| c.samples.len() > options.max_samples)
    {
        return Err(ReadError::TooLong {
            max: options.max_samples,
        });
    }
    Ok(recording)
}

/// Signal samples given directly (a JSON request body), checked as a file's would be.
pub fn signal_from_samples(
    samples: Vec<f64>,
    sample_rate_hz: Option<f64>,
    options: &ReadOptions,
) -> Result<Signal, ReadError> {
    if samples.len() > options.max_samples {
        return Err(ReadError::TooLong {
            max: options.max_samples,
        });
    }
    check_finite(&samples)?;
    let signal = Signal {
        sample_rate_hz: sample_rate(sample_rate_hz.or(options.sample_rate_hz), None)?,
        samples,
        channel: "0".to_owned(),
    };
    check_length(&signal, options)?;
    Ok(signal)
}

/// The sample rate from the options and the file, checked.
fn sample_rate(given: Option<f64>, file: Option<f64>) -> Result<f64, ReadError> {
    for value in [given, file].into_iter().flatten() {
        if !(value.is_finite() && value > 0.0) {
            return Err(ReadError::BadSampleRate { value });
        }
    }
    match (given, file) {
        (Some(given), Some(file)) if (given - file).abs() > 0.01 * file => {
            Err(ReadError::SampleRateConflict { given, file })
        }
        (_, Some(rate)) | (Some(rate), None) => Ok(rate),
        (None, None) => Err(ReadError::MissingSampleRate),
    }
}

/// Fewest samples for a spectrum at all.
const MIN_SAMPLES: usize = 16;

fn check_length(signal: &Signal, options: &ReadOptions) -> Result<(), ReadError> {
    let samples = signal.samples.len();
    if samples == 0 {
        return Err(ReadError::Empty);
    }
    let rate = signal.sample_rate_hz;
    let asked_hz = options.resolution_hz.unwrap_or(rate / MIN_SAMPLES as f64);
    if !(asked_hz.is_finite() && asked_hz > 0.0) {
        return Err(ReadError::BadResolution { value: asked_hz });
    }
    let needed = ((rate / asked_hz).ceil() as usize).max(MIN_SAMPLES);
    if samples < needed {
        return Err(ReadError::TooFewSamples {
            samples,
            needed,
            sample_rate_hz: rate,
            resolution_hz: rate / samples as f64,
            asked_hz,
        });
    }
    Ok(())
}

fn check_finite(samples: &[f64]) -> Result<(), ReadError> {
    match samples.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(ReadError::NotFiniteSample {
            index,
            value: samples[index],
        }),
        None => Ok(()),
    }
}

/// The channel option as an index, when it is one.
fn channel_index(channel: Option<&str>) -> Option<usize> {
    channel.and_then(|c| c.trim().parse().ok())
}
