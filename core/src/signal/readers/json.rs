//! JSON signals: an array of numbers, or an object with `samples` and, optionally,
//! `sample_rate_hz`.

use serde::Deserialize;

use super::recording::RecordedChannel;
use super::{ReadError, ReadOptions, check_finite};

#[derive(Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(untagged)]
enum JsonSignal {
    Array(Vec<f64>),
    Object {
        samples: Vec<f64>,
        #[serde(default)]
        sample_rate_hz: Option<f64>,
    },
}

/// Reads the samples as channel `0`, at the object's sample rate when it gives one.
pub(super) fn read(bytes: &[u8], options: &ReadOptions) -> Result<RecordedChannel, ReadError> {
    let parsed: JsonSignal = serde_json::from_slice(bytes).map_err(|e| ReadError::Json {
        reason: if e.is_data() {
            // An untagged enum's own message says nothing of where the trouble is.
            format!(
                "expected an array of numbers or {{\"samples\": [...]}} (line {}, column {})",
                e.line(),
                e.column()
            )
        } else {
            e.to_string()
        },
    })?;
    let (samples, rate) = match parsed {
        JsonSignal::Array(samples) => (samples, None),
        JsonSignal::Object {
            samples,
            sample_rate_hz,
        } => (samples, sample_rate_hz),
    };
    if samples.len() > options.max_samples {
        return Err(ReadError::TooLong {
            max: options.max_samples,
        });
    }
    check_finite(&samples)?;
    Ok(RecordedChannel {
        sample_rate_hz: rate,
        ..RecordedChannel::new("0", samples)
    })
}
