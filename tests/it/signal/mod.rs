//! Spectra, peaks, labels and speeds against closed forms and slow references.

mod labels;
mod peaks;
mod recordings;
mod spectrum;
mod speeds;
