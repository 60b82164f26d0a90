//! Unit tests of the figures.

use super::*;

fn fig() -> Figure {
    Figure::stacked(
        "test",
        "time (s)",
        vec![Panel::lines(
            "y (1)",
            vec![
                Series::new("a", vec![0.0, 1.0, 2.0], vec![0.0, 1.0, 0.0], Style::Line),
                Series::new("b", vec![0.0, 1.0, 2.0], vec![1.0, 0.0, 1.0], Style::Dashed),
            ],
        )],
    )
}

#[test]
fn png_is_a_png_with_dark_pixels() {
    let png_bytes = fig().to_png(Path::new("t.png")).unwrap();
    assert_eq!(&png_bytes[..8], b"\x89PNG\r\n\x1a\n");
    let dec = png::Decoder::new(std::io::Cursor::new(&png_bytes));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), fig().size());
    let px = &buf[..info.buffer_size()];
    // Not blank: text and axes are black-ish, lines coloured.
    let dark = px.chunks(3).filter(|p| p.iter().all(|&c| c < 80)).count();
    let blue = px
        .chunks(3)
        .filter(|p| p[0] < 60 && p[1] > 100 && p[2] > 160)
        .count();
    assert!(dark > 1000, "{dark} dark pixels");
    assert!(blue > 500, "{blue} blue pixels");
}

#[test]
fn svg_has_text_and_paths() {
    let svg = fig().to_svg(Path::new("t.svg")).unwrap();
    assert!(svg.starts_with("<svg"));
    assert!(svg.contains("test\n</text>") && svg.contains("time (s)\n</text>"));
    assert!(svg.matches("<polyline").count() >= 2, "{svg}");
}

#[test]
fn empty_or_unknown_is_an_error() {
    let mut f = fig();
    f.panels.clear();
    assert!(f.to_svg(Path::new("x.svg")).is_err());
    let e = fig().save(Path::new("x.jpg")).unwrap_err().to_string();
    assert!(e.contains(".png or .svg"), "{e}");
}

#[test]
fn grid_rows_follow_columns_spans_and_breaks() {
    let p = |span: usize, new_row: bool| Panel {
        span,
        new_row,
        ..Panel::default()
    };
    let panels = [
        p(1, false),
        p(1, false),
        p(2, false),
        p(1, true),
        p(3, false),
    ];
    let rows = layout(&panels, 3);
    assert_eq!(
        rows,
        vec![
            vec![(0, 0, 1), (1, 1, 1)],
            vec![(2, 0, 2)],
            vec![(3, 0, 1)],
            vec![(4, 0, 3)]
        ]
    );
    // One column: stacked, spans clamped.
    assert_eq!(
        layout(&panels[..2], 1),
        vec![vec![(0, 0, 1)], vec![(1, 0, 1)]]
    );
}

#[test]
fn a_gap_breaks_a_line() {
    let s = Series::new(
        "a",
        vec![0.0, 1.0, 2.0, 3.0, 4.0],
        vec![1.0, 2.0, f64::NAN, 3.0, 4.0],
        Style::Line,
    );
    assert_eq!(
        segments(&s),
        vec![vec![(0.0, 1.0), (1.0, 2.0)], vec![(3.0, 3.0), (4.0, 4.0)]]
    );
}

#[test]
fn the_legend_goes_where_no_point_is() {
    // A rising line: the upper left and lower right corners are free; upper right
    // is taken.
    let x: Vec<f64> = (0..=100).map(f64::from).collect();
    let rising = Panel::lines(
        "y",
        vec![Series::new("a", x.clone(), x.clone(), Style::Line)],
    );
    let c = free_corner(&rising, (0.0, 100.0), (0.0, 100.0), (0.2, 0.2));
    assert!(matches!(c, Some(SeriesLabelPosition::UpperLeft)), "{c:?}");
    // Lines through every corner: none is free.
    let falling: Vec<f64> = x.iter().map(|v| 100.0 - v).collect();
    let both = Panel::lines(
        "y",
        vec![
            Series::new("a", x.clone(), x.clone(), Style::Line),
            Series::new("b", x.clone(), falling, Style::Line),
        ],
    );
    assert!(free_corner(&both, (0.0, 100.0), (0.0, 100.0), (0.2, 0.2)).is_none());
    // No free corner: the upper corner that needs less room is chosen, with just
    // that room. A line sinking from 100 (left) to 80 (right) and a flat one at 10
    // (in both lower corners): the box, 0.24 wide and 0.26 tall with its margins, must
    // clear 0.848 (the sinking line at x = 76) under the upper right corner, 1.0 under the
    // upper left.
    let sinking: Vec<f64> = x.iter().map(|v| 100.0 - 0.2 * v).collect();
    let two = Panel::lines(
        "y",
        vec![
            Series::new("a", x.clone(), sinking, Style::Line),
            Series::new("b", x.clone(), vec![10.0; x.len()], Style::Line),
        ],
    );
    assert!(free_corner(&two, (0.0, 100.0), (0.0, 100.0), (0.2, 0.2)).is_none());
    let (pos, room) = headroom(&two, (0.0, 100.0), (0.0, 100.0), (0.2, 0.2)).unwrap();
    assert_eq!(pos, SeriesLabelPosition::UpperRight);
    assert!((room - (0.848 / 0.74 - 1.0)).abs() < 1e-12, "{room}");
    // Too tall a box: no headroom helps.
    assert!(headroom(&two, (0.0, 100.0), (0.0, 100.0), (0.2, 0.85)).is_none());
}

#[test]
fn ticks_and_short_numbers() {
    assert_eq!(tick(50.0), "50");
    assert_eq!(tick(0.25), "0.25");
    assert_eq!(tick(-1.5), "-1.5");
    assert_eq!(short(0.72188), "0.7219");
    assert_eq!(short(45.3312), "45.33");
    assert_eq!(short(0.0), "0");
    assert_eq!(short(1.5e-5), "1.500e-5");
}

#[test]
fn bars_tables_and_keys_draw() {
    let mut f = Figure {
        title: "grid".into(),
        x_label: "time (s)".into(),
        panels: vec![
            Panel::table(
                "t",
                vec![vec!["a".into(), "b".into()], vec!["1".into(), "2".into()]],
            ),
            Panel {
                y_label: "v (1)".into(),
                bars: Some(Bars {
                    categories: vec!["first".into(), "second".into()],
                    groups: vec![
                        ("g1".into(), vec![0.5, 1.0]),
                        ("g2".into(), vec![0.25, 0.75]),
                    ],
                }),
                ..Default::default()
            },
            Panel::key("key", fig().panels[0].series.clone()),
        ],
        columns: 3,
    };
    let svg = f.to_svg(Path::new("g.svg")).unwrap();
    for text in ["first", "second", "g1", "0.75", "key"] {
        assert!(svg.contains(&format!("{text}\n</text>")), "{text}");
    }
    assert_eq!(f.size().0, 1200);
    f.panels[1].bars.as_mut().unwrap().groups[0].1.pop();
    let e = f.to_svg(Path::new("g.svg")).unwrap_err().to_string();
    assert!(e.contains("bars 'g1': 1 values, 2 categories"), "{e}");
}
