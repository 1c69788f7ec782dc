//! Where a machine has two rub limiters, the verdict says which one is touching
//! (`verdict.location`): the preset with a second limiter at node 2 (disk 1, on the LP rotor),
//! beside its own at node 7 (disk 3, on the HP rotor). Each held-out rig is measured with one
//! limiter close and the other withdrawn, and judged at both sensors against a population
//! whose rigs draw both clearances from the family, so that some touch at one limiter, some at
//! the other.

use std::sync::atomic::AtomicBool;

use rotordiag::assessment::{
    FleetSettings, Population, PopulationSettings, RigWeights, assess, measure,
};
use rotordiag::diagnosis::{DiagnosisOptions, Reading, SpeedSource, diagnose_spectrum};
use rotordiag::model::{RotorSystem, preset};
use rotordiag::simulation::{Channel, Direction, Progress};

const SPEEDS_RPM: [f64; 2] = [2300.0, 2300.0 * 1.55];
/// The second limiter's nominal clearance, m: node 2's orbit reaches about 70 µm at these
/// speeds (node 7's 95 µm, against its limiter's 70 µm).
const NODE_2_CLEARANCE: f64 = 55e-6;
/// A limiter withdrawn out of reach, m.
const WITHDRAWN: f64 = 1e-3;

fn two_limiters() -> RotorSystem {
    let mut system = preset("dual-rotor-rig").unwrap();
    let mut second = system.rubs[0].clone();
    second.node = 2;
    second.clearance = NODE_2_CLEARANCE;
    system.rubs.push(second);
    system
}

/// The system with only the limiter at `node` within reach, at `clearance`.
fn touching_at(system: &RotorSystem, node: u32, clearance: f64) -> RotorSystem {
    let mut rig = system.clone();
    for rub in &mut rig.rubs {
        rub.clearance = if rub.node == node {
            clearance
        } else {
            WITHDRAWN
        };
    }
    rig
}

#[test]
fn the_verdict_names_the_limiter_that_touches() {
    let system = two_limiters();
    let sensors: Vec<Channel> = [7, 5]
        .map(|node| Channel {
            node,
            direction: Direction::Y,
        })
        .to_vec();
    let cancel = AtomicBool::new(false);
    let population = Population::simulate(
        &system,
        SPEEDS_RPM,
        sensors.clone(),
        PopulationSettings {
            rigs: 64,
            ..PopulationSettings::default()
        },
        Progress {
            report: &mut |_| {},
            cancel: &cancel,
        },
    )
    .unwrap();
    let touched: Vec<Option<u32>> = population
        .rigs
        .iter()
        .map(|r| r.rubbing.touching_node)
        .collect();
    for node in [2, 7] {
        assert!(
            touched.iter().filter(|&&n| n == Some(node)).count() >= 4,
            "some rigs of the population touch at node {node}: {touched:?}"
        );
    }
    let fleet = FleetSettings {
        rigs: 1,
        seed: 31,
        lp_rpm: (SPEEDS_RPM[0], SPEEDS_RPM[0]),
        kappa: (1.55, 1.55),
        sensors,
        transient_time: 2.0,
        record_time: 2.0,
        sample_rate_hz: 5000.0,
        references: Vec::new(),
        channel_sets: vec![vec![0, 1]],
    };
    let hz = SPEEDS_RPM.map(|rpm| rpm / 60.0);
    let options = DiagnosisOptions {
        speeds: SpeedSource::Exact {
            n1_hz: hz[0],
            n2_hz: hz[1],
        },
        ..DiagnosisOptions::default()
    };
    for (node, clearance) in [(7, 62e-6), (2, 48e-6)] {
        let rig = touching_at(&system, node, clearance);
        let (records, contact) = measure(&rig, SPEEDS_RPM, &fleet, 77 + u64::from(node)).unwrap();
        assert!(contact >= 0.02, "the rig touches at node {node}: {contact}");
        let index = diagnose_spectrum(&records.spectra[0], None, &options)
            .unwrap()
            .verdict;
        let readings = [records.reading(0, hz), records.reading(1, hz)];
        let weights = RigWeights::family(&population);
        let verdict = assess(&population, &[0, 1], &readings, &index, &weights, hz);
        println!(
            "touching at node {node}, contact {contact:.3}: {:?}, {:?}",
            verdict.reading, verdict.location
        );
        assert_eq!(verdict.reading, Reading::Rub, "{verdict:?}");
        let location = verdict.location.expect("a rub has a location");
        assert_eq!(location.node, node, "{location:?}");
        assert!(location.share > 0.5, "{location:?}");
    }
}
