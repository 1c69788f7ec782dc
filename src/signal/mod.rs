//! Signal processing: windows, amplitude spectra and their peaks.

mod peaks;
mod spectrum;

pub use peaks::{Peak, PeakOptions, find_peaks, noise_floor};
pub use spectrum::{Spectrum, Window};
