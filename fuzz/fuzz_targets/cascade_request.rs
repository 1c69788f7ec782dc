//! A cascade request on arbitrary JSON, checked against the preset rig: prepared, or an error
//! naming a field; never a panic. Nothing is simulated.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rotordiag::model::preset;
use rotordiag::simulation::{CascadeRequest, prepare_cascade};

fuzz_target!(|bytes: &[u8]| {
    if let Ok(request) = serde_json::from_slice::<CascadeRequest>(bytes) {
        let system = preset("dual-rotor-rig").expect("the preset exists");
        match prepare_cascade(&system, &request) {
            Ok(prepared) => {
                let grid = prepared.frequency_grid();
                assert!(grid.bins >= 1 && grid.resolution_hz > 0.0);
                assert!(prepared.point_count() >= 1);
            }
            Err(error) => assert!(error.field().is_some_and(|f| !f.is_empty()), "{error}"),
        }
    }
});
