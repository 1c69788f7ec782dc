//! TDMS, MAT and UFF recordings written by independent writers (npTDMS, scipy.io.savemat,
//! pyuff) in the test run, read back to the same samples, rates, names and units; malformed
//! ones refused with the byte offset or the channel named.
//!
//! The Python writers also write the samples they were given as JSON (shortest round-trip
//! decimals), which is what the readers are compared with. The tests skip, saying so, where
//! Python or its modules are missing, unless `ROTORDIAG_REQUIRE_PYTHON` is set.

use std::path::{Path, PathBuf};
use std::process::Command;

use rotordiag::signal::readers::{
    Format, ReadError, ReadOptions, Recording, read_recording, read_recording_file, read_signal,
};
use serde_json::Value;

/// Writes the three channels of a small rig recording in every format into `folder`.
const WRITER: &str = r#"
import json, sys
import numpy as np
out = sys.argv[1]
fs = 2000.0
n = 1000
t = np.arange(n) / fs
channels = {
    "acc_7y": (np.sin(2 * np.pi * 33.3 * t) * 1e-5, "m"),
    "acc_5x": (0.3 * np.cos(2 * np.pi * 52.6 * t + 0.4), "m/s^2"),
    "tach_lp": ((np.sin(2 * np.pi * 25.0 * t) > 0.95).astype(float) * 5.0, "V"),
}
json.dump({"sample_rate_hz": fs, "channels": {k: {"samples": [float(v) for v in x], "unit": u}
          for k, (x, u) in channels.items()}}, open(out + "/expected.json", "w"))

from nptdms import TdmsWriter, ChannelObject, GroupObject
start = np.datetime64("2026-12-21T10:00:00.250")
def props(u):
    return {"wf_increment": 1.0 / fs, "wf_start_time": start, "unit_string": u}
with TdmsWriter(out + "/rig.tdms") as w:
    w.write_segment([GroupObject("rig", properties={"operator": "test"})]
                    + [ChannelObject("rig", k, x[:400], properties=props(u)) for k, (x, u) in channels.items()])
    w.write_segment([ChannelObject("rig", k, x[400:]) for k, (x, u) in channels.items()])
    counts = (np.arange(n) % 200 - 100).astype(np.int16)
    w.write_segment([ChannelObject("daq", "counts", counts, properties={"wf_increment": 1.0 / fs}),
                     ChannelObject("daq", "acc_7y", channels["acc_7y"][0].astype(np.float32))])

import scipy.io
scipy.io.savemat(out + "/rig.mat", dict({"fs": fs}, **{k: x for k, (x, u) in channels.items()}))
scipy.io.savemat(out + "/rig_struct.mat",
                 {"rig": dict({"fs": fs, "unit": "m"}, **{k: x for k, (x, u) in channels.items()})},
                 do_compression=True)

import pyuff
for binary in (0, 1):
    path = out + "/rig%s.uff" % ("_b" if binary else "")
    sets = [pyuff.prepare_58(binary=binary, id1=k, id2="rotordiag test", id3="21-Dec-26 10:00:00",
                             id4="", id5="", func_type=1, rsp_node=7, rsp_dir=2, ref_node=0, ref_dir=0,
                             data=x, x=t, abscissa_spacing=1, abscissa_inc=1.0 / fs, abscissa_min=0.0,
                             abscissa_axis_units_lab="s", ordinate_axis_units_lab=u,
                             orddenom_spec_data_type=0, z_axis_spec_data_type=0)
            for k, (x, u) in channels.items()]
    # Each set added to an empty file: pyuff's binary writer in "overwrite" mode truncates
    # the file after the set's ASCII header.
    open(path, "w").close()
    uff = pyuff.UFF(path)
    for s in sets:
        uff.write_sets(s, mode="add")
"#;

/// Runs `script` with `args` under Python, or says why not and returns false (a failure when
/// `ROTORDIAG_REQUIRE_PYTHON` is set).
pub fn python(script: &str, args: &[&str]) -> bool {
    let probe = Command::new("python3")
        .args(["-c", "import numpy, nptdms, scipy, pyuff"])
        .output();
    if !matches!(&probe, Ok(o) if o.status.success()) {
        assert!(
            std::env::var_os("ROTORDIAG_REQUIRE_PYTHON").is_none(),
            "ROTORDIAG_REQUIRE_PYTHON is set and python3 with numpy, npTDMS, scipy and pyuff is missing"
        );
        eprintln!(
            "skipped: python3 with numpy, npTDMS, scipy and pyuff is missing (python3 -m pip install nptdms scipy pyuff; .ci/run does)"
        );
        return false;
    }
    let run = Command::new("python3")
        .arg("-c")
        .arg(script)
        .args(args)
        .output()
        .expect("python3 runs");
    assert!(
        run.status.success(),
        "the Python writer failed: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    true
}

/// A folder of this test's own.
pub fn folder(name: &str) -> PathBuf {
    let path = std::env::temp_dir().join(format!("rotordiag-rec-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&path);
    std::fs::create_dir_all(&path).unwrap();
    path
}

/// The files of the writer, or `None` when skipped.
fn written(name: &str) -> Option<(PathBuf, Value)> {
    let dir = folder(name);
    if !python(WRITER, &[dir.to_str().unwrap()]) {
        return None;
    }
    let expected = std::fs::read_to_string(dir.join("expected.json")).unwrap();
    Some((dir, serde_json::from_str(&expected).unwrap()))
}

fn recording(path: &Path) -> Result<Recording, ReadError> {
    let bytes = std::fs::read(path).unwrap();
    let name = path.file_name().unwrap().to_str().unwrap();
    let format = Format::from_name(name).unwrap();
    assert_eq!(
        Format::sniff(&bytes),
        format,
        "{name} sniffs as its extension says"
    );
    read_recording(&bytes, format, &ReadOptions::default())
}

fn expected_samples(expected: &Value, channel: &str) -> Vec<f64> {
    expected["channels"][channel]["samples"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}

/// Each of the three channels: its samples within `relative` of the written ones (0: equal),
/// its rate within 1e-9 of 2000 Hz, its unit when `units`.
fn check(recording: &Recording, expected: &Value, group: Option<&str>, relative: f64, units: bool) {
    for name in ["acc_7y", "acc_5x", "tach_lp"] {
        let asked = group.map_or(name.to_owned(), |g| format!("{g}/{name}"));
        let channel = recording.channel(Some(&asked)).unwrap();
        assert_eq!(channel.name, name);
        let want = expected_samples(expected, name);
        assert_eq!(channel.samples.len(), want.len(), "{asked}");
        for (k, (got, want)) in channel.samples.iter().zip(&want).enumerate() {
            assert!(
                (got - want).abs() <= relative * want.abs(),
                "{asked} sample {k}: {got} read, {want} written"
            );
        }
        let rate = channel.sample_rate_hz.expect("the file carries the rate");
        assert!((rate - 2000.0).abs() <= 2000.0 * 1e-9, "{asked}: {rate} Hz");
        if units {
            let unit = expected["channels"][name]["unit"].as_str().unwrap();
            assert_eq!(channel.unit.as_deref(), Some(unit), "{asked}");
        }
    }
}

#[test]
fn tdms_from_nptdms_reads_back_every_channel_exactly() {
    let Some((dir, expected)) = written("tdms") else {
        return;
    };
    let recording = recording(&dir.join("rig.tdms")).unwrap();
    // Read from disk a segment at a time: the same recording.
    let from_file = read_recording_file(&dir.join("rig.tdms"), &ReadOptions::default()).unwrap();
    assert_eq!(from_file, recording);
    // Two segments of the group rig joined, each channel's samples equal to the bit.
    check(&recording, &expected, Some("rig"), 0.0, true);
    let first = recording.channel(Some("rig/acc_7y")).unwrap();
    assert_eq!(first.group.as_deref(), Some("rig"));
    assert_eq!(first.start_time.as_deref(), Some("2026-12-21T10:00:00.25Z"));
    // The third segment: int16 counts and a single-precision copy in the group daq.
    let counts = recording.channel(Some("daq/counts")).unwrap();
    let want: Vec<f64> = (0..1000).map(|k| f64::from(k % 200 - 100)).collect();
    assert_eq!(counts.samples, want);
    let single = recording.channel(Some("daq/acc_7y")).unwrap();
    let double = expected_samples(&expected, "acc_7y");
    for (got, want) in single.samples.iter().zip(&double) {
        assert_eq!(*got, f64::from(*want as f32));
    }
    // Two channels named acc_7y: the bare name is ambiguous.
    let ambiguous = recording.channel(Some("acc_7y")).unwrap_err();
    assert!(
        matches!(ambiguous, ReadError::AmbiguousChannel { .. }),
        "{ambiguous}"
    );
    assert_eq!(ambiguous.field(), "channel");

    // One channel through the signal reader, as the CLI and the API read it.
    let bytes = std::fs::read(dir.join("rig.tdms")).unwrap();
    let options = ReadOptions {
        channel: Some("rig/acc_5x".into()),
        ..ReadOptions::default()
    };
    let signal = read_signal(&bytes, Format::Tdms, &options).unwrap();
    assert_eq!(signal.channel, "rig/acc_5x");
    assert_eq!(signal.samples, expected_samples(&expected, "acc_5x"));
}

#[test]
fn mat_from_scipy_reads_variables_and_struct_fields_exactly() {
    let Some((dir, expected)) = written("mat") else {
        return;
    };
    // Variables beside a rate `fs`, uncompressed.
    let plain = recording(&dir.join("rig.mat")).unwrap();
    check(&plain, &expected, None, 0.0, false);
    // A struct's fields, compressed, with the struct's own fs and unit.
    let fields = recording(&dir.join("rig_struct.mat")).unwrap();
    check(&fields, &expected, Some("rig"), 0.0, false);
    assert_eq!(fields.channels[0].unit.as_deref(), Some("m"));
    assert_eq!(fields.channels.len(), 3, "{:?}", fields.names());
}

#[test]
fn uff_58_from_pyuff_reads_ascii_to_its_digits_and_binary_exactly() {
    let Some((dir, expected)) = written("uff") else {
        return;
    };
    // ASCII doubles are written with 12 significant digits (%20.11e): within 5e-12 relative.
    let ascii = recording(&dir.join("rig.uff")).unwrap();
    check(&ascii, &expected, None, 5e-12, true);
    let binary = recording(&dir.join("rig_b.uff")).unwrap();
    check(&binary, &expected, None, 0.0, true);
    assert_eq!(binary.names(), ["acc_7y", "acc_5x", "tach_lp"]);
}

fn refused(bytes: &[u8], format: Format) -> ReadError {
    read_recording(bytes, format, &ReadOptions::default()).expect_err("a malformed file is refused")
}

/// The offset of `needle` in `haystack`.
fn find(haystack: &[u8], needle: &[u8]) -> usize {
    haystack
        .windows(needle.len())
        .position(|w| w == needle)
        .unwrap()
}

#[test]
fn malformed_tdms_is_refused_with_the_byte_offset_or_the_channel() {
    let Some((dir, _)) = written("bad-tdms") else {
        return;
    };
    let good = std::fs::read(dir.join("rig.tdms")).unwrap();

    // Truncated in the second segment: its lead-in says more bytes than the file has.
    let second = 4 + find(&good[4..], b"TDSm");
    let cut = &good[..second + 100];
    let error = refused(cut, Format::Tdms);
    assert!(
        matches!(error, ReadError::Malformed { offset, .. } if offset == second + 12),
        "{error}"
    );
    assert!(error.to_string().contains("truncated"), "{error}");

    // A bad lead-in tag in the second segment, named at its offset.
    let mut tag = good.clone();
    tag[second..second + 4].copy_from_slice(b"TDSx");
    let error = refused(&tag, Format::Tdms);
    assert!(
        matches!(error, ReadError::Malformed { offset, .. } if offset == second),
        "{error}"
    );

    // An unknown data type code: the channel's path and the code's offset named.
    let path = b"/'rig'/'acc_5x'";
    let code = find(&good, path) + path.len() + 4;
    let mut wrong = good.clone();
    wrong[code..code + 4].copy_from_slice(&0x99u32.to_le_bytes());
    let error = refused(&wrong, Format::Tdms);
    assert!(
        matches!(error, ReadError::Malformed { offset, .. } if offset == code),
        "{error}"
    );
    assert!(error.to_string().contains("/'rig'/'acc_5x'"), "{error}");
    assert!(error.to_string().contains("0x99"), "{error}");
    assert_eq!(error.field(), "file");
}

#[test]
fn malformed_mat_and_uff_are_refused_with_the_byte_offset_or_the_channel() {
    let Some((dir, _)) = written("bad-mat-uff") else {
        return;
    };
    let mat = std::fs::read(dir.join("rig.mat")).unwrap();
    let error = refused(&mat[..mat.len() - 300], Format::Mat);
    assert!(
        matches!(error, ReadError::Malformed { format: "MAT", .. }),
        "{error}"
    );
    assert!(error.to_string().contains("truncated"), "{error}");
    let mut header = mat.clone();
    header[126..128].copy_from_slice(b"XX");
    let error = refused(&header, Format::Mat);
    assert!(
        matches!(error, ReadError::Malformed { offset: 126, .. }),
        "{error}"
    );

    let uff = std::fs::read(dir.join("rig.uff")).unwrap();
    // A value that is not a number, in the second dataset.
    let text = String::from_utf8(uff.clone()).unwrap();
    let second = text.match_indices("acc_5x").next().unwrap().0;
    // The first data line: eleven header lines after the ID line's start.
    let data = second + text[second..].match_indices('\n').nth(10).unwrap().0 + 5;
    let mut bad = uff.clone();
    bad[data..data + 3].copy_from_slice(b"x.y");
    let error = refused(&bad, Format::Uff);
    assert!(error.to_string().contains("acc_5x"), "{error}");
    assert!(
        matches!(error, ReadError::Malformed { format: "UFF", .. }),
        "{error}"
    );
    // Truncated in the last dataset's data.
    let error = refused(&uff[..uff.len() - 500], Format::Uff);
    assert!(error.to_string().contains("tach_lp"), "{error}");
    assert!(error.to_string().contains("truncated"), "{error}");
}

#[test]
fn a_csv_with_a_header_is_a_recording_of_its_named_columns() {
    let text = "time,acc_7y,tach_lp\n0.000,0.5,0\n0.001,-0.25,5\n0.002,0.125,0\n";
    let recording = read_recording(text.as_bytes(), Format::Csv, &ReadOptions::default()).unwrap();
    assert_eq!(recording.names(), ["acc_7y", "tach_lp"]);
    let tach = recording.channel(Some("tach_lp")).unwrap();
    assert_eq!(tach.samples, [0.0, 5.0, 0.0]);
    let rate = tach.sample_rate_hz.unwrap();
    assert!((rate - 1000.0).abs() < 1e-9, "{rate}");
    assert_eq!(
        recording.channel(Some("0")).unwrap().samples,
        [0.5, -0.25, 0.125]
    );
}

#[test]
fn no_prefix_or_corrupted_byte_of_a_written_file_panics_a_reader() {
    let Some((dir, _)) = written("fuzz") else {
        return;
    };
    for (name, format) in [
        ("rig.tdms", Format::Tdms),
        ("rig.mat", Format::Mat),
        ("rig_struct.mat", Format::Mat),
        ("rig.uff", Format::Uff),
        ("rig_b.uff", Format::Uff),
    ] {
        let good = std::fs::read(dir.join(name)).unwrap();
        let step = (good.len() / 400).max(1);
        for cut in (0..good.len()).step_by(step) {
            // A prefix: refused or read, never a panic.
            let _ = read_recording(&good[..cut], format, &ReadOptions::default());
            let mut bad = good.clone();
            bad[cut] ^= 0xA5;
            let _ = read_recording(&bad, format, &ReadOptions::default());
        }
    }
}
