//! Signal processing: windows, amplitude spectra, their peaks, combination-frequency labels,
//! shaft speeds, the readers of measured signals, and speeds from tachometer channels.

#![warn(missing_docs)]

mod impulses;
mod labels;
mod peaks;
pub mod readers;
mod spectrum;
mod speeds;
pub mod tach;

pub use impulses::{HIGH_BAND_ORDER, Impulsiveness};
pub use labels::{
    BearingGeometry, BearingLine, LabelledPeak, LineKind, ShaftSpeeds, combination_kind,
    combination_label, half_order_label, label_peaks,
};
pub use peaks::{Peak, PeakOptions, find_peaks, noise_floor};
pub use spectrum::{Spectrum, Window};
pub use speeds::{SpeedEstimate, estimate_speeds, explained_energy, refine_speeds};
