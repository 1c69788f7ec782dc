//! Cascades against single simulations: each point is the simulation at its speeds, whatever
//! the number of threads, and the tracks are the points' labelled peaks.

use std::collections::BTreeMap;
use std::sync::atomic::AtomicBool;

use rotordiag::simulation::{
    CascadeError, CascadeRequest, Channel, Direction, Progress, SolverSettings, SpeedSweep, Start,
    cascade,
};

use super::{rig, run};

fn request() -> CascadeRequest {
    CascadeRequest {
        speeds: SpeedSweep::Range {
            lp_rpm_start: 1500.0,
            lp_rpm_stop: 2500.0,
            steps: 5,
            speed_ratio: 1.58,
        },
        transient_time: 0.5,
        record_time: 0.5,
        sample_rate_hz: 5000.0,
        max_frequency_hz: 200.0,
        channels: vec![Channel {
            node: 7,
            direction: Direction::Y,
        }],
        start: Start::Rest,
        solver: SolverSettings::default(),
    }
}

fn sweep(request: &CascadeRequest, threads: usize) -> rotordiag::simulation::CascadeResult {
    let cancel = AtomicBool::new(false);
    let mut seen = Vec::new();
    let result = cascade(
        &rig(),
        request,
        threads,
        Progress {
            report: &mut |f| seen.push(f),
            cancel: &cancel,
        },
    )
    .expect("the cascade runs");
    // Progress counts finished points: k / 5, rising, ending at 1.
    assert_eq!(seen, vec![0.2, 0.4, 0.6, 0.8, 1.0]);
    result
}

#[test]
fn every_point_is_the_simulation_at_its_speeds_on_any_number_of_threads() {
    let request = request();
    let one = sweep(&request, 1);
    let two = sweep(&request, 2);
    assert_eq!(one.threads, 1);
    assert_eq!(two.threads, 2);
    // Threads change the order of work, never a result.
    assert_eq!(one.points, two.points);
    assert_eq!(one.components, two.components);

    // 0.5 s records: 2 Hz bins to 200 Hz.
    assert_eq!(one.frequencies.resolution_hz, 2.0);
    assert_eq!(one.frequencies.bins, 101);
    assert_eq!(one.frequencies.max_frequency_hz, 200.0);

    for (k, point) in one.points.iter().enumerate() {
        let lp = 1500.0 + 250.0 * k as f64;
        let speeds = BTreeMap::from([("lp".to_owned(), lp), ("hp".to_owned(), 1.58 * lp)]);
        assert_eq!(point.speeds_rpm, speeds);
        let single = run(&rig(), &request.simulation(speeds));
        let channel = &point.channels[0];
        let expected: Vec<_> = single.channels[0]
            .spectrum
            .peaks
            .iter()
            .filter(|p| p.frequency_hz <= 200.0)
            .cloned()
            .collect();
        assert_eq!(channel.peaks, expected, "point {k}");
        assert_eq!(channel.verdict, single.channels[0].verdict);
        assert_eq!(point.rub, single.rub);
        // The grid holds the spectrum: the N1 bin's amplitude is within the Hann scalloping
        // loss (at most 15%) of the interpolated N1 peak.
        let n1 = point.rotor_frequencies_hz["lp"];
        let bin = (n1 / 2.0).round() as usize;
        let peak = expected
            .iter()
            .find(|p| p.label == "N1")
            .expect("N1 is labelled")
            .amplitude;
        let on_grid = channel.amplitudes[bin.saturating_sub(1)..=bin + 1]
            .iter()
            .fold(0.0f64, |m, a| m.max(*a));
        assert!(
            on_grid <= peak * 1.001 && on_grid >= 0.85 * peak,
            "point {k}: grid {on_grid:e}, peak {peak:e}"
        );
    }

    // Each track is the labelled peak of its line at each point.
    let n2_minus_n1 = one
        .components
        .iter()
        .find(|t| (t.m, t.n) == (-1, 1))
        .expect("N2-N1 is tracked");
    assert_eq!(n2_minus_n1.label, "N2-N1");
    for (point, amplitude) in one.points.iter().zip(&n2_minus_n1.amplitudes) {
        let labelled = point.channels[0]
            .peaks
            .iter()
            .filter(|p| p.m == Some(-1) && p.n == Some(1))
            .map(|p| p.amplitude)
            .reduce(f64::max);
        assert_eq!(*amplitude, labelled);
    }
}

#[test]
fn a_list_of_points_keeps_its_order_and_a_failed_point_keeps_its_error() {
    let mut request = request();
    request.speeds = SpeedSweep::Points(vec![
        BTreeMap::from([("lp".to_owned(), 2000.0), ("hp".to_owned(), 3160.0)]),
        BTreeMap::from([("lp".to_owned(), 1000.0), ("hp".to_owned(), 1500.0)]),
    ]);
    // Too few steps allowed for the faster point; the slower one still finishes.
    request.solver.max_steps = 12_000;
    let cancel = AtomicBool::new(false);
    let result = cascade(
        &rig(),
        &request,
        2,
        Progress {
            report: &mut |_| {},
            cancel: &cancel,
        },
    )
    .unwrap();
    assert_eq!(result.points[0].speeds_rpm["lp"], 2000.0);
    assert_eq!(result.points[1].speeds_rpm["lp"], 1000.0);
    let failed = &result.points[0];
    assert!(failed.channels.is_empty());
    assert!(
        failed.error.as_deref().unwrap().contains("steps"),
        "{:?}",
        failed.error
    );
    assert!(
        result.points[1].error.is_none(),
        "{:?}",
        result.points[1].error
    );
    assert_eq!(result.points[1].channels.len(), 1);
}

#[test]
fn a_cascade_whose_every_speed_failed_fails() {
    let mut request = request();
    request.speeds = SpeedSweep::Points(vec![
        BTreeMap::from([("lp".to_owned(), 2000.0), ("hp".to_owned(), 3160.0)]),
        BTreeMap::from([("lp".to_owned(), 2100.0), ("hp".to_owned(), 3300.0)]),
    ]);
    request.solver.max_steps = 100;
    let cancel = AtomicBool::new(false);
    let progress = Progress {
        report: &mut |_| {},
        cancel: &cancel,
    };
    match cascade(&rig(), &request, 2, progress) {
        Err(CascadeError::NoSpeedSucceeded { points: 2, first }) => {
            assert!(first.contains("steps"), "{first}")
        }
        other => panic!("expected every speed to fail, got {other:?}"),
    }
}

#[test]
fn a_cancelled_cascade_stops() {
    let cancel = AtomicBool::new(true);
    let error = cascade(
        &rig(),
        &request(),
        2,
        Progress {
            report: &mut |_| {},
            cancel: &cancel,
        },
    )
    .unwrap_err();
    assert!(error.to_string().contains("cancel"), "{error}");
}
