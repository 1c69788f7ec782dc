//! With linear bearings, no limiter and no gravity the model is linear, and its steady state
//! at each rotor speed ω is the complex solve (K − ω²M + iωC) X = F. The reference assembles
//! dense M, C, K straight from the JSON description, sharing no code with the engine.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use rotordiag::model::{BearingKind, RotorSystem, Support};
use rotordiag::simulation::{Channel, Direction, SimulationRequest};

use super::{line_amplitude, rig, run};

/// The preset with every ball bearing replaced by a linear one, no limiter, no gravity.
fn linear_rig() -> RotorSystem {
    let mut system = rig();
    for bearing in &mut system.bearings {
        bearing.kind = BearingKind::Linear {
            stiffness: 2e7,
            damping: 200.0,
        };
    }
    system.rubs.clear();
    system.gravity = false;
    system
}

/// Complex amplitudes of every degree of freedom (x then y of each node, then each pedestal)
/// under the unbalances of rotor `rotor` spinning at `omega` rad/s.
fn frequency_response(system: &RotorSystem, rotor: &str, omega: f64) -> DVector<Complex64> {
    let node_index = |id: u32| system.nodes.iter().position(|n| n.id == id).unwrap();
    let pedestal_index =
        |id: &str| system.nodes.len() + system.pedestals.iter().position(|p| p.id == id).unwrap();
    let bodies = system.nodes.len() + system.pedestals.len();
    let mut m = DMatrix::<f64>::zeros(bodies, bodies);
    let mut c = DMatrix::<f64>::zeros(bodies, bodies);
    let mut k = DMatrix::<f64>::zeros(bodies, bodies);
    // A spring-damper between bodies a and b (b = None: ground), the same in x and y.
    let mut couple = |a: usize, b: Option<usize>, stiffness: f64, damping: f64| {
        k[(a, a)] += stiffness;
        c[(a, a)] += damping;
        if let Some(b) = b {
            k[(b, b)] += stiffness;
            k[(a, b)] -= stiffness;
            k[(b, a)] -= stiffness;
            c[(b, b)] += damping;
            c[(a, b)] -= damping;
            c[(b, a)] -= damping;
        }
    };
    for s in &system.shaft_segments {
        couple(
            node_index(s.nodes[0]),
            Some(node_index(s.nodes[1])),
            s.stiffness,
            0.0,
        );
    }
    for p in &system.pedestals {
        couple(pedestal_index(&p.id), None, p.stiffness, p.damping);
    }
    for b in &system.bearings {
        let BearingKind::Linear { stiffness, damping } = b.kind else {
            panic!("linear bearings only");
        };
        let outer = match &b.outer {
            Support::Node(id) => Some(node_index(*id)),
            Support::Pedestal(id) => Some(pedestal_index(id)),
            Support::Ground => None,
        };
        couple(node_index(b.inner), outer, stiffness, damping);
    }
    for (i, n) in system.nodes.iter().enumerate() {
        m[(i, i)] = n.mass;
        c[(i, i)] += n.damping;
    }
    for p in &system.pedestals {
        m[(pedestal_index(&p.id), pedestal_index(&p.id))] = p.mass;
    }
    // x and y decouple: the same dynamic stiffness, forces e^{iφ} and −i e^{iφ}.
    let dynamic = DMatrix::from_fn(bodies, bodies, |i, j| {
        Complex64::new(k[(i, j)] - omega * omega * m[(i, j)], omega * c[(i, j)])
    });
    let mut force = DVector::<Complex64>::zeros(bodies);
    for u in &system.unbalances {
        let node = &system.nodes[node_index(u.node)];
        if node.rotor == rotor {
            force[node_index(u.node)] +=
                Complex64::from_polar(node.mass * u.eccentricity * omega * omega, u.phase);
        }
    }
    let x = dynamic.clone().lu().solve(&force).expect("regular");
    let y = dynamic
        .lu()
        .solve(&(force * Complex64::new(0.0, -1.0)))
        .expect("regular");
    let mut both = DVector::zeros(2 * bodies);
    for b in 0..bodies {
        both[2 * b] = x[b];
        both[2 * b + 1] = y[b];
    }
    both
}

fn check_against_closed_form(lp_rpm: f64, hp_rpm: f64) {
    let system = linear_rig();
    let mut request =
        SimulationRequest::at_speeds([("lp".to_owned(), lp_rpm), ("hp".to_owned(), hp_rpm)].into());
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
    let result = run(&system, &request);
    for (rotor, rpm) in [("lp", lp_rpm), ("hp", hp_rpm)] {
        let omega = rpm * std::f64::consts::TAU / 60.0;
        let expected = frequency_response(&system, rotor, omega);
        for (index, channel) in result.channels.iter().enumerate() {
            let node = system
                .nodes
                .iter()
                .position(|n| n.id == channel.node)
                .unwrap();
            let dof = 2 * node + usize::from(channel.direction == Direction::Y);
            let simulated =
                line_amplitude(&result, index, omega.abs() / std::f64::consts::TAU, 0.1);
            let exact = expected[dof].norm();
            let error = (simulated / exact - 1.0).abs();
            assert!(
                error < 5e-3,
                "{rotor} at {rpm} rpm, node {} {:?}: simulated {simulated:e} m, closed form {exact:e} m ({:.3}%)",
                channel.node,
                channel.direction,
                100.0 * error
            );
        }
    }
}

#[test]
fn linear_rig_matches_the_frequency_response_at_the_papers_point() {
    check_against_closed_form(2000.0, 3160.0);
}

#[test]
fn linear_rig_matches_the_frequency_response_in_counter_rotation() {
    check_against_closed_form(1500.0, -2600.0);
}
