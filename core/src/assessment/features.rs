//! What the classifier reads in a record: the amplitudes of chosen combination lines
//! m·N1 + n·N2 (and half orders m·N1/2 + n·N2/2) relative to the fundamentals and the
//! broadband floor between the lines, as log10 ratios; the high band's impulsiveness; and the
//! biphase of the strongest mixed lines and harmonics, which says what kind of nonlinearity
//! made them.

use crate::signal::{Impulsiveness, Spectrum, Window, combination_label, half_order_label};

/// The half-order lines read, (m, n) for m·N1/2 + n·N2/2 with m + n odd or m, n odd: the
/// sub-harmonics a heavy rub makes.
pub const HALF_ORDER_LINES: [(i32, i32); 3] = [(1, 0), (0, 1), (1, 1)];

/// Features read per sensor: [`FEATURE_LINES`], then [`HALF_ORDER_LINES`], then the
/// broadband floor, then the high band's kurtosis and beat modulation
/// ([`crate::signal::Impulsiveness`]): [`LEVEL_FEATURES`] in all; then two for each of
/// [`COUPLED_LINES`] ([`LineReading::features`]).
pub const FEATURES: usize = LEVEL_FEATURES + 2 * COUPLED_LINES.len();

/// The features that are levels (log10 ratios): every feature before the biphases.
pub const LEVEL_FEATURES: usize = FEATURE_LINES.len() + HALF_ORDER_LINES.len() + 3;

/// The lines whose biphase is read: the difference and sum lines, the harmonics, and the two
/// second-order mixed lines. Over the quick fleet's two seeds the six held what all fourteen
/// lines gave (docs/validation.md, "The biphase").
pub const COUPLED_LINES: [(i32, i32); 6] = [(-1, 1), (1, 1), (2, 0), (0, 2), (2, -1), (-1, 2)];

/// How far above the broadband floor a line's largest bin may stand in the noise alone, in
/// decades: a biphase counts from there. Without it a healthy machine's weak lines gave
/// vectors of about 0.2 in a random direction, and the twin of the machines test read two of
/// its four healthy records rub (docs/validation.md, "The biphase").
const NOISE_HEIGHT: f64 = 0.5;

/// Index of the broadband floor among the features.
const FLOOR: usize = FEATURE_LINES.len() + HALF_ORDER_LINES.len();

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
/// A line closer than this to N1, N2 or 0 Hz, in bins, is not told apart from it: the Hann
/// main lobe's half-width (2 bins) plus the band it is read in, and one bin of margin. Near
/// 0 Hz a line (3N1 − 2N2 at κ near 1.5) would read the record's mean, the static deflection
/// under gravity.
const UNRESOLVED_BINS: f64 = 5.0;

/// A spectrum read at the lines of [`FEATURE_LINES`] for shaft speeds `n1_hz`, `n2_hz`.
#[derive(Debug, Clone, PartialEq)]
pub struct LineReading {
    /// √(A(N1)² + A(N2)²), in the signal's units.
    pub fundamental: f64,
    /// The features, [`FEATURES`] of them: log10(A / fundamental) of each feature line, then
    /// each half-order line, floored at −5; the log10 of the broadband floor (the median
    /// amplitude up to 4·max(N1, N2)) over the fundamental; log10 of the high band's kurtosis
    /// over 3 (0 for Gaussian noise) and log10 of its beat modulation (floored at 1e-3); then
    /// for each of [`COUPLED_LINES`] s·cos θ and s·sin θ. θ is the line's biphase, its phase
    /// less m times N1's and n times N2's at the record's centre: the unbalances' phases
    /// cancel from it, and what is left is fixed by the nonlinearity that made the line (a
    /// rub's friction turns its lines from the bearings' radial ones). s is the line's height
    /// above the broadband floor in decades less half a decade, clamped to 0–1: a line in the
    /// noise, whose phase says nothing, gives 0 (its largest bin stands about 0.2 decades
    /// above the floor, the median bin).
    pub features: Vec<f64>,
    /// The share of the spectrum's power (1 Hz to the top of the spectrum) within 2 bins
    /// (`SEARCH_BINS`) of N1 and N2, 0 to 1: near 1 when the speeds explain the record, near 0
    /// when they are wrong or the speed was not constant. Not a feature: what says whether the
    /// measurement belongs to the family at all.
    pub fundamental_share: f64,
}

/// The power within [`SEARCH_BINS`] of `frequency_hz`.
fn power_near(spectrum: &Spectrum, frequency_hz: f64) -> f64 {
    let centre = frequency_hz / spectrum.resolution_hz;
    if !(centre.is_finite() && centre > 0.0) {
        return 0.0;
    }
    let low = (centre - SEARCH_BINS).floor().max(1.0) as usize;
    let high = ((centre + SEARCH_BINS).ceil() as usize + 1).min(spectrum.amplitudes.len());
    spectrum
        .amplitudes
        .get(low..high)
        .map_or(0.0, |band| band.iter().map(|a| a * a).sum())
}

/// The share of the power from 1 Hz up that lies near N1 and N2 (the two bands counted once
/// where they overlap).
fn fundamental_share(spectrum: &Spectrum, n1_hz: f64, n2_hz: f64) -> f64 {
    let low = (1.0 / spectrum.resolution_hz).ceil().max(1.0) as usize;
    let total: f64 = spectrum
        .amplitudes
        .get(low..)
        .map_or(0.0, |band| band.iter().map(|a| a * a).sum());
    let apart = (n2_hz - n1_hz).abs() / spectrum.resolution_hz > 2.0 * SEARCH_BINS + 1.0;
    let near = power_near(spectrum, n1_hz)
        + if apart {
            power_near(spectrum, n2_hz)
        } else {
            0.0
        };
    if total > 0.0 {
        (near / total).min(1.0)
    } else {
        0.0
    }
}

/// The median amplitude from 1 Hz to `top_hz`: the floor between the lines.
fn broadband_floor(spectrum: &Spectrum, top_hz: f64) -> f64 {
    let low = (1.0 / spectrum.resolution_hz).ceil().max(1.0) as usize;
    let high = ((top_hz / spectrum.resolution_hz) as usize).min(spectrum.amplitudes.len());
    let mut band: Vec<f64> = spectrum
        .amplitudes
        .get(low..high)
        .unwrap_or_default()
        .to_vec();
    if band.is_empty() {
        return 0.0;
    }
    band.sort_by(f64::total_cmp);
    band[band.len() / 2]
}

/// The largest amplitude within 2 bins (`SEARCH_BINS`) of `frequency_hz` (0 outside the
/// spectrum).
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

/// Every line the features read, with its label: the fundamentals, [`FEATURE_LINES`] and the
/// half orders, at speeds `n1_hz`, `n2_hz`; frequencies in Hz, as |m·N1 + n·N2|.
fn read_lines(n1_hz: f64, n2_hz: f64) -> Vec<(f64, String)> {
    let whole = [(1, 0), (0, 1)]
        .iter()
        .chain(FEATURE_LINES.iter())
        .map(|&(m, n)| {
            let frequency = line_frequency((m, n), n1_hz, n2_hz).abs();
            (frequency, combination_label(m, n))
        });
    let halves = HALF_ORDER_LINES.iter().map(|&(m, n)| {
        let frequency = 0.5 * line_frequency((m, n), n1_hz, n2_hz).abs();
        (frequency, half_order_label(m, n))
    });
    whole.chain(halves).collect()
}

/// The two feature lines that stand closest together at speeds `n1_hz`, `n2_hz` (lines that
/// coincide, at commensurate speeds, count as one): their distance, Hz, and their labels.
pub fn closest_feature_lines(n1_hz: f64, n2_hz: f64) -> Option<(f64, [String; 2])> {
    let lines = read_lines(n1_hz, n2_hz);
    let scale = n1_hz.abs().max(n2_hz.abs());
    let mut closest: Option<(f64, [String; 2])> = None;
    for (i, (a, label_a)) in lines.iter().enumerate() {
        for (b, label_b) in &lines[i + 1..] {
            let apart = (a - b).abs();
            let coincide = apart <= 1e-9 * scale;
            if !coincide && closest.as_ref().is_none_or(|(d, _)| apart < *d) {
                closest = Some((apart, [label_a.clone(), label_b.clone()]));
            }
        }
    }
    closest
}

/// Least beat modulation told apart from none.
const MODULATION_FLOOR: f64 = 1e-3;

impl LineReading {
    /// The reading of a record: its Hann spectrum's lines and its high band's impulsiveness.
    pub fn of_record(samples: &[f64], sample_rate_hz: f64, n1_hz: f64, n2_hz: f64) -> Self {
        Self::of_record_beside(samples, sample_rate_hz, [n1_hz, n2_hz], [n1_hz, n2_hz])
    }

    /// The reading of a record at its speeds `speeds_hz`, to be set beside rigs simulated at
    /// `population_hz` (the population's speeds, up to 0.1% away on the service's grid): a line is read
    /// in the record exactly where it is in the rigs, since whether a line stands clear of a
    /// fundamental's lobe is decided at `population_hz`. Near the limit a 0.1% step of the
    /// speeds would otherwise read a fundamental's leakage in the record and nothing in every
    /// rig: dozens of spreads apart, for a healthy record.
    pub fn of_record_beside(
        samples: &[f64],
        sample_rate_hz: f64,
        [n1_hz, n2_hz]: [f64; 2],
        population_hz: [f64; 2],
    ) -> Self {
        let spectrum = Spectrum::new(samples, sample_rate_hz, Window::Hann);
        let mut reading = Self::of_lines(&spectrum, n1_hz, n2_hz, population_hz);
        let high = Impulsiveness::of(samples, sample_rate_hz, n1_hz, n2_hz);
        let biphases = biphases(samples, sample_rate_hz, [n1_hz, n2_hz], &reading.features);
        reading.features.extend([
            (high.kurtosis / 3.0).max(1e-3).log10(),
            high.beat_modulation.max(MODULATION_FLOOR).log10(),
        ]);
        reading.features.extend(biphases);
        reading
    }

    /// The lines of a spectrum alone (its levels but the high band's), each read where it
    /// stands clear of the fundamentals at speeds `resolve_hz`.
    fn of_lines(spectrum: &Spectrum, n1_hz: f64, n2_hz: f64, resolve_hz: [f64; 2]) -> Self {
        let fundamental = amplitude_near(spectrum, n1_hz)
            .hypot(amplitude_near(spectrum, n2_hz))
            .max(f64::MIN_POSITIVE);
        let ratio = |a: f64| (a / fundamental).max(RATIO_FLOOR).log10();
        // A line inside a fundamental's lobe reads the fundamental, by an amount that turns
        // on a fraction of a bin: it reads as nothing instead, for the rigs as for the record.
        let [r1, r2] = resolve_hz;
        let resolved = |f: f64| {
            let apart = (f - r1).abs().min((f - r2).abs()).min(f.abs());
            apart / spectrum.resolution_hz > UNRESOLVED_BINS
        };
        let read = |scale: f64, line: (i32, i32)| {
            if resolved(scale * line_frequency(line, r1, r2)) {
                amplitude_near(spectrum, scale * line_frequency(line, n1_hz, n2_hz))
            } else {
                0.0
            }
        };
        let whole = FEATURE_LINES.iter().map(|&line| read(1.0, line));
        let halves = HALF_ORDER_LINES.iter().map(|&line| read(0.5, line));
        let floor = broadband_floor(spectrum, 4.0 * n1_hz.max(n2_hz));
        let features = whole.chain(halves).chain([floor]).map(ratio).collect();
        Self {
            fundamental,
            features,
            fundamental_share: fundamental_share(spectrum, n1_hz, n2_hz),
        }
    }
}

/// The phase at the record's centre (sample N/2, about which the periodic Hann window is
/// symmetric) of the Hann-windowed `windowed` samples at `frequency_hz` (a negative
/// frequency: its conjugate's). A biphase does not depend on that choice: a time shift turns
/// a line m·N1 + n·N2 by m and n times what it turns N1 and N2.
fn phase_at(windowed: &[f64], sample_rate_hz: f64, frequency_hz: f64) -> f64 {
    let centre = windowed.len() as f64 / 2.0;
    let step = -std::f64::consts::TAU * frequency_hz.abs() / sample_rate_hz;
    let (turn_sin, turn_cos) = step.sin_cos();
    let (mut sin, mut cos) = (-step * centre).sin_cos();
    let (mut re, mut im) = (0.0, 0.0);
    for x in windowed {
        re += x * cos;
        im += x * sin;
        (cos, sin) = (
            cos * turn_cos - sin * turn_sin,
            cos * turn_sin + sin * turn_cos,
        );
    }
    im.atan2(re) * frequency_hz.signum()
}

/// The biphase features of `samples` ([`LineReading::features`]), given its `levels`.
fn biphases(samples: &[f64], sample_rate_hz: f64, [n1, n2]: [f64; 2], levels: &[f64]) -> Vec<f64> {
    let len = samples.len();
    let windowed: Vec<f64> = samples
        .iter()
        .enumerate()
        .map(|(k, x)| x * Window::Hann.coefficient(k, len))
        .collect();
    let phase = |f: f64| phase_at(&windowed, sample_rate_hz, f);
    let (phi1, phi2) = (phase(n1), phase(n2));
    COUPLED_LINES
        .iter()
        .flat_map(|&(m, n)| {
            let height = FEATURE_LINES
                .iter()
                .position(|&line| line == (m, n))
                .map_or(0.0, |i| levels[i] - levels[FLOOR]);
            let strength = (height - NOISE_HEIGHT).clamp(0.0, 1.0);
            let theta =
                phase(line_frequency((m, n), n1, n2)) - f64::from(m) * phi1 - f64::from(n) * phi2;
            [strength * theta.cos(), strength * theta.sin()]
        })
        .collect()
}
