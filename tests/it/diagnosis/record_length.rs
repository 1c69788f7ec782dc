//! How long a population's records are (`population_record`): the measurement's own, up to
//! 4 s, with a basis that says what that length resolves. The line distances are worked by
//! hand from the feature lines of docs/model.md §8 at each point.

use rotordiag::assessment::population_record;

fn at(lp_rpm: f64, kappa: f64, duration: f64) -> rotordiag::assessment::RecordChoice {
    population_record(lp_rpm / 60.0, lp_rpm * kappa / 60.0, duration)
}

#[test]
fn the_papers_point_is_read_at_the_measurements_resolution() {
    // N1 33.33 Hz, N2 52.67 Hz: N1/2 = 16.67 Hz stands 2.667 Hz from 2N1-N2 = 14.00 Hz and
    // from N2-N1 = 19.33 Hz, the closest pairs: 5.33 bins of a 2 s record; the beat 19.33 Hz
    // gives 38.7 periods.
    let choice = at(2000.0, 1.58, 2.0);
    assert_eq!(choice.record_time, 2.0, "{choice:?}");
    for part in [
        "whole 2.000 s",
        "N1/2",
        "2.667 Hz apart, 5.33 bins",
        "38.7 periods",
    ] {
        assert!(choice.basis.contains(part), "{part}: {}", choice.basis);
    }
    assert!(!choice.basis.contains("too close"), "{}", choice.basis);
}

#[test]
fn lines_closer_than_two_bins_are_named_as_such() {
    // LP 1700 rpm, κ 1.62: 3N1-N2 = 39.10 Hz and (N1+N2)/2 = 37.12 Hz stand 1.983 Hz apart,
    // the closest pair: 1.98 bins of a 1 s record, under the two that read as two peaks.
    let choice = at(1700.0, 1.62, 1.0);
    assert_eq!(choice.record_time, 1.0, "{choice:?}");
    for part in ["3N1-N2", "(N1+N2)/2", "1.983 Hz apart", "too close"] {
        assert!(choice.basis.contains(part), "{part}: {}", choice.basis);
    }
}

#[test]
fn a_long_measurement_is_read_on_its_last_four_seconds() {
    let choice = at(1900.0, 1.45, 10.0);
    assert_eq!(choice.record_time, 4.0, "{choice:?}");
    assert!(choice.basis.contains("last 4 s"), "{}", choice.basis);
}
