//! Shaft speeds from tachometer (keyphasor) channels: pulse trains of `pulses_per_rev` pulses
//! per revolution.
//!
//! **Pulses.** A pulse starts where the signal rises through the level midway between its
//! lowest and highest values; the crossing time is interpolated linearly between the two
//! samples either side. The next pulse counts only after the signal has fallen below the level
//! by the hysteresis (a fraction of the range, default 0.1), so ringing and noise on an edge
//! make one pulse, not several.
//!
//! **Checks.** Each interval between pulses is compared with the median of its neighbours
//! (nine intervals around it): longer than 1.5 times is a missing pulse, shorter than half is
//! a spurious one; both are errors, since a speed read through them would be wrong by a
//! factor. Fewer than [`MIN_REVOLUTIONS`] revolutions is an error, as is a flat channel.
//! Intervals between 1.2 and 1.5 times the median are reported as warnings.
//!
//! **Speed.** The shaft's angle is the pulse count over `pulses_per_rev`, in revolutions,
//! linear between pulses ([`SpeedProfile`]); the mean speed over any stretch is the angle
//! turned over the time taken, so its error is the crossing times' error over the stretch's
//! length, not over one revolution.

use serde::{Deserialize, Serialize};

/// Fewest revolutions a tach channel must show.
pub const MIN_REVOLUTIONS: usize = 4;
/// An interval this many times its neighbours' median is a missing pulse.
pub const MISSING_PULSE_FACTOR: f64 = 1.5;
/// An interval under this fraction of its neighbours' median is a spurious pulse.
pub const SPURIOUS_PULSE_FACTOR: f64 = 0.5;
/// An interval this many times its neighbours' median is reported as irregular.
pub const IRREGULAR_FACTOR: f64 = 1.2;
/// Default hysteresis, as a fraction of the channel's range.
pub const DEFAULT_HYSTERESIS: f64 = 0.1;

/// Where a report's shaft speeds came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum SpeedSource {
    /// From tachometer pulse trains.
    Tach,
    /// Given (nominal or exact speeds), refined on the spectrum when nominal.
    #[default]
    Given,
    /// Estimated from the spectrum alone (tracked over time in a run-up).
    Estimated,
}

/// How a tach channel is read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TachOptions {
    /// Pulses per revolution (1 for a keyphasor).
    pub pulses_per_rev: u32,
    /// Hysteresis, a fraction of the channel's range, 0 to 0.5.
    pub hysteresis: f64,
}

impl Default for TachOptions {
    fn default() -> Self {
        Self {
            pulses_per_rev: 1,
            hysteresis: DEFAULT_HYSTERESIS,
        }
    }
}

/// Why a tach channel gives no speed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TachError {
    /// Pulses per revolution of 0.
    #[error("tach.pulses_per_rev: must be at least 1, got {value}")]
    BadPulsesPerRev {
        /// The pulses per revolution given.
        value: u32,
    },
    /// A tach channel that never changes: no pulses to count.
    #[error("tach channel {channel:?}: the signal is flat ({value}); no pulses")]
    Flat {
        /// The tach channel's name.
        channel: String,
        /// Its one value, in the channel's units.
        value: f64,
    },
    /// Too few pulses for the fewest revolutions a speed needs.
    #[error(
        "tach channel {channel:?}: {pulses} pulses at {pulses_per_rev} per revolution, fewer than {min} revolutions"
    )]
    TooFewPulses {
        /// The tach channel's name.
        channel: String,
        /// Pulses found.
        pulses: usize,
        /// Pulses per revolution.
        pulses_per_rev: u32,
        /// The fewest revolutions a speed needs.
        min: usize,
    },
    /// An interval far longer than its neighbours': pulses are missing.
    #[error(
        "tach channel {channel:?}: a gap of {gap_s:.6} s after the pulse at {at_s:.6} s, {ratio:.2} times its neighbours' median interval {median_s:.6} s: pulses are missing"
    )]
    MissingPulses {
        /// The tach channel's name.
        channel: String,
        /// The pulse before the gap, s.
        at_s: f64,
        /// The gap, s.
        gap_s: f64,
        /// The neighbouring intervals' median, s.
        median_s: f64,
        /// The gap over the median.
        ratio: f64,
    },
    /// An interval far shorter than its neighbours': a pulse too many.
    #[error(
        "tach channel {channel:?}: an interval of {gap_s:.6} s after the pulse at {at_s:.6} s, {ratio:.2} times its neighbours' median {median_s:.6} s: a spurious pulse (noise, or the wrong pulses per revolution)"
    )]
    SpuriousPulse {
        /// The tach channel's name.
        channel: String,
        /// The pulse before the interval, s.
        at_s: f64,
        /// The interval, s.
        gap_s: f64,
        /// The neighbouring intervals' median, s.
        median_s: f64,
        /// The interval over the median.
        ratio: f64,
    },
}

impl TachError {
    /// The request field the error is about.
    pub fn field(&self) -> &'static str {
        match self {
            Self::BadPulsesPerRev { .. } => "tach.pulses_per_rev",
            _ => "tach",
        }
    }
}

/// A shaft's angle against time: revolutions turned at each time, linear between.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedProfile {
    /// Rising times, s.
    pub times_s: Vec<f64>,
    /// Revolutions turned at each time (from 0 at the first).
    pub revolutions: Vec<f64>,
}

impl SpeedProfile {
    /// A profile through (time, revolutions) knots; at least two, times rising.
    pub fn new(times_s: Vec<f64>, revolutions: Vec<f64>) -> Self {
        assert!(times_s.len() >= 2 && times_s.len() == revolutions.len());
        Self {
            times_s,
            revolutions,
        }
    }

    /// Revolutions turned at `t`, s: linear between knots, extended at the ends with the
    /// first and last intervals' speeds.
    pub fn revolutions_at(&self, t: f64) -> f64 {
        let times = &self.times_s;
        let k = times.partition_point(|&x| x <= t).clamp(1, times.len() - 1);
        let (t0, t1) = (times[k - 1], times[k]);
        let (r0, r1) = (self.revolutions[k - 1], self.revolutions[k]);
        r0 + (r1 - r0) * (t - t0) / (t1 - t0)
    }

    /// Mean speed from `t0` to `t1`, Hz (revolutions per second).
    pub fn mean_hz(&self, t0: f64, t1: f64) -> f64 {
        (self.revolutions_at(t1) - self.revolutions_at(t0)) / (t1 - t0)
    }

    /// Speed at each revolution, rpm, at the revolution's middle: (time s, rpm).
    pub fn rpm_per_revolution(&self) -> Vec<(f64, f64)> {
        let (first, last) = (
            self.revolutions[0],
            *self.revolutions.last().expect("knots"),
        );
        let turns = (last - first).floor() as usize;
        (0..turns)
            .map(|k| {
                let (a, b) = (
                    self.time_at(first + k as f64),
                    self.time_at(first + k as f64 + 1.0),
                );
                (0.5 * (a + b), 60.0 / (b - a))
            })
            .collect()
    }

    /// The time at which `revolutions` were turned (inverse of [`Self::revolutions_at`]).
    pub fn time_at(&self, revolutions: f64) -> f64 {
        let r = &self.revolutions;
        let k = r
            .partition_point(|&x| x <= revolutions)
            .clamp(1, r.len() - 1);
        let (r0, r1) = (r[k - 1], r[k]);
        let (t0, t1) = (self.times_s[k - 1], self.times_s[k]);
        t0 + (t1 - t0) * (revolutions - r0) / (r1 - r0)
    }
}

/// A tach channel's speed profile and what was odd about its pulses.
#[derive(Debug, Clone, PartialEq)]
pub struct TachReading {
    /// The shaft's angle against time, from the pulses.
    pub profile: SpeedProfile,
    /// Irregular intervals that were not errors, in words with their numbers.
    pub warnings: Vec<String>,
}

/// Rising crossings of the mid level, s, with hysteresis `hysteresis` × range.
pub fn pulse_times(samples: &[f64], sample_rate_hz: f64, hysteresis: f64) -> Vec<f64> {
    let (low, high) = samples
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| {
            (l.min(x), h.max(x))
        });
    let level = 0.5 * (low + high);
    let rearm = level - hysteresis.clamp(0.0, 0.5) * (high - low);
    let mut armed = samples.first().is_some_and(|&x| x < level);
    let mut times = Vec::new();
    for (k, pair) in samples.windows(2).enumerate() {
        let (a, b) = (pair[0], pair[1]);
        if armed && b >= level && a < level {
            let fraction = (level - a) / (b - a);
            times.push((k as f64 + fraction) / sample_rate_hz);
            armed = false;
        }
        if b < rearm {
            armed = true;
        }
    }
    times
}

/// The median of `values` (not empty).
fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

/// Reads a tach channel: its pulses, checked, as a speed profile.
pub fn read_tach(
    channel: &str,
    samples: &[f64],
    sample_rate_hz: f64,
    options: &TachOptions,
) -> Result<TachReading, TachError> {
    let ppr = options.pulses_per_rev;
    if ppr == 0 {
        return Err(TachError::BadPulsesPerRev { value: ppr });
    }
    let (low, high) = samples
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| {
            (l.min(x), h.max(x))
        });
    if high.partial_cmp(&low) != Some(std::cmp::Ordering::Greater) {
        return Err(TachError::Flat {
            channel: channel.to_owned(),
            value: low,
        });
    }
    let times = pulse_times(samples, sample_rate_hz, options.hysteresis);
    let min = MIN_REVOLUTIONS * ppr as usize + 1;
    if times.len() < min {
        return Err(TachError::TooFewPulses {
            channel: channel.to_owned(),
            pulses: times.len(),
            pulses_per_rev: ppr,
            min: MIN_REVOLUTIONS,
        });
    }
    let warnings = check_intervals(channel, &times)?;
    let revolutions = (0..times.len())
        .map(|k| k as f64 / f64::from(ppr))
        .collect();
    Ok(TachReading {
        profile: SpeedProfile::new(times, revolutions),
        warnings,
    })
}

/// Each interval against its neighbours' median: errors for missing and spurious pulses,
/// warnings for irregular ones.
fn check_intervals(channel: &str, times: &[f64]) -> Result<Vec<String>, TachError> {
    let intervals: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    let mut warnings = Vec::new();
    for (k, &gap_s) in intervals.iter().enumerate() {
        let from = k.saturating_sub(4);
        let to = (k + 5).min(intervals.len());
        let mut around: Vec<f64> = intervals[from..to].to_vec();
        let median_s = median(&mut around);
        let ratio = gap_s / median_s;
        let at_s = times[k];
        let channel = channel.to_owned();
        if ratio > MISSING_PULSE_FACTOR {
            return Err(TachError::MissingPulses {
                channel,
                at_s,
                gap_s,
                median_s,
                ratio,
            });
        }
        if ratio < SPURIOUS_PULSE_FACTOR {
            return Err(TachError::SpuriousPulse {
                channel,
                at_s,
                gap_s,
                median_s,
                ratio,
            });
        }
        if ratio > IRREGULAR_FACTOR {
            warnings.push(format!(
                "tach channel {channel:?}: an interval of {gap_s:.6} s after the pulse at {at_s:.6} s is {ratio:.2} times its neighbours' median"
            ));
        }
    }
    Ok(warnings)
}
