//! A recording: the named channels of one acquisition, each with its samples and, where the
//! file carries them, its sample rate, start time and unit.

use super::ReadError;

/// One channel of a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedChannel {
    /// The channel's name in the file (a TDMS channel, a MAT variable or struct field, a UFF
    /// record's first ID line, a CSV column header).
    pub name: String,
    /// The group it belongs to (a TDMS group, a MAT struct), if any.
    pub group: Option<String>,
    /// The samples, in the sensor's units.
    pub samples: Vec<f64>,
    /// Hz, when the file gives it (TDMS `wf_increment`, a MAT `fs`, a UFF abscissa
    /// increment, a CSV time column).
    pub sample_rate_hz: Option<f64>,
    /// The first sample's time as the file writes it (RFC 3339 for TDMS `wf_start_time`).
    pub start_time: Option<String>,
    /// The samples' unit (TDMS `unit_string`, a UFF ordinate's units label).
    pub unit: Option<String>,
}

impl RecordedChannel {
    /// A channel of samples alone.
    pub fn new(name: impl Into<String>, samples: Vec<f64>) -> Self {
        Self {
            name: name.into(),
            group: None,
            samples,
            sample_rate_hz: None,
            start_time: None,
            unit: None,
        }
    }

    /// `group/name`, or the name alone without a group.
    pub fn qualified_name(&self) -> String {
        match &self.group {
            Some(group) => format!("{group}/{}", self.name),
            None => self.name.clone(),
        }
    }
}

/// The channels of one file, in the file's order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Recording {
    /// The file's channels.
    pub channels: Vec<RecordedChannel>,
}

impl Recording {
    /// Every channel's qualified name (`group/name`).
    pub fn names(&self) -> Vec<String> {
        self.channels
            .iter()
            .map(RecordedChannel::qualified_name)
            .collect()
    }

    /// The channel asked for: by qualified name (`group/name`), by name when only one channel
    /// has it, or by index from 0. `None` is the only channel; with several it is refused,
    /// listing them.
    pub fn channel(&self, asked: Option<&str>) -> Result<&RecordedChannel, ReadError> {
        let Some(asked) = asked else {
            return match &self.channels[..] {
                [] => Err(ReadError::Empty),
                [only] => Ok(only),
                _ => Err(ReadError::ChannelNeeded {
                    available: self.names(),
                }),
            };
        };
        if let Some(c) = self.channels.iter().find(|c| c.qualified_name() == asked) {
            return Ok(c);
        }
        let mut named = self.channels.iter().filter(|c| c.name == asked);
        match (named.next(), named.next()) {
            (Some(c), None) => return Ok(c),
            (Some(_), Some(_)) => {
                return Err(ReadError::AmbiguousChannel {
                    name: asked.to_owned(),
                    available: self.names(),
                });
            }
            _ => {}
        }
        match asked.trim().parse::<usize>() {
            Ok(index) => self
                .channels
                .get(index)
                .ok_or(ReadError::ChannelOutOfRange {
                    index,
                    channels: self.channels.len(),
                }),
            Err(_) => Err(ReadError::UnknownChannel {
                name: asked.to_owned(),
                available: self.names(),
            }),
        }
    }
}
