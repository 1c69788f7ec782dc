//! WAV files through `hound`: PCM 8, 16, 24 and 32 bit, scaled to [−1, 1), and 32-bit float.

use std::io::Cursor;

use hound::{SampleFormat, WavReader};

use super::recording::RecordedChannel;
use super::{ReadError, ReadOptions, channel_index, check_finite};

fn wav_error(e: hound::Error) -> ReadError {
    ReadError::Wav {
        reason: e.to_string(),
    }
}

/// Reads one channel, named by its index, at the header's sample rate.
pub(super) fn read(bytes: &[u8], options: &ReadOptions) -> Result<RecordedChannel, ReadError> {
    let mut reader = WavReader::new(Cursor::new(bytes)).map_err(wav_error)?;
    let spec = reader.spec();
    let channels = usize::from(spec.channels);
    let chosen = match options.channel.as_deref() {
        None if channels > 1 => {
            return Err(ReadError::ChannelNeeded {
                available: (0..channels).map(|c| c.to_string()).collect(),
            });
        }
        None => 0,
        Some(name) => channel_index(Some(name)).ok_or_else(|| ReadError::UnknownChannel {
            name: name.to_owned(),
            available: (0..channels).map(|c| c.to_string()).collect(),
        })?,
    };
    if chosen >= channels {
        return Err(ReadError::ChannelOutOfRange {
            index: chosen,
            channels,
        });
    }
    // The header's length is checked before anything is read.
    if reader.duration() as usize > options.max_samples {
        return Err(ReadError::TooLong {
            max: options.max_samples,
        });
    }
    let samples: Vec<f64> = match (spec.sample_format, spec.bits_per_sample) {
        (SampleFormat::Float, 32) => reader
            .samples::<f32>()
            .skip(chosen)
            .step_by(channels)
            .map(|s| s.map(f64::from))
            .collect::<Result<_, _>>()
            .map_err(wav_error)?,
        (SampleFormat::Int, bits @ (8 | 16 | 24 | 32)) => {
            let scale = 1.0 / f64::from(1u32 << (bits - 1));
            reader
                .samples::<i32>()
                .skip(chosen)
                .step_by(channels)
                .map(|s| s.map(|v| f64::from(v) * scale))
                .collect::<Result<_, _>>()
                .map_err(wav_error)?
        }
        (SampleFormat::Float, bits) => {
            return Err(ReadError::UnsupportedWav {
                bits,
                format: "float",
            });
        }
        (SampleFormat::Int, bits) => {
            return Err(ReadError::UnsupportedWav {
                bits,
                format: "integer",
            });
        }
    };
    check_finite(&samples)?;
    Ok(RecordedChannel {
        sample_rate_hz: Some(f64::from(spec.sample_rate)),
        ..RecordedChannel::new(chosen.to_string(), samples)
    })
}
