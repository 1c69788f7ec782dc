use rotordiag::signal::{
    BearingLine, LineKind, Peak, ShaftSpeeds, combination_kind, combination_label, label_peaks,
};

#[test]
fn labels_read_as_the_papers_tables() {
    let cases = [
        ((1, 0), "N1"),
        ((0, 1), "N2"),
        ((2, 0), "2N1"),
        ((-1, 1), "N2-N1"),
        ((2, -1), "2N1-N2"),
        ((1, 1), "N1+N2"),
        ((-2, 2), "2N2-2N1"),
        ((3, -1), "3N1-N2"),
        ((1, 2), "N1+2N2"),
    ];
    for ((m, n), text) in cases {
        assert_eq!(combination_label(m, n), text);
    }
    assert_eq!(combination_kind(0, 3), LineKind::Harmonic);
    assert_eq!(combination_kind(-1, 1), LineKind::Mixed);
    assert_eq!(combination_kind(0, 1), LineKind::Fundamental);
}

#[test]
fn the_lowest_order_wins_and_bearing_lines_are_recognised() {
    let speeds = ShaftSpeeds {
        n1_hz: 10.0,
        n2_hz: 15.0,
        uncertainty_hz: [0.0, 0.0],
    };
    let bearings = [BearingLine {
        bearing: "B1".into(),
        vc_hz: 38.56,
    }];
    let peaks = [30.0, 38.6, 48.5, 8.6].map(|frequency_hz| Peak {
        frequency_hz,
        amplitude: 1.0,
    });
    let labelled = label_peaks(&peaks, &speeds, 0.25, &bearings, 4);
    // 30 Hz is 3N1 and 2N2: the lower order, 2N2, wins.
    assert_eq!((labelled[0].m, labelled[0].n), (Some(0), Some(2)));
    assert_eq!(labelled[1].label, "VC(B1)");
    assert_eq!(labelled[1].kind, LineKind::Bearing);
    assert_eq!(labelled[2].label, "VC(B1)+N1");
    assert_eq!(labelled[3].kind, LineKind::Unmatched);
    assert_eq!(labelled[3].label, "");
}

#[test]
fn half_orders_are_labelled_only_off_the_integer_grid() {
    let speeds = ShaftSpeeds {
        n1_hz: 10.0,
        n2_hz: 15.0,
        uncertainty_hz: [0.0, 0.0],
    };
    // N2/2, N1 + N2/2, and 10 Hz: both N1 and (2N2 − N1)/2, where the integer label wins.
    let peaks = [7.5, 17.5, 10.0].map(|frequency_hz| Peak {
        frequency_hz,
        amplitude: 1.0,
    });
    let labelled = label_peaks(&peaks, &speeds, 0.25, &[], 4);
    assert_eq!(labelled[0].label, "N2/2");
    assert_eq!(labelled[0].kind, LineKind::HalfOrder);
    assert_eq!(
        (labelled[0].m, labelled[0].n, labelled[0].order_denominator),
        (Some(0), Some(1), Some(2))
    );
    assert_eq!(labelled[1].label, "(2N1+N2)/2");
    assert_eq!(labelled[2].label, "N1");
    assert_eq!(labelled[2].order_denominator, None);
}

#[test]
fn a_label_goes_to_one_peak_the_nearest() {
    // The paper's speeds read off coarse bins: 4N1 − N2 = 80.53 Hz, with a tolerance of
    // several hertz. Two peaks 3 Hz apart both fall within it.
    let speeds = ShaftSpeeds {
        n1_hz: 33.33,
        n2_hz: 52.8,
        uncertainty_hz: [0.5, 0.5],
    };
    let peaks = [79.9, 82.9].map(|frequency_hz| Peak {
        frequency_hz,
        amplitude: 1.0,
    });
    let labelled = label_peaks(&peaks, &speeds, 0.5, &[], 4);
    assert_eq!(labelled[0].label, "4N1-N2", "{labelled:?}");
    assert_ne!(labelled[1].label, "4N1-N2", "{labelled:?}");
    // Whatever the far one took instead, no label is held twice.
    let mut labels: Vec<&str> = labelled.iter().map(|p| p.label.as_str()).collect();
    labels.retain(|l| !l.is_empty());
    let count = labels.len();
    labels.sort_unstable();
    labels.dedup();
    assert_eq!(labels.len(), count, "{labelled:?}");
}
