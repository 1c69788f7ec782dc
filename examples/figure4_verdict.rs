//! The paper's Figure 4 sweep judged by the model-based verdict:
//! `cargo run --release --example figure4_verdict`.
//!
//! The preset as declared (rub limiter at node 7, δ = 70 µm), κ = 1.58, LP 1000–3200 rpm in 45
//! steps, each speed measured for 2 s after a 2 s transient at 5 kHz with the family's 1%
//! noise, nodes 5 and 7 (y), and diagnosed from its nominal speeds against a population of the
//! family at the refined speeds. Prints, speed by speed, the engine's contact fraction beside
//! each node's reading, and how often the two agree.

use rotordiag::assessment::{
    FleetSettings, PopulationSettings, diagnose_measurement, fleet_population, measure,
};
use rotordiag::diagnosis::Reading;
use rotordiag::model::preset;
use rotordiag::simulation::{Channel, Direction};

fn main() {
    let system = preset("dual-rotor-rig").expect("preset");
    let settings = FleetSettings {
        rigs: 1,
        seed: 4,
        lp_rpm: (1000.0, 3200.0),
        kappa: (1.58, 1.58),
        sensors: [5, 7]
            .map(|node| Channel {
                node,
                direction: Direction::Y,
            })
            .to_vec(),
        transient_time: 2.0,
        record_time: 2.0,
        sample_rate_hz: 5000.0,
        references: Vec::new(),
        channel_sets: vec![vec![0], vec![1]],
    };
    let population = PopulationSettings::default();
    let (mut agree, mut opposite, mut marginal) = ([0; 2], [0; 2], [0; 2]);
    println!("lp rpm  contact | node 5              | node 7");
    for step in 0..45u32 {
        let lp = 1000.0 + 50.0 * f64::from(step);
        let speeds = [lp, 1.58 * lp];
        let (spectra, contact) =
            measure(&system, speeds, &settings, 100 + step as u64).expect("simulates");
        let hz = speeds.map(|rpm| rpm / 60.0);
        let judged = fleet_population(&system, hz, &settings, &population, &[]).expect("simulates");
        let verdicts =
            diagnose_measurement(&spectra, speeds, &settings, &judged, None).expect("diagnoses");
        let truth = if contact >= 0.02 {
            Some(true)
        } else if contact == 0.0 {
            Some(false)
        } else {
            None
        };
        let mut line = format!("{lp:6.0}  {contact:7.3}");
        for (k, v) in verdicts.iter().enumerate() {
            let reading = v.model.reading;
            match (truth, reading) {
                (_, Reading::Marginal | Reading::UnlikeModel) => marginal[k] += 1,
                (Some(true), Reading::Rub) | (Some(false), Reading::Healthy) => agree[k] += 1,
                (Some(_), _) => opposite[k] += 1,
                (None, _) => {}
            }
            line += &format!(
                " | {:8} p {:.3}",
                format!("{reading:?}"),
                v.model.probability.unwrap_or(f64::NAN)
            );
        }
        println!("{line}");
    }
    for (k, node) in [5, 7].into_iter().enumerate() {
        println!(
            "node {node}: {} speeds agree with the contact statistics, {} read the opposite, {} marginal (grazes under 2% contact not counted)",
            agree[k], opposite[k], marginal[k]
        );
    }
}
