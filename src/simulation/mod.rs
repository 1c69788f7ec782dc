//! A simulation of a rotor system at fixed speeds: the request, its checks, the run and the
//! result (waveforms, spectra, rub and solver statistics). Used alike by the command line and,
//! later, by the job runner.

mod request;
mod run;

pub use request::{
    Channel, ChannelResult, DEFAULT_RECORD_TIME, DEFAULT_SAMPLE_RATE_HZ, DEFAULT_TRANSIENT_TIME,
    Direction, MAX_SAMPLES_PER_CHANNEL, MIN_SAMPLES_PER_CHANNEL, RequestError, RubResult,
    SimulationRequest, SimulationResult, SolverSettings, SpectrumSummary,
};
pub use run::{Prepared, Progress, SimulationError, bearing_geometries, prepare, run, simulate};
