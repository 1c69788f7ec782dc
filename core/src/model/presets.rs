//! Preset rotor systems, kept as JSON so that a user can print one, edit it and feed it back.

use super::system::RotorSystem;

/// Names of the presets, in the order they are listed.
pub const PRESET_NAMES: &[&str] = &["dual-rotor-rig"];

/// The JSON text of a preset.
pub fn preset_json(name: &str) -> Option<&'static str> {
    match name {
        // docs/model.md §4: the paper's dual-rotor test rig, node ids as the paper numbers them.
        "dual-rotor-rig" => Some(include_str!("presets/dual-rotor-rig.json")),
        _ => None,
    }
}

/// A preset as a rotor system.
pub fn preset(name: &str) -> Option<RotorSystem> {
    preset_json(name).map(|json| {
        serde_json::from_str(json).expect("embedded presets are valid JSON rotor systems")
    })
}
