//! At the paper's point (lp 2000 rpm, κ = 1.58, with rub) the line amplitudes converge: a
//! tenfold tighter tolerance moves them by less than 0.5%, and the fixed-step RK4 reference
//! (5 µs, the step of docs/model.md §4's check) agrees within 1%. At an operating point the
//! integrator was never tuned on (lp 1800 rpm, κ = 1.4) the default integrator agrees with
//! RK4 at 2 µs within 1% too.

use std::collections::BTreeMap;

use rotordiag::simulation::{Channel, Direction, SimulationRequest, SimulationResult};
use rotordiag::solver::Method;

use super::{line_amplitude, paper_speeds, rig, run};

fn paper_point(configure: impl FnOnce(&mut SimulationRequest)) -> SimulationResult {
    at_point(paper_speeds(), configure)
}

fn at_point(
    speeds_rpm: BTreeMap<String, f64>,
    configure: impl FnOnce(&mut SimulationRequest),
) -> SimulationResult {
    let mut request = SimulationRequest::at_speeds(speeds_rpm);
    request.channels = [5, 7]
        .map(|node| Channel {
            node,
            direction: Direction::Y,
        })
        .to_vec();
    configure(&mut request);
    run(&rig(), &request)
}

/// N1, N2, N2 − N1 and N1 + N2 of a result, Hz.
fn lines(result: &SimulationResult) -> [(&'static str, f64); 4] {
    let (n1, n2) = (
        result.speeds_rpm["lp"] / 60.0,
        result.speeds_rpm["hp"] / 60.0,
    );
    [
        ("N1", n1),
        ("N2", n2),
        ("N2-N1", n2 - n1),
        ("N1+N2", n1 + n2),
    ]
}

fn assert_close(
    reference: &SimulationResult,
    other: &SimulationResult,
    tolerance: f64,
    what: &str,
) {
    for (index, node) in [(0, 5), (1, 7)] {
        for (name, frequency) in lines(reference) {
            let a = line_amplitude(reference, index, frequency, 0.2);
            let b = line_amplitude(other, index, frequency, 0.2);
            let change = (b / a - 1.0).abs();
            assert!(
                change < tolerance,
                "{what}: {name} at node {node} y moved from {a:e} to {b:e} m ({:.3}%)",
                100.0 * change
            );
        }
    }
}

#[test]
fn tenfold_tighter_tolerance_moves_no_line_by_half_a_percent() {
    let default = paper_point(|_| {});
    let tight = paper_point(|r| {
        r.solver.rtol = 1e-7;
        r.solver.atol_displacement /= 10.0;
        r.solver.atol_velocity /= 10.0;
    });
    assert_close(&tight, &default, 5e-3, "rtol 1e-6 against 1e-7");
}

#[test]
fn adaptive_integration_agrees_with_the_rk4_reference() {
    let adaptive = paper_point(|_| {});
    let reference = paper_point(|r| {
        r.solver.method = Method::Rk4;
        r.solver.fixed_step = 5e-6;
    });
    assert_close(&reference, &adaptive, 1e-2, "Dormand-Prince against RK4");
    // The discrete rub state sees the same contacts.
    assert_eq!(adaptive.rub[0].impacts, reference.rub[0].impacts);
}

/// A point away from the paper's, where the response is periodic (not the sensitive points
/// near 1500 and 2600 rpm, where two RK4 runs at 2 and 1 µs already differ by 1–2%).
#[test]
fn adaptive_integration_agrees_with_rk4_at_2_us_away_from_the_paper_point() {
    let speeds = BTreeMap::from([("lp".to_owned(), 1800.0), ("hp".to_owned(), 2520.0)]);
    let adaptive = at_point(speeds.clone(), |_| {});
    let reference = at_point(speeds, |r| {
        r.solver.method = Method::Rk4;
        r.solver.fixed_step = 2e-6;
    });
    assert_close(
        &reference,
        &adaptive,
        1e-3,
        "Dormand-Prince against RK4 at 2 µs",
    );
}
