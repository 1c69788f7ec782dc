//! Assessment of a measurement against its machine's physics: a layer above
//! [`crate::simulation`] and [`crate::diagnosis`]. It draws a population of rigs from the
//! machine's declared uncertainty, simulates each healthy and rubbing at the measured speeds,
//! trains a classifier on their line readings and judges the measurement with it. The flow
//! stays one-way: `assessment` → `simulation` → `diagnosis` → `signal`; `diagnosis` never
//! simulates.

mod classifier;
mod diagnose;
mod features;
mod fleet;
mod judge;
mod population;
mod references;

pub use diagnose::{
    MAX_VERDICT_RECORD, MIN_BEAT_PERIODS, ModelDiagnosis, POPULATION_SPEED_STEP, PopulationCache,
    diagnose_against_model, diagnose_against_model_cached,
};
pub use features::{FEATURE_LINES, LineReading, amplitude_near, line_frequency};
pub use fleet::{
    FleetMeasurement, FleetReference, FleetSettings, SensorVerdicts, diagnose_measurement, measure,
    run_fleet,
};
pub use judge::{
    AssessmentError, HEALTHY_PROBABILITY, Judge, MAX_FALSE_ALARM_RATE, MIN_CONTACT_FRACTION,
    RUB_PROBABILITY, TYPICAL_HEALTHY_PROBABILITY, TYPICAL_HEALTHY_RATE, assess, assess_at,
    effective_count,
};
pub use population::{
    DEFAULT_RIGS, DEFAULT_SEED, Population, PopulationSettings, ReferencePoint, Response, Rig,
    with_noise,
};
pub use references::{
    MAX_RATIO_OFFSET, MAX_REFERENCES, MAX_SPEED_OFFSET, MIN_EFFECTIVE_RIGS, Reference, rig_weights,
    speed_offset_reason,
};
