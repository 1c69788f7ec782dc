//! What the classifier reads in a spectrum: the amplitudes of chosen combination lines
//! m·N1 + n·N2 relative to the fundamentals, as log10 ratios.

use crate::signal::Spectrum;

/// The lines read, (m, n): the harmonics, the difference and sum lines, and the LP- and
/// HP-dominant mixed lines up to third order, where rub and bearing clearance differ most.
pub const FEATURE_LINES: [(i32, i32); 14] = [
    (2, 0),
    (3, 0),
    (0, 2),
    (0, 3),
    (-1, 1),
    (1, 1),
    (2, -1),
    (3, -1),
    (2, 1),
    (-1, 2),
    (-1, 3),
    (1, 2),
    (3, -2),
    (-2, 3),
];

/// The smallest ratio told apart from nothing: a line 100 dB below the fundamentals.
const RATIO_FLOOR: f64 = 1e-5;
/// Half-width of the band a line's amplitude is read in, bins.
const SEARCH_BINS: f64 = 2.0;

/// A spectrum read at the lines of [`FEATURE_LINES`] for shaft speeds `n1_hz`, `n2_hz`.
#[derive(Debug, Clone, PartialEq)]
pub struct LineReading {
    /// √(A(N1)² + A(N2)²), in the signal's units.
    pub fundamental: f64,
    /// log10(A / fundamental) of each feature line, floored at −5.
    pub log_ratios: Vec<f64>,
}

/// The largest amplitude within [`SEARCH_BINS`] of `frequency_hz` (0 outside the spectrum).
pub fn amplitude_near(spectrum: &Spectrum, frequency_hz: f64) -> f64 {
    if frequency_hz.is_nan() || frequency_hz <= 0.0 {
        return 0.0;
    }
    let centre = frequency_hz / spectrum.resolution_hz;
    let low = (centre - SEARCH_BINS).floor().max(1.0) as usize;
    let high = ((centre + SEARCH_BINS).ceil() as usize).min(spectrum.amplitudes.len());
    spectrum
        .amplitudes
        .get(low..high)
        .map_or(0.0, |band| band.iter().copied().fold(0.0, f64::max))
}

/// Frequency of m·N1 + n·N2, Hz.
pub fn line_frequency((m, n): (i32, i32), n1_hz: f64, n2_hz: f64) -> f64 {
    f64::from(m) * n1_hz + f64::from(n) * n2_hz
}

impl LineReading {
    pub fn of(spectrum: &Spectrum, n1_hz: f64, n2_hz: f64) -> Self {
        let fundamental = amplitude_near(spectrum, n1_hz)
            .hypot(amplitude_near(spectrum, n2_hz))
            .max(f64::MIN_POSITIVE);
        let log_ratios = FEATURE_LINES
            .iter()
            .map(|&line| {
                let a = amplitude_near(spectrum, line_frequency(line, n1_hz, n2_hz));
                (a / fundamental).max(RATIO_FLOOR).log10()
            })
            .collect();
        Self {
            fundamental,
            log_ratios,
        }
    }
}
