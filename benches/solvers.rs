//! Which embedded pair is cheapest for the accuracy: `cargo bench --bench solvers`.
//!
//! For the preset with rub at two operating points (the paper's, lp 2000 rpm, and lp 2600
//! rpm, both at κ = 1.58; 2 s transient + 2 s record), each adaptive method runs at three
//! tolerance levels (rtol and both absolute tolerances scaled together from the defaults
//! 1e-6, 1e-11 m, 1e-8 m/s). Its accuracy is the worst relative difference of the N1, N2,
//! N2 − N1 and N1 + N2 amplitudes at nodes 5 and 7 (y) from a fixed-step RK4 run at 2 µs; its
//! cost is the wall time per simulated second (best of 3, one thread) and the right-hand-side
//! evaluations per simulated second.

use std::sync::atomic::AtomicBool;
use std::time::Instant;

use rotordiag::model::preset;
use rotordiag::simulation::{
    Channel, Direction, Progress, SimulationRequest, SimulationResult, simulate,
};
use rotordiag::solver::Method;

fn request(lp_rpm: f64) -> SimulationRequest {
    let mut request = SimulationRequest::at_speeds(
        [("lp".to_owned(), lp_rpm), ("hp".to_owned(), 1.58 * lp_rpm)].into(),
    );
    request.channels = [5, 7]
        .map(|node| Channel {
            node,
            direction: Direction::Y,
        })
        .to_vec();
    request
}

fn run(request: &SimulationRequest) -> (SimulationResult, f64) {
    let system = preset("dual-rotor-rig").expect("preset");
    let cancel = AtomicBool::new(false);
    let started = Instant::now();
    let result = simulate(
        &system,
        request,
        Progress {
            report: &mut |_| {},
            cancel: &cancel,
        },
    )
    .expect("simulates");
    (result, started.elapsed().as_secs_f64())
}

/// N1, N2, N2 − N1 and N1 + N2 amplitudes of both channels, m.
fn lines(result: &SimulationResult, lp_rpm: f64) -> Vec<f64> {
    let (n1, n2) = (lp_rpm / 60.0, 1.58 * lp_rpm / 60.0);
    let mut amplitudes = Vec::new();
    for channel in &result.channels {
        for frequency in [n1, n2, n2 - n1, n1 + n2] {
            let amplitude = channel
                .spectrum
                .peaks
                .iter()
                .filter(|p| (p.frequency_hz - frequency).abs() <= 0.2)
                .map(|p| p.amplitude)
                .fold(f64::NAN, f64::max);
            amplitudes.push(amplitude);
        }
    }
    amplitudes
}

fn main() {
    let methods = [
        ("Dormand-Prince 5(4)", Method::DormandPrince),
        ("Tsitouras 5(4)", Method::Tsitouras),
        ("Verner 6(5)", Method::Verner),
        ("DOP853", Method::Dop853),
    ];
    for lp_rpm in [2000.0, 2600.0] {
        let base = request(lp_rpm);
        let simulated = base.transient_time + base.record_time;
        let mut reference = base.clone();
        reference.solver.method = Method::Rk4;
        reference.solver.fixed_step = 2e-6;
        let (reference, _) = run(&reference);
        let expected = lines(&reference, lp_rpm);
        println!(
            "lp {lp_rpm} rpm, hp {} rpm, with rub ({} impacts in the RK4 record):",
            1.58 * lp_rpm,
            reference.rub[0].impacts
        );
        println!(
            "  {:<20} {:>6} {:>12} {:>14} {:>12}",
            "method", "scale", "worst line", "evaluations/s", "ms per s"
        );
        for (name, method) in methods {
            for scale in [10.0, 1.0, 0.1] {
                let mut request = base.clone();
                request.solver.method = method;
                request.solver.rtol *= scale;
                request.solver.atol_displacement *= scale;
                request.solver.atol_velocity *= scale;
                let mut best = f64::INFINITY;
                let mut last = None;
                for _ in 0..3 {
                    let (result, wall) = run(&request);
                    best = best.min(wall);
                    last = Some(result);
                }
                let result = last.expect("ran");
                let worst = lines(&result, lp_rpm)
                    .iter()
                    .zip(&expected)
                    .map(|(a, b)| (a / b - 1.0).abs())
                    .fold(0.0, f64::max);
                println!(
                    "  {name:<20} {scale:>6} {:>11.4}% {:>14.0} {:>12.1}",
                    100.0 * worst,
                    result.solver.rhs_evaluations as f64 / simulated,
                    best * 1e3 / simulated
                );
            }
        }
    }
}
