//! The SVG plots: each kind parses as XML and carries its title, axis titles and labels; the
//! refusals name what is missing; large records stay small pictures.

use std::collections::BTreeMap;
use std::sync::atomic::AtomicBool;

use rotordiag::model::preset;
use rotordiag::plot::{
    AmplitudeScale, CascadeStyle, PlotError, PlotKind, PlotOptions, plot_cascade, plot_simulation,
    tick, waveform_svg,
};
use rotordiag::simulation::{
    CascadeRequest, CascadeResult, Channel, Direction, Progress, SimulationRequest,
    SimulationResult, SolverSettings, SpeedSweep, Start, cascade, simulate,
};

/// The text of every `<text>` element, trimmed.
fn texts(svg: &str) -> Vec<String> {
    let document = roxmltree::Document::parse(svg).expect("the SVG is XML");
    assert_eq!(document.root_element().tag_name().name(), "svg");
    document
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text())
        .map(|t| t.trim().to_owned())
        .collect()
}

fn has(texts: &[String], wanted: &str) -> bool {
    texts.iter().any(|t| t.starts_with(wanted))
}

fn channels() -> Vec<Channel> {
    [Direction::X, Direction::Y]
        .map(|direction| Channel { node: 7, direction })
        .to_vec()
}

fn simulation() -> SimulationResult {
    let mut request = SimulationRequest::at_speeds(BTreeMap::from([
        ("lp".to_owned(), 2000.0),
        ("hp".to_owned(), 3160.0),
    ]));
    request.transient_time = 1.0;
    request.record_time = 1.0;
    request.channels = channels();
    request.include_waveforms = true;
    let cancel = AtomicBool::new(false);
    simulate(
        &preset("dual-rotor-rig").unwrap(),
        &request,
        Progress {
            report: &mut |_| {},
            cancel: &cancel,
        },
    )
    .unwrap()
}

fn sweep() -> CascadeResult {
    let request = CascadeRequest {
        speeds: SpeedSweep::Range {
            lp_rpm_start: 1600.0,
            lp_rpm_stop: 2400.0,
            steps: 5,
            speed_ratio: 1.58,
        },
        transient_time: 0.5,
        record_time: 0.5,
        sample_rate_hz: 5000.0,
        max_frequency_hz: 250.0,
        channels: channels(),
        start: Start::StaticEquilibrium,
        solver: SolverSettings::default(),
    };
    let cancel = AtomicBool::new(false);
    cascade(
        &preset("dual-rotor-rig").unwrap(),
        &request,
        2,
        Progress {
            report: &mut |_| {},
            cancel: &cancel,
        },
    )
    .unwrap()
}

#[test]
fn every_plot_of_a_simulation_names_its_axes_and_lines() {
    let result = simulation();
    let system = preset("dual-rotor-rig").unwrap();
    let draw = |kind, options: &PlotOptions| {
        texts(&plot_simulation(&result, Some(&system), kind, options).unwrap())
    };
    let y7 = PlotOptions {
        channel: Some(Channel {
            node: 7,
            direction: Direction::Y,
        }),
        ..PlotOptions::default()
    };
    for scale in [AmplitudeScale::Linear, AmplitudeScale::Log] {
        let spectrum = draw(
            PlotKind::Spectrum,
            &PlotOptions {
                scale,
                ..y7.clone()
            },
        );
        for wanted in [
            "Spectrum, node 7 y",
            "Frequency (Hz)",
            "Amplitude (µm)",
            "N1",
            "N2",
            "N2-N1",
            "N1+N2",
            "mixed m·N1 + n·N2 (rub evidence)",
        ] {
            assert!(
                has(&spectrum, wanted),
                "{scale:?}: {wanted} in {spectrum:?}"
            );
        }
    }
    let orbit = draw(PlotKind::Orbit, &PlotOptions::default());
    for wanted in [
        "Orbit, node 7",
        "x, horizontal (µm)",
        "y, vertical (µm)",
        "rub clearance δ = 70 µm",
    ] {
        assert!(has(&orbit, wanted), "{wanted} in {orbit:?}");
    }
    let waveform = draw(PlotKind::Waveform, &y7);
    for wanted in ["Waveform, node 7 y", "Time (s)", "Displacement (µm)"] {
        assert!(has(&waveform, wanted), "{wanted} in {waveform:?}");
    }
    // A cascade's kinds are not drawn from a simulation.
    assert!(matches!(
        plot_simulation(&result, None, PlotKind::Cascade, &PlotOptions::default()),
        Err(PlotError::WrongResult { .. })
    ));
    let missing = PlotOptions {
        channel: Some(Channel {
            node: 5,
            direction: Direction::Y,
        }),
        ..PlotOptions::default()
    };
    let error = plot_simulation(&result, None, PlotKind::Spectrum, &missing).unwrap_err();
    assert_eq!(error.field(), "channel");
    assert!(error.to_string().contains("7x, 7y"), "{error}");
}

#[test]
fn a_simulation_without_samples_draws_stems_but_no_orbit() {
    let mut result = simulation();
    for channel in &mut result.channels {
        channel.samples = None;
    }
    let spectrum = texts(
        &plot_simulation(&result, None, PlotKind::Spectrum, &PlotOptions::default()).unwrap(),
    );
    assert!(has(&spectrum, "N1"));
    for kind in [PlotKind::Orbit, PlotKind::Waveform] {
        let error = plot_simulation(&result, None, kind, &PlotOptions::default()).unwrap_err();
        assert!(matches!(error, PlotError::NoWaveforms { .. }), "{error}");
        assert!(error.to_string().contains("include_waveforms"));
    }
}

#[test]
fn every_plot_of_a_cascade_names_its_axes_and_order_lines() {
    let result = sweep();
    let draw = |kind, options: &PlotOptions| texts(&plot_cascade(&result, kind, options).unwrap());
    for style in [CascadeStyle::Waterfall, CascadeStyle::Heatmap] {
        for scale in [AmplitudeScale::Linear, AmplitudeScale::Log] {
            let cascade = draw(
                PlotKind::Cascade,
                &PlotOptions {
                    style,
                    scale,
                    ..PlotOptions::default()
                },
            );
            for wanted in [
                "Spectrum cascade, node 7 x",
                "Frequency (Hz)",
                "Speed of rotor lp, N1 (rpm)",
                "N1",
                "N2",
                "N2-N1",
            ] {
                assert!(has(&cascade, wanted), "{style:?}: {wanted} in {cascade:?}");
            }
        }
    }
    let tracks = draw(
        PlotKind::Tracks,
        &PlotOptions {
            channel: Some(Channel {
                node: 7,
                direction: Direction::Y,
            }),
            ..PlotOptions::default()
        },
    );
    for wanted in [
        "Tracked lines against speed, node 7 y",
        "Speed of rotor lp, N1 (rpm)",
        "Amplitude of the labelled peak (µm)",
        "N1",
        "N2",
        "N2-N1",
    ] {
        assert!(has(&tracks, wanted), "{wanted} in {tracks:?}");
    }
    let spectrum = draw(
        PlotKind::Spectrum,
        &PlotOptions {
            point: Some(4),
            ..PlotOptions::default()
        },
    );
    assert!(
        has(&spectrum, "Spectrum, node 7 x, lp 2400 rpm, hp 3792 rpm"),
        "{spectrum:?}"
    );
    let error = plot_cascade(
        &result,
        PlotKind::Spectrum,
        &PlotOptions {
            point: Some(5),
            ..PlotOptions::default()
        },
    )
    .unwrap_err();
    assert_eq!(error.field(), "point");
    assert!(matches!(
        plot_cascade(&result, PlotKind::Orbit, &PlotOptions::default()),
        Err(PlotError::WrongResult { .. })
    ));
}

#[test]
fn a_long_record_is_thinned_to_a_picture_of_bounded_size() {
    // A million samples of a 50 Hz sine: the drawing keeps each bucket's extremes.
    let samples: Vec<f64> = (0..1_000_000)
        .map(|k| 1e-5 * (std::f64::consts::TAU * 50.0 * k as f64 / 1e5).sin())
        .collect();
    let svg = waveform_svg("Waveform", &samples, 1e5, 0.0).unwrap();
    assert!(svg.len() < 200_000, "{} bytes", svg.len());
    texts(&svg);
}

#[test]
fn plot_kinds_and_options_parse_and_refuse_by_name() {
    for kind in PlotKind::ALL {
        assert_eq!(kind.as_str().parse::<PlotKind>().unwrap(), kind);
    }
    assert_eq!("bode".parse::<PlotKind>().unwrap_err().field(), "kind");
    assert_eq!(
        "cubic".parse::<AmplitudeScale>().unwrap_err().field(),
        "scale"
    );
    assert_eq!("3d".parse::<CascadeStyle>().unwrap_err().field(), "style");
}

#[test]
fn a_roc_plot_names_its_axes_and_curves() {
    let curves = [
        rotordiag::plot::RocCurve {
            name: "node 7 (y)".to_owned(),
            points: vec![(0.0, 0.0), (0.0, 0.7), (0.1, 0.9), (1.0, 1.0)],
        },
        rotordiag::plot::RocCurve {
            name: "node 5 (y)".to_owned(),
            points: vec![(0.0, 0.0), (0.2, 0.6), (1.0, 1.0)],
        },
    ];
    let svg = rotordiag::plot::roc_svg(&curves).unwrap();
    let texts = texts(&svg);
    for wanted in [
        "False-alarm rate",
        "Detection rate",
        "node 7 (y)",
        "node 5 (y)",
    ] {
        assert!(has(&texts, wanted), "{wanted} not in {texts:?}");
    }
}

#[test]
fn ticks_read_as_numbers() {
    assert_eq!(tick(0.0), "0");
    assert_eq!(tick(25.0), "25");
    assert_eq!(tick(0.30000000000000004), "0.3");
    assert_eq!(tick(1.5e-5), "1.5e-5");
    assert_eq!(tick(1e-6), "1e-6");
    assert_eq!(tick(2.25e5), "2.25e5");
}
