//! Every signal reader on arbitrary bytes: a signal or an error, never a panic; and a signal
//! read is one the diagnosis takes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rotordiag::signal::readers::{Format, ReadOptions, read_signal};

fuzz_target!(|bytes: &[u8]| {
    let options = ReadOptions {
        sample_rate_hz: Some(1000.0),
        max_samples: 100_000,
        ..ReadOptions::default()
    };
    for format in [
        Format::Csv,
        Format::Wav,
        Format::Json,
        Format::Tdms,
        Format::Mat,
        Format::Uff,
        Format::sniff(bytes),
    ] {
        if let Ok(signal) = read_signal(bytes, format, &options) {
            assert!(signal.samples.iter().all(|x| x.is_finite()));
            let _ = rotordiag::diagnosis::diagnose(
                &signal.samples,
                signal.sample_rate_hz,
                None,
                &rotordiag::diagnosis::DiagnosisOptions::default(),
            );
        }
    }
});
