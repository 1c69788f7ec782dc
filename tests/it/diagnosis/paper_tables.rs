//! The paper's tables (docs/model.md §6) rebuilt as synthetic signals and read back.

use rotordiag::diagnosis::{DiagnosisOptions, SpeedOrigin, SpeedSource, diagnose};
use rotordiag::signal::LineKind;

use super::signals::tones;

/// Table 2, measured on the rig (ω1 = 2000 rpm, ω2 = 3150 rpm): frequency, component.
const TABLE_2: [(f64, &str); 11] = [
    (15.94, "2N1-N2"),
    (18.0, "N2-N1"),
    (33.89, "N1"),
    (46.83, "3N1-N2"),
    (51.89, "N2"),
    (67.78, "2N1"),
    (69.83, "2N2-N1"),
    (85.72, "N1+N2"),
    (101.7, "3N1"),
    (119.6, "2N1+N2"),
    (135.6, "4N1"),
];

/// Table 1, simulated, node 5 vertical, ω1 = 2000 rpm, κ = 1.58.
const TABLE_1: [(f64, &str); 13] = [
    (13.87, "2N1-N2"),
    (19.2, "N2-N1"),
    (33.07, "N1"),
    (38.4, "2N2-2N1"),
    (47.47, "3N1-N2"),
    (52.8, "N2"),
    (66.07, "2N1"),
    (71.47, "2N2-N1"),
    (80.53, "4N1-N2"),
    (85.87, "N1+N2"),
    (105.1, "2N2"),
    (118.9, "2N1+N2"),
    (133.3, "4N1"),
];

/// The fundamentals strongest, the rest an order of magnitude and more below.
fn amplitude(label: &str) -> f64 {
    match label {
        "N1" => 1.0,
        "N2" => 0.7,
        "N2-N1" | "2N1" => 0.15,
        _ => 0.05,
    }
}

#[test]
fn table_2_speeds_are_estimated_and_its_lines_labelled_as_the_paper_does() {
    // 4 s at 1 kHz (0.25 Hz bins), noise 1% of N1.
    let lines: Vec<(f64, f64)> = TABLE_2.iter().map(|&(f, l)| (f, amplitude(l))).collect();
    let samples = tones(1000.0, 4000, &lines, 0.01, 2);
    let report = diagnose(&samples, 1000.0, None, &DiagnosisOptions::default()).unwrap();

    assert_eq!(report.speeds.origin, SpeedOrigin::Estimated);
    assert!(report.speeds.estimated);
    assert!(
        (report.speeds.n1_hz - 33.89).abs() < 0.05,
        "{:?}",
        report.speeds
    );
    assert!(
        (report.speeds.n2_hz - 51.89).abs() < 0.05,
        "{:?}",
        report.speeds
    );
    assert!(report.speeds.explained_energy > 0.99, "{:?}", report.speeds);
    assert_eq!(report.peaks.len(), TABLE_2.len(), "{:#?}", report.peaks);
    for (peak, (frequency, label)) in report.peaks.iter().zip(TABLE_2) {
        assert!((peak.frequency_hz - frequency).abs() < 0.025, "{peak:?}");
        if frequency == 46.83 {
            // 3N1 − N2 is 49.78 Hz, 2.95 Hz away: five bins of the paper's 0.53 Hz, far past
            // the read-off error it allows for. No other line of order 4 is nearer; unmatched.
            assert_eq!(peak.kind, LineKind::Unmatched, "{peak:?}");
            assert_eq!((peak.m, peak.n), (None, None));
        } else {
            assert_eq!(peak.label, label, "{peak:?}");
            assert!(peak.error_hz.unwrap().abs() <= peak.tolerance_hz.unwrap());
        }
    }
    assert!(report.verdict.rub_impact, "{:?}", report.verdict);
}

#[test]
fn table_1_at_its_resolution_with_nominal_speeds_is_labelled_as_the_paper_does() {
    // 1.875 s at 1.2 kHz: the paper's 0.533 Hz bins, on which its frequencies fall.
    let lines: Vec<(f64, f64)> = TABLE_1.iter().map(|&(f, l)| (f, amplitude(l))).collect();
    let samples = tones(1200.0, 2250, &lines, 0.002, 1);
    let options = DiagnosisOptions {
        speeds: SpeedSource::Nominal {
            n1_hz: 2000.0 / 60.0,
            n2_hz: 3160.0 / 60.0,
            window: 0.02,
        },
        ..DiagnosisOptions::default()
    };
    let report = diagnose(&samples, 1200.0, None, &options).unwrap();
    assert!((report.resolution_hz - 0.5333).abs() < 1e-3);
    assert_eq!(report.speeds.origin, SpeedOrigin::Refined);
    assert!(!report.speeds.estimated);
    assert_eq!(report.peaks.len(), TABLE_1.len(), "{:#?}", report.peaks);
    for (peak, (frequency, label)) in report.peaks.iter().zip(TABLE_1) {
        assert!((peak.frequency_hz - frequency).abs() < 0.05, "{peak:?}");
        assert_eq!(peak.label, label, "{peak:?}");
    }
}
