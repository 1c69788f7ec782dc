//! The static equilibrium under gravity against a slower, independent method: integrating the
//! model with the rotors at rest until it settles.

use std::collections::BTreeMap;

use rotordiag::model::{Model, static_equilibrium};
use rotordiag::simulation::{Channel, Direction, SimulationRequest, Start};

use super::{rig, run};

#[test]
fn the_newton_equilibrium_is_where_the_resting_rig_settles() {
    let system = rig();
    let model = Model::new(&system).unwrap();
    let equilibrium = static_equilibrium(&model).unwrap();
    let weight: f64 = model.mass.iter().sum::<f64>() * 9.81;
    assert!(
        equilibrium.residual < 1e-8 * weight,
        "out of balance by {} N",
        equilibrium.residual
    );

    // The same rig at rest, no speed, so no unbalance force: it falls from X = 0 and settles.
    let speeds = BTreeMap::from([("lp".to_owned(), 0.0), ("hp".to_owned(), 0.0)]);
    let mut request = SimulationRequest::at_speeds(speeds);
    request.transient_time = 6.0;
    request.record_time = 0.02;
    request.sample_rate_hz = 1000.0;
    request.include_waveforms = true;
    request.channels = system
        .nodes
        .iter()
        .flat_map(|n| {
            [Direction::X, Direction::Y].map(|direction| Channel {
                node: n.id,
                direction,
            })
        })
        .collect();
    let settled = run(&system, &request);
    let sag = equilibrium
        .positions
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    for channel in &settled.channels {
        let body = model.node_body(channel.node).unwrap();
        let dof = 2 * body + usize::from(channel.direction == Direction::Y);
        let newton = equilibrium.positions[dof];
        let integrated = channel.samples.as_ref().unwrap()[0];
        // Agreement to 0.1% of the largest sag: the settled motion has decayed below that.
        assert!(
            (newton - integrated).abs() < 1e-3 * sag,
            "node {} {:?}: Newton {newton:e} m, settled {integrated:e} m",
            channel.node,
            channel.direction
        );
    }
    // docs/model.md §4: node 7 hangs about 52 µm below the axis.
    let node7 = model.node_body(7).unwrap();
    let y7 = equilibrium.positions[2 * node7 + 1];
    assert!((-60e-6..-45e-6).contains(&y7), "node 7 sags {y7:e} m");
}

#[test]
fn a_static_start_begins_at_the_equilibrium() {
    let system = rig();
    let model = Model::new(&system).unwrap();
    let equilibrium = static_equilibrium(&model).unwrap();
    let speeds = BTreeMap::from([("lp".to_owned(), 0.0), ("hp".to_owned(), 0.0)]);
    let mut request = SimulationRequest::at_speeds(speeds);
    request.transient_time = 0.0;
    request.record_time = 0.05;
    request.sample_rate_hz = 1000.0;
    request.include_waveforms = true;
    request.start = Start::StaticEquilibrium;
    request.channels = vec![Channel {
        node: 7,
        direction: Direction::Y,
    }];
    let result = run(&system, &request);
    let y7 = equilibrium.positions[2 * model.node_body(7).unwrap() + 1];
    // Started in balance and at rest, it stays there (to 1e-6 of the sag over 50 ms).
    for y in result.channels[0].samples.as_ref().unwrap() {
        assert!((y - y7).abs() < 1e-6 * y7.abs(), "{y:e} against {y7:e}");
    }
}
