//! A measured run-up as a cascade: each window's order-tracked spectrum at the window's mean
//! speeds, on one frequency grid, with every labelled line's amplitude against speed, in the
//! shape of a simulated cascade ([`CascadeResult`]), so that the same plots and the same
//! resource serve both.
//!
//! Amplitudes are in the record's own units (m for a displacement record, as the simulated
//! ones); `threads` and `rhs_evaluations` are 0 (nothing was simulated); no point carries rub
//! statistics (`rub` is empty).

use std::collections::BTreeMap;

use super::cascade::tracks;
use super::{CascadeChannel, CascadePoint, CascadeResult, Channel, FrequencyGrid};
use crate::diagnosis::runup::RunupAnalysis;

/// The run-up `analysis` as a cascade of one channel, `channel` (the measured sensor), with
/// the shafts named `rotors` (N1's first) and the spectra cut at `max_frequency_hz` (at most
/// the windows' Nyquist frequency).
pub fn measured_cascade(
    analysis: &RunupAnalysis,
    rotors: [&str; 2],
    channel: Channel,
    max_frequency_hz: f64,
) -> CascadeResult {
    let resolution_hz = analysis.spectra.first().map_or(1.0, |s| s.resolution_hz);
    let available = analysis
        .spectra
        .iter()
        .map(|s| s.amplitudes.len())
        .min()
        .unwrap_or(1);
    let bins = ((max_frequency_hz / resolution_hz).floor().max(0.0) as usize + 1).min(available);
    let f_max = (bins - 1) as f64 * resolution_hz;
    let points: Vec<CascadePoint> = analysis
        .report
        .windows
        .iter()
        .zip(&analysis.diagnoses)
        .zip(&analysis.spectra)
        .map(|((window, diagnosis), spectrum)| {
            let by_rotor = |lp: f64, hp: f64| {
                BTreeMap::from([(rotors[0].to_owned(), lp), (rotors[1].to_owned(), hp)])
            };
            CascadePoint {
                speeds_rpm: by_rotor(window.n1_rpm, window.n2_rpm),
                rotor_frequencies_hz: by_rotor(window.n1_rpm / 60.0, window.n2_rpm / 60.0),
                channels: vec![CascadeChannel {
                    node: channel.node,
                    direction: channel.direction,
                    amplitudes: spectrum.amplitudes[..bins].to_vec(),
                    peaks: diagnosis
                        .peaks
                        .iter()
                        .filter(|p| p.frequency_hz <= f_max)
                        .cloned()
                        .collect(),
                    line_power_fraction: Some(diagnosis.line_power_fraction),
                    verdict: Some(diagnosis.verdict.clone()),
                }],
                rub: Vec::new(),
                error: None,
            }
        })
        .collect();
    CascadeResult {
        rotors: rotors.iter().map(|r| (*r).to_owned()).collect(),
        frequencies: FrequencyGrid {
            resolution_hz,
            bins,
            max_frequency_hz: f_max,
        },
        components: tracks(&points),
        points,
        threads: 0,
        rhs_evaluations: 0,
    }
}
