//! Reading a large recording and its measured cascade: `cargo bench --bench recordings`.
//!
//! Writes a 60 s, 8-channel, 20 kHz TDMS file of doubles (76.8 MB of samples, in 60 segments of
//! 1 s as a logger writes them: six vibration channels of a run-up from 1400 to 2800 rpm at a
//! speed ratio of 1.58, and a tach for each shaft), then times reading it from disk
//! (`read_recording_file`) and the measured cascade of one vibration channel from the tach
//! channels (the pulses, the order-tracked windows, each labelled and judged). Reports the
//! wall times (median of 3) and the peak resident memory of the reading and the cascade (VmHWM
//! of /proc/self/status, reset through /proc/self/clear_refs before each), against the file's
//! size.

use std::f64::consts::TAU;
use std::io::Write;
use std::path::Path;
use std::time::Instant;

use rotordiag::diagnosis::DiagnosisOptions;
use rotordiag::diagnosis::runup::{DEFAULT_RUNUP_WINDOW_S, ShaftProfiles, analyse_runup};
use rotordiag::signal::readers::{ReadOptions, read_recording_file};
use rotordiag::signal::tach::{SpeedSource, TachOptions, read_tach};

const RATE_HZ: f64 = 20_000.0;
const SECONDS: usize = 60;
const CHANNELS: [&str; 8] = [
    "vib_1x", "vib_1y", "vib_5x", "vib_5y", "vib_7x", "vib_7y", "tach_lp", "tach_hp",
];

/// LP revolutions at `t`: 1400 to 2800 rpm over the minute.
fn lp_revolutions(t: f64) -> f64 {
    let (start_hz, rise_hz_per_s) = (1400.0 / 60.0, 1400.0 / 60.0 / SECONDS as f64);
    start_hz * t + 0.5 * rise_hz_per_s * t * t
}

fn sample(channel: usize, t: f64) -> f64 {
    let (lp, hp) = (TAU * lp_revolutions(t), TAU * 1.58 * lp_revolutions(t));
    match channel {
        6 | 7 => {
            let angle = if channel == 6 { lp } else { hp };
            let from_mark = angle.rem_euclid(TAU).min(TAU - angle.rem_euclid(TAU));
            5.0 * (-(from_mark / 0.05).powi(2)).exp()
        }
        k => {
            let phase = k as f64;
            1e-5 * (lp + phase).sin()
                + 3e-6 * (hp + phase).sin()
                + 2e-7 * (2.0 * lp - hp).sin()
                + 1e-7 * (lp + hp).sin()
        }
    }
}

fn string(out: &mut Vec<u8>, text: &str) {
    out.extend((text.len() as u32).to_le_bytes());
    out.extend(text.as_bytes());
}

/// One segment's metadata: the group and the channels (doubles, `values` each), with the
/// waveform properties on the first segment.
fn metadata(values: u64, first: bool) -> Vec<u8> {
    let mut out = Vec::new();
    out.extend((CHANNELS.len() as u32 + 1).to_le_bytes());
    string(&mut out, "/'rig'");
    out.extend(0xFFFF_FFFFu32.to_le_bytes());
    out.extend(0u32.to_le_bytes());
    for name in CHANNELS {
        string(&mut out, &format!("/'rig'/'{name}'"));
        out.extend(20u32.to_le_bytes());
        out.extend(10u32.to_le_bytes());
        out.extend(1u32.to_le_bytes());
        out.extend(values.to_le_bytes());
        if first {
            out.extend(2u32.to_le_bytes());
            string(&mut out, "wf_increment");
            out.extend(10u32.to_le_bytes());
            out.extend((1.0 / RATE_HZ).to_le_bytes());
            string(&mut out, "unit_string");
            out.extend(0x20u32.to_le_bytes());
            string(&mut out, if name.starts_with("tach") { "V" } else { "m" });
        } else {
            out.extend(0u32.to_le_bytes());
        }
    }
    out
}

/// Writes the file a segment at a time; returns its size in bytes.
fn write_file(path: &Path) -> u64 {
    let mut file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let per_segment = RATE_HZ as usize;
    for second in 0..SECONDS {
        let meta = metadata(per_segment as u64, second == 0);
        let raw = (CHANNELS.len() * per_segment * 8) as u64;
        file.write_all(b"TDSm").unwrap();
        file.write_all(&(0b1110u32).to_le_bytes()).unwrap();
        file.write_all(&4713u32.to_le_bytes()).unwrap();
        file.write_all(&(meta.len() as u64 + raw).to_le_bytes())
            .unwrap();
        file.write_all(&(meta.len() as u64).to_le_bytes()).unwrap();
        file.write_all(&meta).unwrap();
        for channel in 0..CHANNELS.len() {
            for n in 0..per_segment {
                let t = (second * per_segment + n) as f64 / RATE_HZ;
                file.write_all(&sample(channel, t).to_le_bytes()).unwrap();
            }
        }
    }
    file.flush().unwrap();
    std::fs::metadata(path).unwrap().len()
}

/// The peak resident set, bytes, since the last reset.
fn peak_memory() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
        .map_or(0, |kb| kb * 1024)
}

/// Resets the peak resident set to the current one (Linux: `5` to clear_refs).
fn reset_peak() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

fn main() {
    let path = std::env::temp_dir().join(format!("rotordiag-bench-{}.tdms", std::process::id()));
    let size = write_file(&path);
    let (mut reads, mut cascades, mut read_peak, mut cascade_peak) = (vec![], vec![], 0, 0);
    let mut band = None;
    for _ in 0..3 {
        let reset = reset_peak();
        let started = Instant::now();
        let recording = read_recording_file(&path, &ReadOptions::default()).unwrap();
        reads.push(started.elapsed().as_secs_f64());
        read_peak = if reset { peak_memory() } else { 0 };

        let started = Instant::now();
        let channel = |name: &str| &recording.channel(Some(name)).unwrap().samples;
        let tach = TachOptions::default();
        let profiles = ShaftProfiles {
            lp: read_tach("tach_lp", channel("tach_lp"), RATE_HZ, &tach)
                .unwrap()
                .profile,
            hp: read_tach("tach_hp", channel("tach_hp"), RATE_HZ, &tach)
                .unwrap()
                .profile,
            source: SpeedSource::Tach,
        };
        let options = DiagnosisOptions::default();
        let analysis = analyse_runup(
            channel("vib_7y"),
            RATE_HZ,
            &profiles,
            DEFAULT_RUNUP_WINDOW_S,
            &options,
        )
        .unwrap();
        cascades.push(started.elapsed().as_secs_f64());
        cascade_peak = peak_memory();
        band = Some((
            analysis.report.windows.len(),
            analysis.report.rub_speed_range_rpm,
        ));
        drop(recording);
    }
    std::fs::remove_file(&path).ok();
    let mb = |b: u64| b as f64 / 1e6;
    println!(
        "TDMS file: {SECONDS} s, {} channels, {RATE_HZ} Hz, {:.1} MB",
        CHANNELS.len(),
        mb(size)
    );
    println!(
        "read from disk: {:.3} s (median of 3), peak memory {:.1} MB ({:.2} × the file)",
        median(reads.clone()),
        mb(read_peak),
        read_peak as f64 / size as f64
    );
    println!(
        "measured cascade of vib_7y from the tach: {:.3} s more (median of 3), {} windows, band {:?}; peak memory through it {:.1} MB ({:.2} × the file)",
        median(cascades.clone()),
        band.map_or(0, |b| b.0),
        band.and_then(|b| b.1),
        mb(cascade_peak),
        cascade_peak as f64 / size as f64
    );
    println!("file to cascade: {:.3} s", median(reads) + median(cascades));
}
