//! Integration tests of the simulation engine: the model against closed forms and references,
//! the rub signature of docs/model.md §4, and every rejection of a bad rotor system.

mod bearings;
mod budget;
mod cascade;
mod closed_form;
mod convergence;
mod equilibrium;
mod rub_signature;
mod solver;
mod trig;
mod untouched;
mod validation;

use std::collections::BTreeMap;
use std::sync::atomic::AtomicBool;

use rotordiag::model::{RotorSystem, preset};
use rotordiag::simulation::{SimulationRequest, SimulationResult, simulate};

/// The paper's operating point: lp 2000 rpm, κ = 1.58.
pub fn paper_speeds() -> BTreeMap<String, f64> {
    BTreeMap::from([("lp".to_owned(), 2000.0), ("hp".to_owned(), 3160.0)])
}

pub fn rig() -> RotorSystem {
    preset("dual-rotor-rig").expect("the preset exists")
}

pub fn run(system: &RotorSystem, request: &SimulationRequest) -> SimulationResult {
    let cancel = AtomicBool::new(false);
    simulate(
        system,
        request,
        rotordiag::simulation::Progress {
            report: &mut |_| {},
            cancel: &cancel,
        },
    )
    .expect("the simulation runs")
}

/// Amplitude of the peak of channel `index` within `window_hz` of `frequency_hz`.
pub fn line_amplitude(
    result: &SimulationResult,
    index: usize,
    frequency_hz: f64,
    window_hz: f64,
) -> f64 {
    let channel = &result.channels[index];
    channel
        .spectrum
        .peaks
        .iter()
        .filter(|p| (p.frequency_hz - frequency_hz).abs() <= window_hz)
        .map(|p| p.amplitude)
        .fold(f64::NAN, f64::max)
}
