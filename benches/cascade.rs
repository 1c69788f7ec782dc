//! Cascade speed and parallel scaling: `cargo bench --bench cascade`.
//!
//! Sweeps the preset (rub at node 7, δ = 70 µm) over LP 1000–3200 rpm at κ = 1.58, recording
//! nodes 5 and 7 (y), rtol 1e-6, from rest:
//! - scaling: 24 speeds of 1 s transient + 1 s record, on one thread and on two (median of 3
//!   each), and the ratio;
//! - the target: 60 speeds of 2 s transient + 2 s record (4 s simulated at each) on
//!   every core (median of 3).

use std::sync::atomic::AtomicBool;
use std::time::Instant;

use rotordiag::model::preset;
use rotordiag::simulation::{
    CascadeRequest, Channel, Direction, Progress, SolverSettings, SpeedSweep, Start, cascade,
};

fn request(steps: usize, transient: f64, record: f64) -> CascadeRequest {
    CascadeRequest {
        speeds: SpeedSweep::Range {
            lp_rpm_start: 1000.0,
            lp_rpm_stop: 3200.0,
            steps,
            speed_ratio: 1.58,
        },
        transient_time: transient,
        record_time: record,
        sample_rate_hz: 5000.0,
        max_frequency_hz: 250.0,
        channels: [5, 7]
            .map(|node| Channel {
                node,
                direction: Direction::Y,
            })
            .to_vec(),
        start: Start::Rest,
        solver: SolverSettings::default(),
    }
}

/// Median wall time of three runs, s.
fn time(request: &CascadeRequest, threads: usize) -> f64 {
    let system = preset("dual-rotor-rig").expect("preset");
    let cancel = AtomicBool::new(false);
    let mut runs: Vec<f64> = (0..3)
        .map(|_| {
            let started = Instant::now();
            let result = cascade(
                &system,
                request,
                threads,
                Progress {
                    report: &mut |_| {},
                    cancel: &cancel,
                },
            )
            .expect("the cascade runs");
            assert!(result.points.iter().all(|p| p.error.is_none()));
            started.elapsed().as_secs_f64()
        })
        .collect();
    runs.sort_by(f64::total_cmp);
    runs[1]
}

fn main() {
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
    println!(
        "cascade of dual-rotor-rig, LP 1000-3200 rpm, κ 1.58, nodes 5 and 7 (y), rtol 1e-6; {cores} cores"
    );

    let scaling = request(24, 1.0, 1.0);
    let one = time(&scaling, 1);
    let two = time(&scaling, 2);
    println!(
        "  24 speeds × 2 s: 1 thread {one:.2} s, 2 threads {two:.2} s: {:.2}× faster (median of 3)",
        one / two
    );

    let target = request(60, 2.0, 2.0);
    let wall = time(&target, cores);
    println!(
        "  60 speeds × 4 s on {cores} threads: {wall:.2} s wall (median of 3; the engine-speed target is at most 2.5 s)"
    );
}
