//! A rub limiter the node never reaches changes nothing: the run is the run without it, step
//! for step, and says so (`first_contact_time` is null). A population relies on this to take a
//! rubbing rig's untouched run as its healthy run.

use rotordiag::simulation::{Channel, Direction, SimulationRequest, Start};

use super::{paper_speeds, rig, run};

fn request() -> SimulationRequest {
    SimulationRequest {
        transient_time: 0.5,
        record_time: 0.5,
        start: Start::StaticEquilibrium,
        include_waveforms: true,
        channels: [5, 7]
            .map(|node| Channel {
                node,
                direction: Direction::Y,
            })
            .to_vec(),
        ..SimulationRequest::at_speeds(paper_speeds())
    }
}

#[test]
fn a_limiter_never_touched_leaves_the_run_as_it_is_without_one() {
    // The free orbit at node 7 reaches about 81 µm (docs/model.md §4): 200 µm is never touched.
    let mut far = rig();
    far.rubs[0].clearance = 200e-6;
    let mut without = rig();
    without.rubs.clear();
    let (with_far, bare) = (run(&far, &request()), run(&without, &request()));

    assert_eq!(with_far.rub[0].first_contact_time, None);
    assert_eq!(with_far.rub[0].impacts, 0);
    assert_eq!(with_far.solver.rhs_evaluations, bare.solver.rhs_evaluations);
    for (a, b) in with_far.channels.iter().zip(&bare.channels) {
        assert_eq!(a.samples, b.samples, "node {} differs", a.node);
    }
}

#[test]
fn the_first_contact_is_dated_from_the_start_transient_included() {
    let result = run(&rig(), &request());
    let rub = &result.rub[0];
    let first = rub
        .first_contact_time
        .expect("the preset's limiter is touched");
    // From the static equilibrium the orbit grows to the 70 µm clearance within the first
    // revolutions; the contact must fall inside the run, and before the record's first impact.
    assert!(first > 0.0 && first < 1.0, "first contact at {first} s");
    assert!(rub.impacts > 0, "{rub:?}");
}
