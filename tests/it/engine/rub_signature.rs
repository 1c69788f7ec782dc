//! The rub signature of docs/model.md §4 at the paper's point: with the limiter at δ = 70 µm node 7
//! rubs partially (a few hundred impacts in 4 s, in contact about a quarter of the time) and
//! N2 − N1 at node 7 (y) grows at least fivefold against the machine without a limiter.

use rotordiag::simulation::{Channel, Direction, SimulationRequest};

use super::{line_amplitude, paper_speeds, rig, run};

#[test]
fn the_limiter_multiplies_the_mixed_lines_at_node_7() {
    let mut request = SimulationRequest::at_speeds(paper_speeds());
    request.channels = vec![Channel {
        node: 7,
        direction: Direction::Y,
    }];
    let rubbing = run(&rig(), &request);
    let mut healthy_system = rig();
    healthy_system.rubs.clear();
    let healthy = run(&healthy_system, &request);

    assert!(healthy.rub.is_empty());
    let rub = &rubbing.rub[0];
    assert_eq!(rub.node, 7);
    // The 2 s record is half of docs/model.md's 4 s: "a few hundred" there is 50 to 250 here.
    assert!((50..=250).contains(&rub.impacts), "{rub:?}");
    assert!((0.15..=0.35).contains(&rub.contact_fraction), "{rub:?}");
    // docs/model.md gives the peak force only as "of order 200 N"; this engine finds about 45 N,
    // which the RK4 reference reproduces. Order of magnitude only, then.
    assert!((20.0..=2000.0).contains(&rub.max_normal_force), "{rub:?}");

    let difference = (3160.0 - 2000.0) / 60.0;
    let with_rub = line_amplitude(&rubbing, 0, difference, 0.2);
    let without = line_amplitude(&healthy, 0, difference, 0.2);
    assert!(
        with_rub >= 5.0 * without,
        "N2-N1 at node 7 y: {with_rub:e} m with rub, {without:e} m without"
    );
}

#[test]
fn node_7_hangs_below_the_axis_and_its_free_orbit_reaches_the_clearance() {
    let mut system = rig();
    system.rubs.clear();
    let mut request = SimulationRequest::at_speeds(paper_speeds());
    request.channels = [Direction::X, Direction::Y]
        .map(|direction| Channel { node: 7, direction })
        .to_vec();
    request.include_waveforms = true;
    let result = run(&system, &request);
    let x = result.channels[0].samples.as_ref().unwrap();
    let y = result.channels[1].samples.as_ref().unwrap();
    let sag = y.iter().sum::<f64>() / y.len() as f64;
    let radius: Vec<f64> = x.iter().zip(y).map(|(a, b)| a.hypot(*b)).collect();
    let (r_min, r_max) = radius.iter().fold((f64::INFINITY, 0.0_f64), |(lo, hi), r| {
        (lo.min(*r), hi.max(*r))
    });
    // docs/model.md §4: sag about 52 µm, radius between about 21 and 81 µm.
    assert!((-56e-6..=-48e-6).contains(&sag), "sag {sag:e} m");
    assert!((18e-6..=24e-6).contains(&r_min), "r_min {r_min:e} m");
    assert!((77e-6..=85e-6).contains(&r_max), "r_max {r_max:e} m");
}
