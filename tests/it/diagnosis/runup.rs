//! A run-up made by the project's own simulation: the preset at node 7 (y), LP from 1400 to
//! 2787.5 rpm in 112 stationary steps of 0.25 s (12.5 rpm each), HP at 1.58 × LP, the rub limiter
//! in place only from 2100 to 2450 rpm (elsewhere the rig has none). The steps are joined with
//! phase continuity: each step's unbalance phases are set so that every shaft's angle runs
//! on from where the last step left it, and the tach pulse trains (two pulses per revolution
//! on each shaft) are written from those angles. Each step's record is taken less its own mean (the
//! sag of node 7 changes with speed; its steps at the joins are an artefact of the staircase).
//!
//! The truth: the speeds of the steps, and the band of the steps whose simulation touched the
//! limiter for at least 5% of the time. The analysis must find the band within one window
//! (2 s, eight steps: 100 rpm of N1) at either end, and each window's mean speeds within 0.2%,
//! from the tach and, separately, from the spectrum alone.

use std::collections::BTreeMap;
use std::f64::consts::TAU;
use std::sync::OnceLock;

use rotordiag::diagnosis::runup::{
    RunupAnalysis, ShaftProfiles, analyse_runup, is_runup, track_speeds,
};
use rotordiag::diagnosis::{DiagnosisOptions, Reading};
use rotordiag::model::{RotorSystem, preset};
use rotordiag::signal::tach::{SpeedSource, TachError, TachOptions, pulse_times, read_tach};
use rotordiag::simulation::{Channel, Direction, Progress, SimulationRequest, simulate};

const RATE_HZ: f64 = 5000.0;
const STEP_S: f64 = 0.25;
const STEPS: usize = 112;
const RATIO: f64 = 1.58;
const WINDOW_S: f64 = 2.0;
/// Least contact fraction of a step that counts as rubbing.
const MIN_CONTACT: f64 = 0.05;

fn lp_rpm(step: usize) -> f64 {
    1400.0 + 12.5 * step as f64
}

/// The simulated run-up: node 7 y, the tach channels, each step's contact fraction.
pub struct Runup {
    pub vibration: Vec<f64>,
    pub tach_lp: Vec<f64>,
    pub tach_hp: Vec<f64>,
    pub contact: Vec<f64>,
}

/// A keyphasor's pulse: 5 V, Gaussian in the angle from each mark (width 0.15 rad).
fn pulse(angle: f64, marks: f64) -> f64 {
    let from_mark = (angle * marks / TAU).fract() * TAU / marks;
    let wrapped = from_mark.min(TAU / marks - from_mark);
    5.0 * (-(wrapped / 0.15).powi(2)).exp()
}

/// The rig at one step: the limiter only in the band, unbalance phases continuing `angles`
/// (LP, HP, rad) at the record's start.
fn step_system(rpm: [f64; 2], angles: [f64; 2], transient_s: f64) -> RotorSystem {
    let mut system = preset("dual-rotor-rig").unwrap();
    if !(2100.0..=2450.0).contains(&rpm[0]) {
        system.rubs.clear();
    }
    let rotor_of = |node: u32| {
        let rotor = &system.nodes.iter().find(|n| n.id == node).unwrap().rotor;
        usize::from(rotor == "hp")
    };
    let shifts: Vec<f64> = system
        .unbalances
        .iter()
        .map(|u| {
            let k = rotor_of(u.node);
            angles[k] - rpm[k] / 60.0 * TAU * transient_s
        })
        .collect();
    for (u, shift) in system.unbalances.iter_mut().zip(shifts) {
        u.phase += shift;
    }
    system
}

fn simulate_runup() -> Runup {
    let cancel = std::sync::atomic::AtomicBool::new(false);
    let mut runup = Runup {
        vibration: Vec::new(),
        tach_lp: Vec::new(),
        tach_hp: Vec::new(),
        contact: Vec::new(),
    };
    let mut angles = [0.0_f64; 2];
    for step in 0..STEPS {
        let rpm = [lp_rpm(step), RATIO * lp_rpm(step)];
        let mut request = SimulationRequest::at_speeds(BTreeMap::from([
            ("lp".to_owned(), rpm[0]),
            ("hp".to_owned(), rpm[1]),
        ]));
        request.transient_time = 1.5;
        request.record_time = STEP_S;
        request.sample_rate_hz = RATE_HZ;
        request.include_waveforms = true;
        request.channels = vec![Channel {
            node: 7,
            direction: Direction::Y,
        }];
        let system = step_system(rpm, angles, request.transient_time);
        let progress = Progress {
            report: &mut |_| {},
            cancel: &cancel,
        };
        let result = simulate(&system, &request, progress).unwrap();
        // Each step less its own mean: node 7's sag changes a little with speed, and its steps
        // at the joins would otherwise add a broadband spectrum no run-up has.
        let mut samples = result.channels[0].samples.clone().unwrap();
        let mean = samples.iter().sum::<f64>() / samples.len() as f64;
        samples.iter_mut().for_each(|x| *x -= mean);
        let omega = rpm.map(|r| r / 60.0 * TAU);
        for n in 0..samples.len() {
            let t = n as f64 / RATE_HZ;
            runup.tach_lp.push(pulse(angles[0] + omega[0] * t, 2.0));
            runup.tach_hp.push(pulse(angles[1] + omega[1] * t, 2.0));
        }
        angles = [0, 1].map(|k| angles[k] + omega[k] * samples.len() as f64 / RATE_HZ);
        runup.vibration.extend(samples);
        runup
            .contact
            .push(result.rub.first().map_or(0.0, |r| r.contact_fraction));
    }
    runup
}

pub fn runup() -> &'static Runup {
    static RUNUP: OnceLock<Runup> = OnceLock::new();
    RUNUP.get_or_init(simulate_runup)
}

/// The simulated run-up as a CSV with a time column: `vib_7y`, `tach_lp`, `tach_hp`.
pub fn runup_csv() -> String {
    let runup = runup();
    let mut csv = String::from("time,vib_7y,tach_lp,tach_hp\n");
    for (n, ((x, lp), hp)) in runup
        .vibration
        .iter()
        .zip(&runup.tach_lp)
        .zip(&runup.tach_hp)
        .enumerate()
    {
        csv.push_str(&format!("{:.6},{x:e},{lp:e},{hp:e}\n", n as f64 / RATE_HZ));
    }
    csv
}

/// The steps' mean LP speed from `t0` to `t1`, rpm.
fn true_lp_rpm(t0: f64, t1: f64) -> f64 {
    let weighted: f64 = (0..STEPS)
        .map(|k| {
            let (a, b) = (k as f64 * STEP_S, (k + 1) as f64 * STEP_S);
            (b.min(t1) - a.max(t0)).max(0.0) * lp_rpm(k)
        })
        .sum();
    weighted / (t1 - t0)
}

/// The band of steps that touched the limiter, LP rpm.
fn true_band(contact: &[f64]) -> [f64; 2] {
    let rubbing: Vec<f64> = (0..STEPS)
        .filter(|&k| contact[k] >= MIN_CONTACT)
        .map(lp_rpm)
        .collect();
    [rubbing[0], *rubbing.last().unwrap()]
}

/// Every window's speeds within 0.2% of the steps' means; the rub band within one window's
/// span of N1 (100 rpm) of the truth at either end.
fn check(analysis: &RunupAnalysis, contact: &[f64]) {
    let report = &analysis.report;
    assert_eq!(report.windows.len(), 14);
    let mut worst = 0.0_f64;
    for w in &report.windows {
        let truth = true_lp_rpm(w.t_start_s, w.t_end_s);
        let (e1, e2) = (w.n1_rpm / truth - 1.0, w.n2_rpm / (RATIO * truth) - 1.0);
        worst = worst.max(e1.abs()).max(e2.abs());
        assert!(
            e1.abs() <= 0.002 && e2.abs() <= 0.002,
            "window {:.2}–{:.2} s: N1 {:.2} rpm ({:+.4}%), N2 {:.2} rpm ({:+.4}%) against {truth:.2} rpm",
            w.t_start_s,
            w.t_end_s,
            w.n1_rpm,
            100.0 * e1,
            w.n2_rpm,
            100.0 * e2
        );
    }
    let truth = true_band(contact);
    let found = report
        .rub_speed_range_rpm
        .expect("the run-up rubs in its middle");
    let span = 8.0 * 12.5;
    eprintln!(
        "run-up: worst speed error {:.4}%, rub band {found:?} rpm found, {truth:?} rpm true",
        100.0 * worst
    );
    let readings: Vec<(f64, Reading)> = report
        .windows
        .iter()
        .map(|w| (w.n1_rpm, w.reading))
        .collect();
    assert!(
        (found[0] - truth[0]).abs() <= span && (found[1] - truth[1]).abs() <= span,
        "rub band {found:?} rpm found, {truth:?} rpm true; windows {readings:?}"
    );
}

#[test]
fn the_tach_channels_give_each_window_its_speeds_and_the_rub_its_band() {
    let runup = runup();
    let options = TachOptions {
        pulses_per_rev: 2,
        ..TachOptions::default()
    };
    let lp = read_tach("tach_lp", &runup.tach_lp, RATE_HZ, &options).unwrap();
    let hp = read_tach("tach_hp", &runup.tach_hp, RATE_HZ, &options).unwrap();
    assert!(lp.warnings.is_empty() && hp.warnings.is_empty(), "{lp:?}");
    let profiles = ShaftProfiles {
        lp: lp.profile,
        hp: hp.profile,
        source: SpeedSource::Tach,
    };
    let duration = runup.vibration.len() as f64 / RATE_HZ;
    assert!(is_runup(&profiles, duration, WINDOW_S, 0.02));
    let options = DiagnosisOptions::default();
    let analysis = analyse_runup(&runup.vibration, RATE_HZ, &profiles, WINDOW_S, &options).unwrap();
    assert!(
        analysis
            .diagnoses
            .iter()
            .all(|d| d.speeds.source == SpeedSource::Tach)
    );
    check(&analysis, &runup.contact);
}

#[test]
fn the_spectrum_alone_tracks_the_speeds_and_finds_the_band() {
    let runup = runup();
    let options = DiagnosisOptions::default();
    let profiles = track_speeds(&runup.vibration, RATE_HZ, WINDOW_S, &options).unwrap();
    assert_eq!(profiles.source, SpeedSource::Estimated);
    let analysis = analyse_runup(&runup.vibration, RATE_HZ, &profiles, WINDOW_S, &options).unwrap();
    assert!(
        analysis
            .diagnoses
            .iter()
            .all(|d| d.speeds.source == SpeedSource::Estimated)
    );
    check(&analysis, &runup.contact);
}

#[test]
fn a_missing_pulse_is_an_error_that_says_where() {
    let runup = runup();
    let mut tach = runup.tach_lp.clone();
    // The pulse after 3 s blanked (5 ms either side of its crossing).
    let pulses = pulse_times(&tach, RATE_HZ, 0.1);
    let gone = pulses.iter().position(|&t| t > 3.0).unwrap();
    let (a, b) = (
        (pulses[gone] - 0.005) * RATE_HZ,
        (pulses[gone] + 0.005) * RATE_HZ,
    );
    tach[a as usize..b as usize]
        .iter_mut()
        .for_each(|x| *x = 0.0);
    let error = read_tach("tach_lp", &tach, RATE_HZ, &TachOptions::default()).unwrap_err();
    let TachError::MissingPulses { at_s, ratio, .. } = &error else {
        panic!("{error}");
    };
    assert_eq!(*at_s, pulses[gone - 1], "{error}");
    assert!((1.8..2.2).contains(ratio), "{error}");
    assert!(error.to_string().contains("tach_lp"), "{error}");

    // A tenth of a second: two revolutions, too few.
    let short = &runup.tach_lp[..(0.1 * RATE_HZ) as usize];
    let two = TachOptions {
        pulses_per_rev: 2,
        ..TachOptions::default()
    };
    let error = read_tach("tach_lp", short, RATE_HZ, &two).unwrap_err();
    assert!(matches!(error, TachError::TooFewPulses { .. }), "{error}");
    let flat = vec![1.0; 1000];
    let error = read_tach("tach_lp", &flat, RATE_HZ, &TachOptions::default()).unwrap_err();
    assert!(matches!(error, TachError::Flat { .. }), "{error}");
}

/// Writes the run-up's channels as a TDMS file with npTDMS (group `rig`, 5 kHz).
const TDMS_WRITER: &str = r#"
import sys
import numpy as np
from nptdms import TdmsWriter, ChannelObject
folder = sys.argv[1]
units = {"vib_7y": "m", "tach_lp": "V", "tach_hp": "V"}
with TdmsWriter(folder + "/runup.tdms") as w:
    w.write_segment([ChannelObject("rig", k, np.fromfile(folder + "/" + k + ".f64", dtype="<f8"),
                                   properties={"wf_increment": 1.0 / 5000.0, "unit_string": u})
                     for k, u in units.items()])
"#;

fn run_cli(args: &[&str]) -> serde_json::Value {
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_rotordiag"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).unwrap()
}

/// The band of a printed report within one window (100 rpm) of the truth.
fn check_printed_band(report: &serde_json::Value, contact: &[f64]) {
    let truth = true_band(contact);
    let band = &report["runup"]["rub_speed_range_rpm"];
    let (low, high) = (band[0].as_f64().unwrap(), band[1].as_f64().unwrap());
    assert!(
        (low - truth[0]).abs() <= 100.0 && (high - truth[1]).abs() <= 100.0,
        "{band} against {truth:?}"
    );
    assert_eq!(report["runup"]["windows"].as_array().unwrap().len(), 14);
}

/// The simulated run-up written by npTDMS as `runup.tdms` in a fresh folder named `name`
/// (group `rig`: `vib_7y` in m, `tach_lp` and `tach_hp` in V, 5 kHz); none, saying so, where
/// Python's npTDMS is missing.
pub fn runup_tdms(name: &str) -> Option<std::path::PathBuf> {
    let runup = runup();
    let dir = crate::signal::recordings::folder(name);
    for (name, samples) in [
        ("vib_7y", &runup.vibration),
        ("tach_lp", &runup.tach_lp),
        ("tach_hp", &runup.tach_hp),
    ] {
        let bytes: Vec<u8> = samples.iter().flat_map(|x| x.to_le_bytes()).collect();
        std::fs::write(dir.join(format!("{name}.f64")), bytes).unwrap();
    }
    if !crate::signal::recordings::python(TDMS_WRITER, &[dir.to_str().unwrap()]) {
        return None;
    }
    Some(dir.join("runup.tdms"))
}

#[test]
fn the_command_line_reads_a_tdms_run_up_with_and_without_its_tach() {
    let runup = runup();
    let Some(file) = runup_tdms("runup-tdms") else {
        return;
    };
    let file = file.to_str().unwrap();
    let tach = run_cli(&[
        "diagnose",
        file,
        "--channel",
        "vib_7y",
        "--tach-lp",
        "tach_lp",
        "--tach-hp",
        "tach_hp",
        "--tach-ppr",
        "2",
    ]);
    assert_eq!(tach["speeds"]["source"], "tach");
    check_printed_band(&tach, &runup.contact);
    // Without the tach: the speeds vary by more than the speed window, so a run-up unasked.
    let tracked = run_cli(&["diagnose", file, "--channel", "rig/vib_7y"]);
    assert_eq!(tracked["speeds"]["source"], "estimated");
    check_printed_band(&tracked, &runup.contact);
}

/// LP revolutions of a linear ramp from 1200 to 3000 rpm over 30 s, at `t` s.
fn ramp_revolutions(t: f64) -> f64 {
    // 20 Hz rising 1 Hz/s: 1200 rpm to 3000 rpm.
    let (start_hz, rise) = (20.0, 1.0);
    start_hz * t + 0.5 * rise * t * t
}

#[test]
fn a_continuous_ramp_is_tracked_to_its_closed_form_with_and_without_a_tach() {
    // Lines at N1, N2 = 1.61 N1, N2 − N1 and N1 + N2 with a little deterministic noise: the
    // speeds in each window must be the closed form's mean within 0.2%.
    let rate = 4000.0;
    let mut state = 7_u64;
    let samples: Vec<f64> = (0..(30.0 * rate) as usize)
        .map(|n| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let noise = ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.02;
            let lp = TAU * ramp_revolutions(n as f64 / rate);
            let hp = 1.61 * lp;
            0.4 * lp.sin() + hp.sin() + 0.1 * (hp - lp).sin() + 0.05 * (hp + lp).cos() + noise
        })
        .collect();
    let tach = |ratio: f64| -> Vec<f64> {
        (0..samples.len())
            .map(|n| pulse(TAU * ratio * ramp_revolutions(n as f64 / rate), 1.0))
            .collect()
    };
    let options = DiagnosisOptions::default();
    let tracked = track_speeds(&samples, rate, WINDOW_S, &options).unwrap();
    let tach_profiles = ShaftProfiles {
        lp: read_tach("lp", &tach(1.0), rate, &TachOptions::default())
            .unwrap()
            .profile,
        hp: read_tach("hp", &tach(1.61), rate, &TachOptions::default())
            .unwrap()
            .profile,
        source: SpeedSource::Tach,
    };
    for profiles in [tracked, tach_profiles] {
        let analysis = analyse_runup(&samples, rate, &profiles, WINDOW_S, &options).unwrap();
        assert_eq!(analysis.report.windows.len(), 15);
        for w in &analysis.report.windows {
            let mean_hz = (ramp_revolutions(w.t_end_s) - ramp_revolutions(w.t_start_s))
                / (w.t_end_s - w.t_start_s);
            let (e1, e2) = (
                w.n1_rpm / (60.0 * mean_hz) - 1.0,
                w.n2_rpm / (60.0 * 1.61 * mean_hz) - 1.0,
            );
            assert!(
                e1.abs() <= 0.002 && e2.abs() <= 0.002,
                "{:?}, window at {} s: N1 {:+.4}%, N2 {:+.4}%",
                profiles.source,
                w.t_start_s,
                100.0 * e1,
                100.0 * e2
            );
        }
        // No rub lines: no band.
        assert_eq!(analysis.report.rub_speed_range_rpm, None);
    }
}

/// LP speed of a ramp, a dwell and a coast-down, Hz: 20 to 25 Hz over 10 s, 25 Hz for 6 s,
/// down to 21 Hz by 30 s (sweeps of 2.5% and 1.1% a second).
fn ramp_dwell_coast_hz(t: f64) -> f64 {
    if t < 10.0 {
        20.0 + 0.5 * t
    } else if t < 16.0 {
        25.0
    } else {
        25.0 - 4.0 * (t - 16.0) / 14.0
    }
}

#[test]
fn a_ramp_a_dwell_and_a_coast_down_are_tracked_without_a_tach() {
    let rate = 4000.0;
    let count = (30.0 * rate) as usize;
    // Revolutions by the trapezoid rule at the sample step (exact on each linear piece).
    let mut revolutions = vec![0.0];
    for n in 1..count {
        let (a, b) = ((n - 1) as f64 / rate, n as f64 / rate);
        let last = revolutions[n - 1];
        revolutions.push(last + 0.5 * (ramp_dwell_coast_hz(a) + ramp_dwell_coast_hz(b)) / rate);
    }
    let samples: Vec<f64> = revolutions
        .iter()
        .map(|r| {
            let (lp, hp) = (TAU * r, TAU * 1.61 * r);
            0.4 * lp.sin() + hp.sin() + 0.1 * (hp - lp).sin() + 0.05 * (hp + lp).cos()
        })
        .collect();
    let options = DiagnosisOptions::default();
    let profiles = track_speeds(&samples, rate, WINDOW_S, &options).unwrap();
    let analysis = analyse_runup(&samples, rate, &profiles, WINDOW_S, &options).unwrap();
    let at = |t: f64| revolutions[((t * rate) as usize).min(count - 1)];
    for w in &analysis.report.windows {
        let mean_hz = (at(w.t_end_s) - at(w.t_start_s)) / (w.t_end_s - w.t_start_s);
        let e1 = w.n1_rpm / (60.0 * mean_hz) - 1.0;
        let e2 = w.n2_rpm / (60.0 * 1.61 * mean_hz) - 1.0;
        assert!(
            e1.abs() <= 0.002 && e2.abs() <= 0.002,
            "window at {} s: N1 {:+.4}%, N2 {:+.4}%",
            w.t_start_s,
            100.0 * e1,
            100.0 * e2
        );
    }
}
