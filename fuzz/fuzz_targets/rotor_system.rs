//! The rotor system description and its validation on arbitrary JSON: a model or an error
//! naming a field, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rotordiag::model::{Model, RotorSystem};

fuzz_target!(|bytes: &[u8]| {
    if let Ok(system) = serde_json::from_slice::<RotorSystem>(bytes) {
        match Model::new(&system) {
            Ok(model) => {
                let speeds = model
                    .rotor_ids
                    .iter()
                    .map(|id| (id.clone(), 1000.0))
                    .collect();
                let _ = model.rotor_speeds(&speeds);
            }
            Err(error) => assert!(!error.field().is_empty()),
        }
    }
});
