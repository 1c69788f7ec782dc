//! Every rejection of a bad rotor system or speed names the offending field.

use std::collections::BTreeMap;

use rotordiag::model::{BearingKind, Model, RotorSystem, Support};
use rotordiag::simulation::{Channel, Direction, SimulationError, SimulationRequest, prepare};

use super::{paper_speeds, rig};

type Mutation = fn(&mut RotorSystem);

fn ball(system: &mut RotorSystem, index: usize) -> &mut BearingKind {
    &mut system.bearings[index].kind
}

/// (what is wrong, the change, the field the error must name, a phrase it must contain)
const BAD_SYSTEMS: &[(&str, Mutation, &str, &str)] = &[
    (
        "NaN mass",
        |s| s.nodes[3].mass = f64::NAN,
        "nodes[3].mass",
        "finite",
    ),
    (
        "infinite stiffness",
        |s| s.shaft_segments[2].stiffness = f64::INFINITY,
        "shaft_segments[2].stiffness",
        "finite",
    ),
    (
        "NaN phase",
        |s| s.unbalances[1].phase = f64::NAN,
        "unbalances[1].phase",
        "finite",
    ),
    (
        "NaN Young's modulus",
        |s| s.rubs[0].disk.elastic_modulus = f64::NAN,
        "rubs[0].disk.elastic_modulus",
        "finite",
    ),
    (
        "zero mass",
        |s| s.nodes[0].mass = 0.0,
        "nodes[0].mass",
        "positive",
    ),
    (
        "negative pedestal mass",
        |s| s.pedestals[1].mass = -3.0,
        "pedestals[1].mass",
        "positive",
    ),
    (
        "negative shaft stiffness",
        |s| s.shaft_segments[0].stiffness = -1.0,
        "shaft_segments[0].stiffness",
        "negative",
    ),
    (
        "negative pedestal stiffness",
        |s| s.pedestals[0].stiffness = -1e8,
        "pedestals[0].stiffness",
        "negative",
    ),
    (
        "negative contact stiffness",
        |s| {
            if let BearingKind::Ball {
                contact_stiffness, ..
            } = ball(s, 2)
            {
                *contact_stiffness = -1.0
            }
        },
        "bearings[2].contact_stiffness",
        "negative",
    ),
    (
        "negative linear bearing stiffness",
        |s| {
            *ball(s, 0) = BearingKind::Linear {
                stiffness: -5.0,
                damping: 10.0,
            }
        },
        "bearings[0].stiffness",
        "negative",
    ),
    (
        "negative node damping",
        |s| s.nodes[6].damping = -150.0,
        "nodes[6].damping",
        "negative",
    ),
    (
        "negative pedestal damping",
        |s| s.pedestals[0].damping = -1.0,
        "pedestals[0].damping",
        "negative",
    ),
    (
        "negative linear bearing damping",
        |s| {
            *ball(s, 3) = BearingKind::Linear {
                stiffness: 1e7,
                damping: -1.0,
            }
        },
        "bearings[3].damping",
        "negative",
    ),
    (
        "negative rub clearance",
        |s| s.rubs[0].clearance = -7e-5,
        "rubs[0].clearance",
        "negative",
    ),
    (
        "negative bearing clearance",
        |s| {
            if let BearingKind::Ball {
                radial_clearance, ..
            } = ball(s, 1)
            {
                *radial_clearance = -5e-6
            }
        },
        "bearings[1].radial_clearance",
        "negative",
    ),
    (
        "negative eccentricity",
        |s| s.unbalances[0].eccentricity = -1e-5,
        "unbalances[0].eccentricity",
        "negative",
    ),
    (
        "Poisson ratio above 0.5",
        |s| s.rubs[0].limiter.poisson_ratio = 0.7,
        "rubs[0].limiter.poisson_ratio",
        "between",
    ),
    (
        "restitution above 1",
        |s| s.rubs[0].restitution = 1.5,
        "rubs[0].restitution",
        "between",
    ),
    (
        "zero race radius",
        |s| {
            if let BearingKind::Ball {
                inner_race_radius, ..
            } = ball(s, 0)
            {
                *inner_race_radius = 0.0
            }
        },
        "bearings[0].inner_race_radius",
        "positive",
    ),
    (
        "node on an unknown rotor",
        |s| s.nodes[4].rotor = "ip".into(),
        "nodes[4].rotor",
        "no rotor with id ip",
    ),
    (
        "segment to an unknown node",
        |s| s.shaft_segments[1].nodes[1] = 42,
        "shaft_segments[1].nodes[1]",
        "no node with id 42",
    ),
    (
        "unbalance on an unknown node",
        |s| s.unbalances[2].node = 10,
        "unbalances[2].node",
        "no node with id 10",
    ),
    (
        "bearing on an unknown node",
        |s| s.bearings[3].inner = 99,
        "bearings[3].inner",
        "no node with id 99",
    ),
    (
        "bearing on an unknown pedestal",
        |s| s.bearings[0].outer = Support::Pedestal("z".into()),
        "bearings[0].outer.pedestal",
        "no pedestal with id z",
    ),
    (
        "bearing outer race on an unknown node",
        |s| s.bearings[2].outer = Support::Node(0),
        "bearings[2].outer.node",
        "no node with id 0",
    ),
    (
        "rub at an unknown node",
        |s| s.rubs[0].node = 77,
        "rubs[0].node",
        "no node with id 77",
    ),
    (
        "duplicate node id",
        |s| s.nodes[5].id = 2,
        "nodes[5].id",
        "used twice",
    ),
    (
        "duplicate rotor id",
        |s| s.rotors[1].id = "lp".into(),
        "rotors[1].id",
        "used twice",
    ),
    (
        "duplicate pedestal id",
        |s| s.pedestals[1].id = "w".into(),
        "pedestals[1].id",
        "used twice",
    ),
    (
        "duplicate bearing id",
        |s| s.bearings[3].id = "B1".into(),
        "bearings[3].id",
        "used twice",
    ),
    (
        "segment joining two rotors",
        |s| s.shaft_segments[3].nodes = [5, 6],
        "shaft_segments[3].nodes",
        "one rotor",
    ),
    (
        "segment joining a node to itself",
        |s| s.shaft_segments[0].nodes = [1, 1],
        "shaft_segments[0].nodes",
        "itself",
    ),
    (
        "bearing races on the same rotor",
        |s| s.bearings[2].outer = Support::Node(4),
        "bearings[2].outer",
        "same rotor",
    ),
    (
        "bearing races on the same node",
        |s| s.bearings[2].outer = Support::Node(3),
        "bearings[2].outer",
        "same rotor",
    ),
    (
        "zero balls",
        |s| {
            if let BearingKind::Ball { balls, .. } = ball(s, 1) {
                *balls = 0
            }
        },
        "bearings[1].balls",
        "at least one ball",
    ),
    (
        "no rotors",
        |s| s.rotors.clear(),
        "rotors",
        "at least one rotor",
    ),
    (
        "no nodes",
        |s| s.nodes.clear(),
        "nodes",
        "at least one node",
    ),
];

#[test]
fn every_bad_system_is_rejected_naming_its_field() {
    for (what, mutate, field, phrase) in BAD_SYSTEMS {
        let mut system = rig();
        mutate(&mut system);
        let error = Model::new(&system).expect_err(what);
        assert_eq!(error.field(), *field, "{what}: {error}");
        let message = error.to_string();
        assert!(message.starts_with(field), "{what}: {message}");
        assert!(message.contains(phrase), "{what}: {message}");
    }
}

#[test]
fn the_preset_and_a_healthy_machine_are_valid() {
    let mut system = rig();
    Model::new(&system).expect("the preset is valid");
    system.rubs.clear();
    Model::new(&system).expect("no limiter is a healthy machine");
}

#[test]
fn every_rotor_needs_a_finite_speed_and_every_speed_a_rotor() {
    let model = Model::new(&rig()).unwrap();
    let cases: [(BTreeMap<String, f64>, &str, &str); 3] = [
        (
            [("lp".to_owned(), 2000.0)].into(),
            "speeds_rpm.hp",
            "no speed given for rotor hp",
        ),
        (
            [("lp".to_owned(), 2000.0), ("hp".to_owned(), f64::NAN)].into(),
            "speeds_rpm.hp",
            "finite",
        ),
        (
            [
                ("lp".to_owned(), 2000.0),
                ("hp".to_owned(), 3160.0),
                ("ip".to_owned(), 1.0),
            ]
            .into(),
            "speeds_rpm.ip",
            "no rotor with id ip",
        ),
    ];
    for (speeds, field, phrase) in cases {
        let error = model.rotor_speeds(&speeds).expect_err(field);
        assert_eq!(error.field(), field);
        assert!(error.to_string().contains(phrase), "{error}");
    }
}

#[test]
fn bad_request_numbers_and_channels_are_rejected_naming_their_field() {
    type Change = fn(&mut SimulationRequest);
    let cases: &[(Change, &str)] = &[
        (|r| r.transient_time = -1.0, "transient_time"),
        (|r| r.record_time = 0.0, "record_time"),
        (|r| r.record_time = f64::INFINITY, "record_time"),
        (|r| r.sample_rate_hz = -5000.0, "sample_rate_hz"),
        (|r| r.sample_rate_hz = 1.0, "record_time"),
        (|r| r.record_time = 1e6, "record_time"),
        (|r| r.solver.rtol = 0.0, "solver.rtol"),
        (
            |r| r.solver.atol_velocity = f64::NAN,
            "solver.atol_velocity",
        ),
        (|r| r.solver.fixed_step = -1e-6, "solver.fixed_step"),
        (|r| r.solver.max_steps = 0, "solver.max_steps"),
        (
            |r| {
                r.channels = vec![
                    Channel {
                        node: 7,
                        direction: Direction::Y,
                    },
                    Channel {
                        node: 12,
                        direction: Direction::X,
                    },
                ]
            },
            "channels[1].node",
        ),
    ];
    for (change, field) in cases {
        let mut request = SimulationRequest::at_speeds(paper_speeds());
        change(&mut request);
        match prepare(&rig(), &request) {
            Err(SimulationError::Request(error)) => {
                assert_eq!(error.field(), *field, "{error}");
                assert!(error.to_string().contains(field), "{error}");
            }
            Err(other) => panic!("{field}: wrong error {other}"),
            Ok(_) => panic!("{field}: accepted"),
        }
    }
}
