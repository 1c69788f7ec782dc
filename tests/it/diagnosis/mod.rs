//! Integration tests of the diagnosis: the paper's tables, labelling properties, the verdict
//! matrix, and the signal readers.

mod biphase;
mod kernel;
mod location;
mod model_verdict;
mod out_of_family;
mod paper_tables;
mod properties;
mod readers;
mod record_length;
pub(crate) mod runup;
mod sequential;
mod signals;
mod speed_warnings;
mod verdict_matrix;
