//! Diagnosis speed: `cargo bench --bench diagnose`.
//!
//! Reports the wall time of diagnosing a 1 000 000-sample signal (spectrum, peaks, speed
//! estimation, labels, verdict; median of 7 runs) and of reading a 1 000 000-line CSV file with
//! a time column (median of 5).

use std::hint::black_box;
use std::time::Instant;

use rotordiag::diagnosis::{DiagnosisOptions, diagnose};
use rotordiag::signal::readers::{Format, ReadOptions, read_signal};

const COUNT: usize = 1_000_000;
const RATE: f64 = 10_000.0;

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

/// Table 2's lines (docs/model.md §6) with a little deterministic noise.
fn signal() -> Vec<f64> {
    let lines = [
        (15.94, 0.05),
        (18.0, 0.15),
        (33.89, 1.0),
        (46.83, 0.05),
        (51.89, 0.7),
        (67.78, 0.15),
        (69.83, 0.05),
        (85.72, 0.05),
        (101.7, 0.05),
        (119.6, 0.05),
        (135.6, 0.05),
    ];
    let mut state = 1_u64;
    (0..COUNT)
        .map(|n| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let noise = ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.02;
            let t = n as f64 / RATE;
            lines
                .iter()
                .map(|(f, a)| a * (std::f64::consts::TAU * f * t).cos())
                .sum::<f64>()
                + noise
        })
        .collect()
}

fn main() {
    let samples = signal();
    let options = DiagnosisOptions::default();
    let mut times = Vec::new();
    let mut report = None;
    for _ in 0..7 {
        let started = Instant::now();
        report = Some(black_box(
            diagnose(&samples, RATE, None, &options).expect("diagnoses"),
        ));
        times.push(started.elapsed().as_secs_f64() * 1e3);
    }
    let report = report.expect("ran");
    println!(
        "diagnose {COUNT} samples (speeds estimated: N1 {:.3} Hz, N2 {:.3} Hz; {} peaks): {:.1} ms (median of 7; fastest {:.1})",
        report.speeds.n1_hz,
        report.speeds.n2_hz,
        report.peaks.len(),
        median(times.clone()),
        times.iter().copied().fold(f64::INFINITY, f64::min)
    );

    let mut csv = String::with_capacity(COUNT * 24);
    csv.push_str("time,displacement\n");
    for (n, x) in samples.iter().enumerate() {
        csv.push_str(&format!("{:.6},{x:.9e}\n", n as f64 / RATE));
    }
    let mut times = Vec::new();
    for _ in 0..5 {
        let started = Instant::now();
        let signal =
            read_signal(csv.as_bytes(), Format::Csv, &ReadOptions::default()).expect("reads");
        times.push(started.elapsed().as_secs_f64() * 1e3);
        assert_eq!(signal.samples.len(), COUNT);
    }
    println!(
        "read a {COUNT}-line CSV ({:.1} MB, time and value columns): {:.0} ms (median of 5)",
        csv.len() as f64 / 1e6,
        median(times)
    );
}
