//! A simulation of a rotor system at fixed speeds: the request, its checks, the run and the
//! result (waveforms, spectra, rub and solver statistics). Used alike by the command line and,
//! later, by the job runner.

#![warn(missing_docs)]

mod cascade;
pub mod cost;
mod measured;
mod parallel;
mod request;
mod run;

pub use cascade::{
    CascadeChannel, CascadeError, CascadePoint, CascadeRequest, CascadeResult, ComponentTrack,
    FrequencyGrid, MAX_CASCADE_POINTS, PreparedCascade, SpeedSweep, cascade, prepare_cascade,
    run_cascade,
};
pub use measured::measured_cascade;
pub use parallel::parallel_map;
pub use request::defaults;
pub use request::{
    Channel, ChannelResult, DEFAULT_MAX_FREQUENCY_HZ, DEFAULT_RECORD_TIME, DEFAULT_SAMPLE_RATE_HZ,
    DEFAULT_TRANSIENT_TIME, Direction, MAX_SAMPLES_PER_CHANNEL, MIN_SAMPLES_PER_CHANNEL,
    RequestError, RubResult, SimulationRequest, SimulationResult, SolverSettings, SpectrumSummary,
    Start,
};
pub use run::{Prepared, Progress, SimulationError, bearing_geometries, prepare, run, simulate};
