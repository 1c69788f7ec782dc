//! Signal processing: windows, amplitude spectra, their peaks, combination-frequency labels and
//! shaft speeds.

mod labels;
mod peaks;
mod spectrum;
mod speeds;

pub use labels::{
    BearingLine, LabelledPeak, LineKind, ShaftSpeeds, combination_kind, combination_label,
    label_peaks,
};
pub use peaks::{Peak, PeakOptions, find_peaks, noise_floor};
pub use spectrum::{Spectrum, Window};
pub use speeds::{SpeedEstimate, estimate_speeds, explained_energy, refine_speeds};
