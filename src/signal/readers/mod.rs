//! Signal readers: measured vibration signals from CSV, WAV and JSON files.
//!
//! - **CSV** ([`csv`]): one column of samples, or a time column and value columns; header
//!   optional; comma, semicolon, tab or space separated.
//! - **WAV** ([`wav`]): PCM 16, 24 and 32 bit (and 8) and 32-bit float; the sample rate from the
//!   header; integer samples scaled to [−1, 1).
//! - **JSON** ([`json`]): an array of numbers, or `{"samples": [...], "sample_rate_hz": R}`.
//!
//! The sample rate comes from the file (a time column, a WAV header, a JSON field) or is given;
//! when both are there they must agree within 1%.

mod csv;
mod json;
mod wav;

use serde::{Deserialize, Serialize};

/// Default cap on the samples of one signal.
pub const DEFAULT_MAX_SAMPLES: usize = 20_000_000;

/// A signal file's format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "lowercase")]
pub enum Format {
    Csv,
    Wav,
    Json,
}

impl Format {
    /// The format from a file name's extension, if it names one.
    pub fn from_name(name: &str) -> Option<Self> {
        let extension = name.rsplit_once('.')?.1.to_ascii_lowercase();
        match extension.as_str() {
            "csv" | "tsv" | "txt" | "dat" => Some(Self::Csv),
            "wav" | "wave" => Some(Self::Wav),
            "json" => Some(Self::Json),
            _ => None,
        }
    }

    /// The format from the bytes: RIFF is WAV, `[` or `{` first is JSON, the rest CSV.
    pub fn sniff(bytes: &[u8]) -> Self {
        if bytes.starts_with(b"RIFF") {
            return Self::Wav;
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
    /// channels (WAV) from 0. Default: the first.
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
    pub samples: Vec<f64>,
    pub sample_rate_hz: f64,
    /// The channel read: its column name, or its index.
    pub channel: String,
}

/// Why a signal could not be read. Rows and columns count from 1, as a spreadsheet shows them.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ReadError {
    #[error("the file holds no samples")]
    Empty,
    #[error("the file is not text: {reason}")]
    NotText { reason: String },
    #[error("row {row}, column {column}: {text:?} is not a number")]
    NonNumeric {
        row: usize,
        column: usize,
        text: String,
    },
    #[error("row {row}: {found} cells where the first row has {expected}")]
    RaggedRow {
        row: usize,
        expected: usize,
        found: usize,
    },
    #[error("row {row}, column {column}: {value} is not a finite number")]
    NotFiniteCell {
        row: usize,
        column: usize,
        value: f64,
    },
    #[error("sample {index}: {value} is not a finite number")]
    NotFiniteSample { index: usize, value: f64 },
    #[error(
        "row {row}: the time column steps by {step} s where its mean step is {mean_step} s; the samples must be uniform"
    )]
    NonUniformTime {
        row: usize,
        step: f64,
        mean_step: f64,
    },
    #[error(
        "{samples} samples at {sample_rate_hz} Hz resolve {resolution_hz} Hz at best; {needed} are needed for the {asked_hz} Hz asked"
    )]
    TooFewSamples {
        samples: usize,
        needed: usize,
        sample_rate_hz: f64,
        resolution_hz: f64,
        asked_hz: f64,
    },
    #[error("resolution_hz: must be a positive, finite number, got {value}")]
    BadResolution { value: f64 },
    #[error("sample_rate_hz: the file carries no sample rate; give one")]
    MissingSampleRate,
    #[error("sample_rate_hz: must be a positive, finite number, got {value}")]
    BadSampleRate { value: f64 },
    #[error("sample_rate_hz: given as {given} Hz, but the file says {file} Hz")]
    SampleRateConflict { given: f64, file: f64 },
    #[error("the signal has more than {max} samples (the configured cap)")]
    TooLong { max: usize },
    #[error("channel: no column named {name:?}; the columns are {available:?}")]
    UnknownChannel {
        name: String,
        available: Vec<String>,
    },
    #[error("channel: index {index} is out of range; there are {channels} channels")]
    ChannelOutOfRange { index: usize, channels: usize },
    #[error("not a readable WAV file: {reason}")]
    Wav { reason: String },
    #[error(
        "WAV with {bits}-bit {format} samples is not supported (PCM 8, 16, 24, 32 bit or 32-bit float)"
    )]
    UnsupportedWav { bits: u16, format: &'static str },
    #[error("not a JSON signal: {reason}")]
    Json { reason: String },
}

impl ReadError {
    /// The request field the error is about.
    pub fn field(&self) -> &'static str {
        match self {
            Self::MissingSampleRate
            | Self::BadSampleRate { .. }
            | Self::SampleRateConflict { .. } => "sample_rate_hz",
            Self::UnknownChannel { .. } | Self::ChannelOutOfRange { .. } => "channel",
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
    let (samples, file_rate, channel) = match format {
        Format::Csv => csv::read(bytes, options)?,
        Format::Wav => wav::read(bytes, options)?,
        Format::Json => json::read(bytes, options)?,
    };
    let signal = Signal {
        sample_rate_hz: sample_rate(options.sample_rate_hz, file_rate)?,
        samples,
        channel,
    };
    check_length(&signal, options)?;
    Ok(signal)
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
