//! Simulation speed: `cargo bench --bench simulate`.
//!
//! Reports, for the preset with rub at the paper's point (lp 2000 rpm, hp 3160 rpm, rtol 1e-6,
//! 2 s transient + 2 s record), the wall time per simulated second (median of 7 runs, one
//! thread), the cost of one right-hand-side evaluation of the equations of motion, and the
//! throughput of a model-based verdict's population of 64 rigs (simulations per second on two
//! threads, 4 s, 2 s and 1 s records); beside them the engine at the population's tolerances
//! (the accuracy budget's) and the fixed-step RK4 reference it is checked against.
//!
//! With `ROTORDIAG_BENCH_ONCE=1` it runs the simulation once and stops: the run to count
//! under `valgrind --tool=callgrind` or to profile under `perf record`, whose figures do not
//! wander with the machine's load as the wall times do.

use std::hint::black_box;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use rotordiag::assessment::{Population, PopulationSettings, population_solver};
use rotordiag::model::{Model, RotorDynamics, preset};
use rotordiag::simulation::{Channel, Direction, Progress, SimulationRequest, Start, simulate};
use rotordiag::solver::{Method, OdeSystem};

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

fn main() {
    let system = preset("dual-rotor-rig").expect("preset");
    let mut request =
        SimulationRequest::at_speeds([("lp".to_owned(), 2000.0), ("hp".to_owned(), 3160.0)].into());
    request.channels = [5, 7]
        .map(|node| Channel {
            node,
            direction: Direction::Y,
        })
        .to_vec();
    let simulated = request.transient_time + request.record_time;
    let cancel = AtomicBool::new(false);

    let once = std::env::var_os("ROTORDIAG_BENCH_ONCE").is_some();
    let mut per_second = Vec::new();
    let mut last = None;
    for _ in 0..if once { 1 } else { 7 } {
        let started = Instant::now();
        let result = simulate(
            &system,
            &request,
            Progress {
                report: &mut |_| {},
                cancel: &cancel,
            },
        )
        .expect("simulates");
        per_second.push(started.elapsed().as_secs_f64() * 1e3 / simulated);
        last = Some(result);
    }
    let result = last.expect("ran");
    if once {
        println!("one run: {:?}", result.solver);
        return;
    }
    let stats = result.solver;
    println!(
        "simulate dual-rotor-rig with rub, lp 2000 rpm, hp 3160 rpm, rtol 1e-6, {simulated} s simulated:"
    );
    println!(
        "  {:.1} ms wall per simulated second (median of 7; fastest {:.1})",
        median(per_second.clone()),
        per_second.iter().copied().fold(f64::INFINITY, f64::min)
    );
    println!(
        "  {:.0} right-hand-side evaluations, {:.0} accepted and {:.0} rejected steps per simulated second; {} impacts in the record",
        stats.rhs_evaluations as f64 / simulated,
        stats.accepted_steps as f64 / simulated,
        stats.rejected_steps as f64 / simulated,
        result.rub[0].impacts
    );
    budget_engine(&system, &request);

    // One right-hand side on a state in contact with the limiter, at varying times.
    let model = Model::new(&system).expect("valid");
    let speeds = model.rotor_speeds(&request.speeds_rpm).expect("speeds");
    let dynamics = RotorDynamics::new(&model, &speeds, 0.0);
    let n = dynamics.dimension();
    let mut state = vec![0.0; n];
    let b7 = model.node_body(7).expect("node 7");
    state[2 * b7 + 1] = -7.2e-5; // 2 µm into the limiter
    state[n / 2 + 2 * b7 + 1] = -0.01;
    for (k, node) in [1, 3, 5, 9].into_iter().enumerate() {
        let b = model.node_body(node).expect("node");
        state[2 * b + 1] = -1e-5 - 1e-6 * k as f64; // bearings loaded past their clearance
    }
    let mut dydt = vec![0.0; n];
    let evaluations = 2_000_000;
    // Times as far apart as a simulation's evaluations are on average (1/72 458 s), so that
    // the phases' table starts a new cell as often as it does in the integration.
    let spacing = 1.38e-5;
    let mut times = Vec::new();
    for _ in 0..5 {
        let started = Instant::now();
        for k in 0..evaluations {
            dynamics.rhs(black_box(k as f64 * spacing), black_box(&state), &mut dydt);
            black_box(&dydt);
        }
        times.push(started.elapsed().as_secs_f64() * 1e9 / evaluations as f64);
    }
    println!(
        "right-hand side ({n} states, 4 ball bearings of 8 balls, 1 limiter in contact): {:.0} ns per evaluation (median of 5)",
        median(times)
    );

    population_throughput(&system, &cancel);
}

/// Wall time per simulated second of `request` on one thread (median of `runs`; fastest).
fn per_simulated_second(
    system: &rotordiag::model::RotorSystem,
    request: &SimulationRequest,
    runs: usize,
) -> (f64, f64) {
    let cancel = AtomicBool::new(false);
    let simulated = request.transient_time + request.record_time;
    let times: Vec<f64> = (0..runs)
        .map(|_| {
            let started = Instant::now();
            let progress = Progress {
                report: &mut |_| {},
                cancel: &cancel,
            };
            black_box(simulate(system, request, progress).expect("simulates"));
            started.elapsed().as_secs_f64() * 1e3 / simulated
        })
        .collect();
    let fastest = times.iter().copied().fold(f64::INFINITY, f64::min);
    (median(times), fastest)
}

/// The engine at the population's tolerances (the accuracy budget) beside the fixed-step RK4
/// reference at 2 µs it is checked against, at the paper's point from the static equilibrium.
fn budget_engine(system: &rotordiag::model::RotorSystem, base: &SimulationRequest) {
    let population = SimulationRequest {
        start: Start::StaticEquilibrium,
        solver: population_solver(),
        ..base.clone()
    };
    let (median_ms, fastest) = per_simulated_second(system, &population, 7);
    println!(
        "  at the population's tolerances (atol_velocity {:e} m/s, the accuracy budget's): {median_ms:.1} ms wall per simulated second (median of 7; fastest {fastest:.1})",
        population.solver.atol_velocity
    );
    let mut reference = SimulationRequest {
        transient_time: 0.1,
        record_time: 0.4,
        ..population
    };
    reference.solver.method = Method::Rk4;
    reference.solver.fixed_step = 2e-6;
    let (median_ms, _) = per_simulated_second(system, &reference, 3);
    println!(
        "  the RK4 reference at 2 µs (0.5 s simulated): {median_ms:.1} ms wall per simulated second (median of 3)"
    );
}

/// A model-based verdict's population of 64 rigs, healthy and rubbing, at the paper's point:
/// 0.5 s transient from the static equilibrium and a 4 s, 2 s or 1 s record at 2 kHz, on two
/// threads; the simulations it ran (a rubbing rig that never touched stands for its healthy
/// run).
fn population_throughput(system: &rotordiag::model::RotorSystem, cancel: &AtomicBool) {
    for record_time in [4.0, 2.0, 1.0] {
        let settings = PopulationSettings {
            rigs: 64,
            threads: 2,
            record_time,
            ..PopulationSettings::default()
        };
        let mut walls = Vec::new();
        let mut simulations = 0;
        for _ in 0..3 {
            let started = Instant::now();
            let population = Population::simulate(
                system,
                [2000.0, 3160.0],
                vec![Channel {
                    node: 7,
                    direction: Direction::Y,
                }],
                settings.clone(),
                Progress {
                    report: &mut |_| {},
                    cancel,
                },
            )
            .expect("the population simulates");
            walls.push(started.elapsed().as_secs_f64());
            simulations = population.simulations;
            black_box(population);
        }
        let wall = median(walls);
        println!(
            "population of {} rigs healthy and rubbing ({simulations} simulations of {} s + {record_time} s run for {}), two threads: {wall:.2} s wall, {:.1} simulations per second (median of 3)",
            settings.rigs,
            settings.transient_time,
            2 * settings.rigs,
            simulations as f64 / wall
        );
    }
}
