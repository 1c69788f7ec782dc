//! Spectra, peaks, labels and speeds against closed forms and slow references.

mod labels;
mod peaks;
pub(crate) mod recordings;
mod spectrum;
mod speeds;
