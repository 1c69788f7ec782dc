//! Spectra, peaks, labels and speeds against closed forms and slow references.

mod labels;
mod peaks;
mod spectrum;
mod speeds;
