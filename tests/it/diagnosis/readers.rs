//! The signal readers: every format, every bad input, and arbitrary bytes.

use std::io::Cursor;

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use rotordiag::signal::readers::{Format, ReadError, ReadOptions, read_signal};

fn options() -> ReadOptions {
    ReadOptions::default()
}

fn with_rate(rate: f64) -> ReadOptions {
    ReadOptions {
        sample_rate_hz: Some(rate),
        ..ReadOptions::default()
    }
}

fn ramp(count: usize) -> Vec<f64> {
    (0..count).map(|n| (n as f64 * 0.37).sin() * 1e-5).collect()
}

fn csv_read(
    text: &str,
    options: &ReadOptions,
) -> Result<rotordiag::signal::readers::Signal, ReadError> {
    read_signal(text.as_bytes(), Format::Csv, options)
}

#[test]
fn csv_one_column_without_header_needs_a_sample_rate() {
    let text: String = ramp(64).iter().map(|x| format!("{x:e}\n")).collect();
    let signal = csv_read(&text, &with_rate(1000.0)).unwrap();
    assert_eq!(signal.samples.len(), 64);
    assert_eq!(signal.sample_rate_hz, 1000.0);
    assert!((signal.samples[5] - ramp(64)[5]).abs() < 1e-18);
    assert_eq!(
        csv_read(&text, &options()),
        Err(ReadError::MissingSampleRate)
    );
}

#[test]
fn csv_time_column_gives_the_rate_and_channels_are_chosen_by_name_or_index() {
    let mut text = String::from("time,\"probe x\",probe_y\n");
    for n in 0..100 {
        text += &format!("{:.6},{},{}\n", n as f64 / 2000.0, n, -(n as f64));
    }
    // Two value columns: which one is not guessed.
    let unchosen = csv_read(&text, &options()).unwrap_err();
    assert_eq!(
        unchosen,
        ReadError::ChannelNeeded {
            available: vec!["probe x".into(), "probe_y".into()]
        }
    );
    assert_eq!(unchosen.field(), "channel");
    let first = csv_read(
        &text,
        &ReadOptions {
            channel: Some("probe x".into()),
            ..options()
        },
    )
    .unwrap();
    assert!((first.sample_rate_hz - 2000.0).abs() < 1e-6);
    assert_eq!(first.channel, "probe x");
    assert_eq!(first.samples[3], 3.0);
    let by_name = csv_read(
        &text,
        &ReadOptions {
            channel: Some("probe_y".into()),
            ..options()
        },
    )
    .unwrap();
    assert_eq!(by_name.samples[3], -3.0);
    let by_index = csv_read(
        &text,
        &ReadOptions {
            channel: Some("1".into()),
            ..options()
        },
    )
    .unwrap();
    assert_eq!(by_index.samples, by_name.samples);
    // A given rate that agrees is fine; one that does not is an error.
    let at = |rate: f64| ReadOptions {
        channel: Some("probe_y".into()),
        ..with_rate(rate)
    };
    assert!(csv_read(&text, &at(2000.0)).is_ok());
    assert_eq!(
        csv_read(&text, &at(1000.0)).unwrap_err(),
        ReadError::SampleRateConflict {
            given: 1000.0,
            file: first.sample_rate_hz
        }
    );
}

#[test]
fn csv_separators_and_decimal_commas() {
    let rows = |sep: &str, decimal_comma: bool| -> String {
        (0..50)
            .map(|n| {
                let (t, v) = (
                    format!("{:.4}", n as f64 * 0.001),
                    format!("{:.3}", n as f64 * 0.5),
                );
                let (t, v) = if decimal_comma {
                    (t.replace('.', ","), v.replace('.', ","))
                } else {
                    (t, v)
                };
                format!("{t}{sep}{v}\n")
            })
            .collect()
    };
    for (sep, decimal_comma) in [
        (",", false),
        (";", false),
        (";", true),
        ("\t", false),
        ("\t", true),
        ("   ", false),
    ] {
        let text = format!("# exported by a rig\n\n{}", rows(sep, decimal_comma));
        let signal = csv_read(&text, &options()).unwrap_or_else(|e| panic!("{sep:?}: {e}"));
        assert!((signal.sample_rate_hz - 1000.0).abs() < 1e-6, "{sep:?}");
        assert_eq!(signal.samples.len(), 50);
        assert_eq!(signal.samples[7], 3.5, "{sep:?} {decimal_comma}");
    }
}

#[test]
fn csv_two_columns_without_header_first_rising_is_time() {
    let text: String = (0..40)
        .map(|n| format!("{},{}\n", n as f64 * 0.01, (n % 3) as f64))
        .collect();
    let signal = csv_read(&text, &options()).unwrap();
    assert!((signal.sample_rate_hz - 100.0).abs() < 1e-9);
    assert_eq!(signal.samples[4], 1.0);
}

/// A time column at 2 kHz and one value column, headed `header` (none when `None`), with the
/// first `extra` rows' time steps as they are and row `uneven` (a data row, from 0) late.
fn timed_csv(header: Option<&str>, uneven: Option<usize>) -> String {
    let mut text = header.map_or_else(String::new, |h| format!("{h},probe\n"));
    for n in 0..200 {
        let late = if Some(n) == uneven { 0.3 } else { 0.0 };
        let t = (n as f64 + late) / 2000.0;
        text += &format!("{t:.7},{}\n", (n as f64 * 0.9).sin());
    }
    text
}

#[test]
fn a_csv_time_column_is_found_by_its_values_whatever_its_header() {
    for header in [
        Some("Zeit"),
        Some("seconds"),
        Some("x"),
        Some("time [s]"),
        None,
    ] {
        let text = timed_csv(header, None);
        let signal = csv_read(&text, &options()).unwrap_or_else(|e| panic!("{header:?}: {e}"));
        assert!(
            (signal.sample_rate_hz - 2000.0).abs() < 1e-6,
            "{header:?}: {}",
            signal.sample_rate_hz
        );
        // The time column is not the signal: the value column is, and it is the only one.
        assert_eq!(signal.samples.len(), 200, "{header:?}");
        assert!(
            (signal.samples[3] - 2.7f64.sin()).abs() < 1e-12,
            "{header:?}"
        );
        assert_eq!(
            signal.channel,
            if header.is_some() { "probe" } else { "0" },
            "{header:?}"
        );
        // A rate given beside it is checked against it.
        assert!(matches!(
            csv_read(&text, &with_rate(1000.0)),
            Err(ReadError::SampleRateConflict { .. })
        ));
    }
}

#[test]
fn a_rising_but_uneven_time_column_is_refused_naming_the_column_and_the_row() {
    for (header, column) in [(Some("Zeit"), "Zeit"), (Some("x"), "x"), (None, "1")] {
        // Data row 57 (0-based) is 0.3 of a step late: line 58 without a header, 59 with.
        let error = csv_read(&timed_csv(header, Some(57)), &with_rate(2000.0)).unwrap_err();
        let row = if header.is_some() { 59 } else { 58 };
        match &error {
            ReadError::NonUniformTime {
                column: named,
                row: at,
                ..
            } => {
                assert_eq!(named, column, "{error}");
                assert_eq!(*at, row, "{error}");
            }
            other => panic!("{header:?}: {other:?}"),
        }
        let message = error.to_string();
        assert!(
            message.contains(&format!("row {row}")) && message.contains(&format!("{column:?}")),
            "{message}"
        );
    }
}

#[test]
fn a_column_headed_as_time_that_falls_is_refused_and_other_columns_are_values() {
    // Headed time, but it falls at data row 10 (line 12): refused, not read as a signal.
    let mut text = String::from("time,probe\n");
    for n in 0..100 {
        let t = if n == 10 { 0.0 } else { n as f64 / 1000.0 };
        text += &format!("{t},{}\n", (n as f64).sin());
    }
    let error = csv_read(&text, &options()).unwrap_err();
    assert!(
        matches!(&error, ReadError::TimeNotRising { column, row: 12, .. } if column == "time"),
        "{error:?}"
    );
    // `tacho` starts with t but is a signal like the others: two value columns, none chosen.
    let mut text = String::from("tacho,probe\n");
    for n in 0..100 {
        text += &format!("{},{}\n", (n % 7) as f64, (n as f64).sin());
    }
    assert_eq!(
        csv_read(&text, &with_rate(1000.0)),
        Err(ReadError::ChannelNeeded {
            available: vec!["tacho".into(), "probe".into()]
        })
    );
    // A sample counter (0, 1, 2, …) is no time column and no signal: the rate must be given.
    let mut text = String::from("sample,probe\n");
    for n in 0..100 {
        text += &format!("{n},{}\n", (n as f64).sin());
    }
    assert_eq!(
        csv_read(&text, &options()),
        Err(ReadError::MissingSampleRate)
    );
    let signal = csv_read(&text, &with_rate(1000.0)).unwrap();
    assert_eq!(
        (signal.channel.as_str(), signal.samples.len()),
        ("probe", 100)
    );
}

fn wav_bytes(
    spec: hound::WavSpec,
    frames: usize,
    write: impl Fn(&mut hound::WavWriter<&mut Cursor<Vec<u8>>>, usize, u16),
) -> Vec<u8> {
    let mut cursor = Cursor::new(Vec::new());
    {
        let mut writer = hound::WavWriter::new(&mut cursor, spec).unwrap();
        for n in 0..frames {
            for c in 0..spec.channels {
                write(&mut writer, n, c);
            }
        }
        writer.finalize().unwrap();
    }
    cursor.into_inner()
}

#[test]
fn wav_pcm_and_float_channels_with_the_header_rate() {
    for bits in [16u16, 24, 32] {
        let spec = hound::WavSpec {
            channels: 2,
            sample_rate: 8000,
            bits_per_sample: bits,
            sample_format: hound::SampleFormat::Int,
        };
        let full = (1i64 << (bits - 1)) - 1;
        let bytes = wav_bytes(spec, 100, |w, n, c| {
            let value = if c == 0 {
                (n as i64 * full) / 200
            } else {
                -(full / 2)
            };
            w.write_sample(value as i32).unwrap()
        });
        let right = read_signal(
            &bytes,
            Format::Wav,
            &ReadOptions {
                channel: Some("1".into()),
                ..options()
            },
        )
        .unwrap();
        assert_eq!(right.sample_rate_hz, 8000.0);
        assert!(
            (right.samples[10] + 0.5).abs() < 1e-4,
            "{bits} bit: {}",
            right.samples[10]
        );
        assert_eq!(
            read_signal(&bytes, Format::Wav, &options()),
            Err(ReadError::ChannelNeeded {
                available: vec!["0".into(), "1".into()]
            })
        );
        let left = read_signal(
            &bytes,
            Format::Wav,
            &ReadOptions {
                channel: Some("0".into()),
                ..options()
            },
        )
        .unwrap();
        assert!(
            (left.samples[50] - 0.25).abs() < 1e-4,
            "{bits} bit: {}",
            left.samples[50]
        );
    }
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: 44100,
        bits_per_sample: 32,
        sample_format: hound::SampleFormat::Float,
    };
    let bytes = wav_bytes(spec, 64, |w, n, _| {
        w.write_sample(n as f32 * 0.125).unwrap()
    });
    let signal = read_signal(&bytes, Format::Wav, &options()).unwrap();
    assert_eq!(signal.sample_rate_hz, 44100.0);
    assert_eq!(signal.samples[8], 1.0);
    assert_eq!(Format::sniff(&bytes), Format::Wav);
    // A float WAV with a NaN is refused, naming the sample.
    let bad = wav_bytes(spec, 64, |w, n, _| {
        w.write_sample(if n == 9 { f32::NAN } else { 0.0 }).unwrap()
    });
    assert!(matches!(
        read_signal(&bad, Format::Wav, &options()),
        Err(ReadError::NotFiniteSample { index: 9, .. })
    ));
    assert!(matches!(
        read_signal(
            &bytes,
            Format::Wav,
            &ReadOptions {
                channel: Some("3".into()),
                ..options()
            }
        ),
        Err(ReadError::ChannelOutOfRange {
            index: 3,
            channels: 1
        })
    ));
}

#[test]
fn json_arrays_and_objects() {
    let samples = ramp(32);
    let array = serde_json::to_vec(&samples).unwrap();
    let signal = read_signal(&array, Format::Json, &with_rate(500.0)).unwrap();
    assert_eq!(signal.samples, samples);
    let object =
        serde_json::to_vec(&serde_json::json!({"samples": samples, "sample_rate_hz": 250.0}))
            .unwrap();
    assert_eq!(
        read_signal(&object, Format::Json, &options())
            .unwrap()
            .sample_rate_hz,
        250.0
    );
    assert_eq!(Format::sniff(b"  [1, 2]"), Format::Json);
    assert_eq!(Format::from_name("rig/run 3.JSON"), Some(Format::Json));
    assert_eq!(Format::from_name("probe.wav"), Some(Format::Wav));
}

#[test]
fn bad_inputs_are_refused_with_clear_errors() {
    let column: String = (0..64).map(|n| format!("{n}\n")).collect();
    let cases: Vec<(&str, Vec<u8>, Format, ReadOptions, &str)> = vec![
        (
            "empty",
            Vec::new(),
            Format::Csv,
            with_rate(1.0),
            "no samples",
        ),
        (
            "only a header",
            b"time,x\n".to_vec(),
            Format::Csv,
            with_rate(1.0),
            "no samples",
        ),
        (
            "non-numeric cell",
            b"t,x\n0,1\n0.1,2\n0.2,abc\n".to_vec(),
            Format::Csv,
            options(),
            "row 4, column 2: \"abc\"",
        ),
        (
            "ragged row",
            b"1,2\n3,4\n5\n".to_vec(),
            Format::Csv,
            options(),
            "row 3: 1 cells",
        ),
        (
            "NaN cell",
            format!("x\n{}NaN\n", column).into_bytes(),
            Format::Csv,
            with_rate(100.0),
            "row 66, column 1: NaN",
        ),
        (
            "infinite cell",
            b"t;x\n0;1\n1;inf\n".to_vec(),
            Format::Csv,
            options(),
            "column 2: inf",
        ),
        (
            "non-uniform time",
            b"t,x\n0,1\n0.1,2\n0.2,3\n0.35,4\n0.4,5\n".to_vec(),
            Format::Csv,
            options(),
            "row 5: the time column steps by",
        ),
        (
            "missing sample rate",
            column.clone().into_bytes(),
            Format::Csv,
            options(),
            "sample_rate_hz: the file carries no sample rate",
        ),
        (
            "zero sample rate",
            column.clone().into_bytes(),
            Format::Csv,
            with_rate(0.0),
            "sample_rate_hz: must be a positive",
        ),
        (
            "negative sample rate",
            column.clone().into_bytes(),
            Format::Csv,
            with_rate(-5.0),
            "sample_rate_hz: must be a positive",
        ),
        (
            "too few samples",
            column.clone().into_bytes(),
            Format::Csv,
            ReadOptions {
                resolution_hz: Some(1.0),
                ..with_rate(1000.0)
            },
            "1000 are needed for the 1 Hz asked",
        ),
        (
            "over the cap",
            column.clone().into_bytes(),
            Format::Csv,
            ReadOptions {
                max_samples: 10,
                ..with_rate(1.0)
            },
            "more than 10 samples",
        ),
        (
            "unknown channel",
            b"t,a,b\n0,1,2\n1,1,2\n".to_vec(),
            Format::Csv,
            ReadOptions {
                channel: Some("c".into()),
                ..options()
            },
            "no column named \"c\"",
        ),
        (
            "channel out of range",
            b"t,a,b\n0,1,2\n1,1,2\n".to_vec(),
            Format::Csv,
            ReadOptions {
                channel: Some("5".into()),
                ..options()
            },
            "index 5 is out of range",
        ),
        (
            "not text",
            vec![0xff, 0xfe, 0x00, 0x41],
            Format::Csv,
            with_rate(1.0),
            "not text",
        ),
        (
            "garbage WAV",
            b"RIFF\x10\x00\x00\x00WAVEfmt ".to_vec(),
            Format::Wav,
            options(),
            "not a readable WAV",
        ),
        (
            "JSON with a string",
            b"[1, 2, \"x\"]".to_vec(),
            Format::Json,
            with_rate(1.0),
            "not a JSON signal",
        ),
        (
            "JSON with null",
            b"{\"samples\": [1, null]}".to_vec(),
            Format::Json,
            with_rate(1.0),
            "not a JSON signal",
        ),
        (
            "empty JSON array",
            b"[]".to_vec(),
            Format::Json,
            with_rate(1.0),
            "no samples",
        ),
        (
            "JSON non-positive rate",
            b"{\"samples\": [1, 2], \"sample_rate_hz\": -1}".to_vec(),
            Format::Json,
            options(),
            "must be a positive",
        ),
    ];
    for (what, bytes, format, options, phrase) in cases {
        let error = read_signal(&bytes, format, &options).expect_err(what);
        assert!(error.to_string().contains(phrase), "{what}: {error}");
    }
}

#[test]
fn a_wav_over_the_cap_is_refused_before_it_is_read() {
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: 1000,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let bytes = wav_bytes(spec, 5000, |w, _, _| w.write_sample(0i16).unwrap());
    let error = read_signal(
        &bytes,
        Format::Wav,
        &ReadOptions {
            max_samples: 4999,
            ..options()
        },
    )
    .unwrap_err();
    assert_eq!(error, ReadError::TooLong { max: 4999 });
}

fn fuzz_config() -> Config {
    Config {
        cases: 2000,
        rng_seed: RngSeed::Fixed(7),
        ..Config::default()
    }
}

proptest! {
    #![proptest_config(fuzz_config())]

    /// Arbitrary bytes never panic a reader: each answers a signal or an error.
    #[test]
    fn arbitrary_bytes_never_panic_a_reader(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        for format in [Format::Csv, Format::Wav, Format::Json] {
            let _ = read_signal(&bytes, format, &with_rate(100.0));
            let _ = read_signal(&bytes, format, &ReadOptions { channel: Some("1".into()), resolution_hz: Some(1e-300), ..options() });
        }
    }

    /// Nor do valid files with bytes changed.
    #[test]
    fn mutated_files_never_panic_a_reader(
        edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 1..8),
    ) {
        let spec = hound::WavSpec { channels: 2, sample_rate: 1000, bits_per_sample: 24, sample_format: hound::SampleFormat::Int };
        let wav = wav_bytes(spec, 40, |w, n, _| w.write_sample(n as i32 * 1000).unwrap());
        let csv = b"time;x;y\n0;1,5;2\n0,001;2;3\n0,002;3;4\n".to_vec();
        let json = br#"{"samples": [1.0, 2.5, -3e-4], "sample_rate_hz": 10}"#.to_vec();
        for (mut bytes, format) in [(wav, Format::Wav), (csv, Format::Csv), (json, Format::Json)] {
            for &(at, value) in &edits {
                let at = at % bytes.len();
                bytes[at] = value;
            }
            let _ = read_signal(&bytes, format, &options());
        }
    }
}
