//! Assessment of a measurement against its machine's physics: a layer above
//! [`crate::simulation`] and [`crate::diagnosis`]. It draws a population of rigs from the
//! machine's declared uncertainty, simulates each healthy and rubbing at the measured speeds,
//! trains a classifier on their line readings and judges the measurement with it. The flow
//! stays one-way: `assessment` → `simulation` → `diagnosis` → `signal`; `diagnosis` never
//! simulates.
#![warn(missing_docs)]

mod classifier;
mod diagnose;
mod family;
mod features;
mod fleet;
mod judge;
mod kernel;
mod population;
mod record;
mod references;
mod sequential;

pub use diagnose::{
    LINE_SEPARATION_BINS, MAX_VERDICT_RECORD, MIN_BEAT_PERIODS, ModelDiagnosis,
    POPULATION_SPEED_STEP, PopulationCache, RecordChoice, Twin, diagnose_against_model,
    diagnose_against_model_cached, population_record,
};
pub use family::{AMPLITUDE_MARGIN, OUT_OF_FAMILY, SHARE_MARGIN};
pub use features::{
    COUPLED_LINES, FEATURE_LINES, FEATURES, HALF_ORDER_LINES, LEVEL_FEATURES, LineReading,
    amplitude_near, closest_feature_lines, line_frequency,
};
pub use fleet::{
    FleetMeasurement, FleetReference, FleetSettings, FleetTwin, Records, SensorVerdicts,
    diagnose_measurement, fleet_population, fleet_twin, measure, reference_points, run_fleet,
};
pub use judge::{
    AssessmentError, FOLDS, HEALTHY_MARGIN_RATE, Judge, MAX_FALSE_ALARM_RATE, MIN_CONTACT_FRACTION,
    RigWeights, assess, effective_count,
};
pub use kernel::{COST, GAMMA_SCALE, KernelClassifier, SPREAD_FLOOR, TOLERANCE};
pub use population::{
    DEFAULT_RIGS, DEFAULT_SEED, POPULATION_ATOL_VELOCITY, POPULATION_RTOL, POPULATION_TRANSIENT,
    Population, PopulationSettings, ReferencePoint, Response, Rig, population_solver, with_noise,
};
pub use record::SensorRecord;
pub use references::{
    MAX_RATIO_OFFSET, MAX_REFERENCES, MAX_SPEED_OFFSET, MIN_EFFECTIVE_RIGS, ROUND_RIGS, ROUNDS,
    Reference, calibrate, rig_weights, speed_offset_reason, verdict_weights,
};
pub use sequential::{
    Look, MAX_SCATTER_SHARE, OPERATING_POINT_TOLERANCE, PRIOR_LOOKS, SEQUENTIAL_FALSE_ALARM_RATE,
    SEQUENTIAL_WINDOW, SequentialReading, SequentialTest,
};
