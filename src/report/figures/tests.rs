//! Tests of the figures: colour map, projection, sensor grids, both formats'
//! determinism, layout limits and the sample pictures.

use super::*;

/// Decode a PNG and return (width, height, RGB bytes).
fn decode(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
    let dec = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    assert_eq!(info.color_type, png::ColorType::Rgb);
    (info.width, info.height, buf)
}

/// A hemisphere cup of radius `r` (mm), triangulated in rings.
fn hemisphere(r: f64, rings: usize, segs: usize) -> (Vec<[f64; 3]>, Vec<[usize; 3]>) {
    let mut pts = vec![[0.0, 0.0, r]];
    for i in 1..=rings {
        let th = std::f64::consts::FRAC_PI_2 * i as f64 / rings as f64;
        for j in 0..segs {
            let ph = std::f64::consts::TAU * j as f64 / segs as f64;
            pts.push([
                r * th.sin() * ph.cos(),
                r * th.sin() * ph.sin(),
                r * th.cos(),
            ]);
        }
    }
    let mut tris = Vec::new();
    for j in 0..segs {
        tris.push([0, 1 + j, 1 + (j + 1) % segs]);
    }
    for i in 1..rings {
        let a = 1 + (i - 1) * segs;
        let b = 1 + i * segs;
        for j in 0..segs {
            let j1 = (j + 1) % segs;
            tris.push([a + j, b + j, b + j1]);
            tris.push([a + j, b + j1, a + j1]);
        }
    }
    (pts, tris)
}

/// Hertz-like pressure spot: p0 sqrt(1 - (d/a)²) around `spot`.
fn hertz(pts: &[[f64; 3]], spot: [f64; 3], a: f64, p0: f64) -> Vec<f64> {
    let n = normalize(spot).unwrap();
    pts.iter()
        .map(|&p| {
            let u = normalize(p).unwrap();
            let d = dot(u, n).clamp(-1.0, 1.0).acos() * dot(p, p).sqrt();
            let q = 1.0 - (d / a).powi(2);
            if q > 0.0 { p0 * q.sqrt() } else { 0.0 }
        })
        .collect()
}

fn cup_panel(title: &str, spot: [f64; 3], a: f64, p0: f64) -> MapPanel {
    let (pts, tris) = hemisphere(25.0, 48, 144);
    let vals = hertz(&pts, spot, a, p0);
    let uv = project_cup(&pts, [0.0; 3], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]);
    MapPanel {
        title: title.into(),
        triangles: tris.iter().map(|t| t.map(|i| uv[i])).collect(),
        values: tris.iter().map(|t| t.map(|i| vals[i])).collect(),
    }
}

fn sample_maps() -> MapFigure {
    let rows: Vec<String> = ["SSM", "Model 1", "Model 2", "Model 3", "Model 4", "Model 5"]
        .map(String::from)
        .to_vec();
    let cols: Vec<String> = ["walking", "stair_down", "stair_up"]
        .map(String::from)
        .to_vec();
    let mut panels = Vec::new();
    for (i, _) in rows.iter().enumerate() {
        for (j, _) in cols.iter().enumerate() {
            if i == 4 && j == 2 {
                panels.push(None);
                continue;
            }
            let phi = 0.6 + 0.5 * j as f64 + 0.1 * i as f64;
            let spot = [phi.cos() * 0.6, phi.sin() * 0.6, 0.8];
            let p0 = 4.0 + 1.5 * j as f64 + 0.4 * i as f64;
            panels.push(Some(cup_panel(
                &format!("peak {p0:.1} MPa"),
                spot,
                9.0 + i as f64,
                p0,
            )));
        }
    }
    MapFigure {
        rows,
        cols,
        panels,
        unit: "MPa".into(),
        vmax: None,
        title: "Acetabular contact pressure".into(),
    }
}

fn sample_bars() -> BarChart {
    let series: Vec<String> = ["SSM", "Model 1", "Model 2", "Model 3", "Model 4", "Model 5"]
        .map(String::from)
        .to_vec();
    let groups: Vec<String> = ["walking", "stair_down", "stair_up"]
        .map(String::from)
        .to_vec();
    let values = (0..6)
        .map(|s| {
            (0..3)
                .map(|g| (s != 4 || g != 2).then_some(5.0 + g as f64 * 1.3 + s as f64 * 0.7))
                .collect()
        })
        .collect();
    let reference = (0..6)
        .map(|s| {
            (0..3)
                .map(|g| (s < 3).then_some(5.4 + g as f64 * 1.1 + s as f64 * 0.5))
                .collect()
        })
        .collect();
    BarChart {
        title: "Peak contact pressure".into(),
        y_label: "Peak pressure (MPa)".into(),
        groups,
        series,
        values,
        reference,
    }
}

fn sample_sensor() -> MapFigure {
    let (rows, cols) = (26, 22);
    let mut vals = Vec::new();
    for i in 0..rows {
        for j in 0..cols {
            let (x, y) = (j as f64 - 5.5, i as f64 - 13.0);
            let (x2, y2) = (j as f64 - 16.0, i as f64 - 12.0);
            let a = (1.0 - (x * x + y * y) / 20.0).max(0.0).sqrt() * 3.2;
            let b = (1.0 - (x2 * x2 + y2 * y2) / 14.0).max(0.0).sqrt() * 2.4;
            vals.push(a + b);
        }
    }
    MapFigure {
        rows: vec!["knee".into()],
        cols: vec!["tibial plateau".into()],
        panels: vec![Some(grid_panel(
            "26 × 22 sensels, 1.3 mm",
            rows,
            cols,
            1.3,
            &vals,
            [0.0, 0.0],
        ))],
        unit: "MPa".into(),
        vmax: Some(4.0),
        title: "Sensor map".into(),
    }
}

#[test]
fn viridis_ends_and_threshold() {
    assert_eq!(viridis(0.0), VIRIDIS[0]);
    assert_eq!(viridis(1.0), VIRIDIS[8]);
    assert_eq!(viridis(2.0), VIRIDIS[8]);
    assert_eq!(viridis(f64::NAN), VIRIDIS[0]);
    assert_eq!(pressure_color(0.0, 5.0), NO_CONTACT);
    assert_eq!(pressure_color(0.001, 5.0), NO_CONTACT);
    assert_eq!(pressure_color(5.0, 5.0), VIRIDIS[8]);
    assert_eq!(pressure_color(f64::NAN, 5.0), NO_CONTACT);
    assert_eq!(pressure_color(1.0, 0.0), NO_CONTACT);
}

#[test]
fn tick_labels_and_formats() {
    assert_eq!(step_decimals(2.0), 0);
    assert_eq!(step_decimals(0.25), 2);
    assert_eq!(step_decimals(0.5), 1);
    assert_eq!(tick_label(-0.0, 1), "0.0");
    assert_eq!(tick_label(-1.5, 1), "\u{2212}1.5");
    assert_eq!(tick_label(2.0, 0), "2");
    let axis = Axis::new(0.0, 2.0, vec![0.5, 1.5], vec!["a".into(), "b".into()]);
    assert_eq!(axis.format_ext(&1.5), "b");
    assert_eq!(axis.format_ext(&1.0), "");
    assert_eq!(Format::of(Path::new("x/fig.PNG")).unwrap(), Format::Png);
    assert_eq!(Format::of(Path::new("fig.svg")).unwrap(), Format::Svg);
    assert!(matches!(
        Format::of(Path::new("fig.pdf")),
        Err(FigureError::Format(_))
    ));
    assert!(render_maps(&sample_sensor(), Path::new("/nonexistent/fig.jpg")).is_err());
}

/// The SVG holds the text as text, the axes as vectors and each map
/// interior as one embedded PNG; it is as deterministic as the PNG.
#[test]
fn svg_figures_are_text_vectors_and_embedded_maps() {
    let fig = sample_maps();
    let svg = String::from_utf8(encode_maps(&fig, Format::Svg).unwrap()).unwrap();
    assert_eq!(
        svg,
        String::from_utf8(encode_maps(&fig, Format::Svg).unwrap()).unwrap()
    );
    assert!(svg.starts_with("<svg"), "{:.80}", svg);
    assert!(svg.trim_end().ends_with("</svg>"));
    for text in [
        "Acetabular contact pressure",
        "stair_down",
        "Model 3",
        "not computed",
        "no contact",
        "Contact pressure (MPa)",
    ] {
        assert!(svg.contains(&format!("\n{text}\n")), "{text}");
    }
    // 17 drawn panels, one picture each
    assert_eq!(svg.matches("data:image/png;base64,").count(), 17);
    let bars = String::from_utf8(encode_bars(&sample_bars(), Format::Svg).unwrap()).unwrap();
    assert!(bars.contains("\npublished value\n") && bars.contains("\nn/c\n"));
    assert!(!bars.contains("data:image/png"), "bars are vectors only");
}

#[test]
fn project_cup_is_equal_area_lambert() {
    let r = 20.0;
    let pts = [
        [0.0, 0.0, r],  // pole
        [r, 0.0, 0.0],  // rim on the reference direction
        [0.0, r, 0.0],  // rim, 90° around
        [0.0, 0.0, -r], // antipode
        [0.0, 0.0, 0.0],
    ];
    let uv = project_cup(&pts, [0.0; 3], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]);
    let close = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]) < 1e-9;
    assert!(close(uv[0], [0.0, 0.0]));
    let rim = r * 2f64.sqrt();
    assert!(close(uv[1], [rim, 0.0]));
    // Viewed along +z from the centre: y = x × axis = -y_world.
    assert!(close(uv[2], [0.0, -rim]));
    assert!(close(uv[3], [2.0 * r, 0.0]));
    assert!(close(uv[4], [0.0, 0.0]));
    // Shifted centre, tilted axis, reference not perpendicular.
    let c = [1.0, 2.0, 3.0];
    let uv = project_cup(&[[1.0, 2.0, 3.0 + r]], c, [0.0, 0.0, 2.0], [1.0, 0.0, 5.0]);
    assert!(close(uv[0], [0.0, 0.0]));
    // Degenerate axis/reference do not panic.
    let uv = project_cup(&pts, [0.0; 3], [0.0; 3], [0.0, 0.0, 1.0]);
    assert_eq!(uv.len(), pts.len());
    assert!(uv.iter().flatten().all(|v| v.is_finite()));
}

#[test]
fn project_cup_preserves_area() {
    // The projected hemisphere mesh covers area 2πr² (= disc of √2 r).
    let (pts, tris) = hemisphere(10.0, 40, 160);
    let uv = project_cup(&pts, [0.0; 3], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]);
    let area: f64 = tris
        .iter()
        .map(|t| {
            let (a, b, c) = (uv[t[0]], uv[t[1]], uv[t[2]]);
            ((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])).abs() / 2.0
        })
        .sum();
    let want = std::f64::consts::TAU * 100.0;
    assert!((area - want).abs() / want < 0.01, "{area} vs {want}");
}

#[test]
fn grid_panel_two_flat_triangles_per_sensel() {
    let p = grid_panel("g", 2, 3, 0.5, &[1.0, 2.0, 3.0, 4.0, 5.0], [1.0, -1.0]);
    assert_eq!(p.triangles.len(), 12);
    assert_eq!(p.values.len(), 12);
    assert_eq!(p.values[2], [2.0; 3]);
    assert!(p.values[11].iter().all(|v| v.is_nan()));
    // Sensel (1, 2): x in [2.0, 2.5], y in [-0.5, 0.0].
    assert_eq!(p.triangles[10][0], [2.0, -0.5]);
    assert_eq!(p.triangles[10][2], [2.5, 0.0]);
    let empty = grid_panel("e", 0, 0, 1.0, &[], [0.0, 0.0]);
    assert!(empty.triangles.is_empty());
}

#[test]
fn maps_render_deterministically_and_atomically() {
    let fig = sample_maps();
    let a = encode_maps(&fig, Format::Png).unwrap();
    let b = encode_maps(&fig, Format::Png).unwrap();
    assert_eq!(a, b, "same figure must give identical bytes");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sub/maps.png");
    render_maps(&fig, &path).unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), a);
    let names: Vec<_> = std::fs::read_dir(path.parent().unwrap())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "no temporary file left: {names:?}");
    let (w, h, px) = decode(&a);
    assert!(w > 3 * 230 && h > 6 * 230);
    // Both the top and the low end of the colour map appear.
    let has = |c: Rgb| px.chunks(3).any(|p| p == c);
    assert!(has(NO_CONTACT));
    assert!(px.chunks(3).any(|p| p[0] > 200 && p[1] > 200 && p[2] < 80));
}

#[test]
fn maps_fixed_vmax_changes_colours() {
    let mut fig = sample_sensor();
    let a = encode_maps(&fig, Format::Png).unwrap();
    fig.vmax = Some(8.0);
    let b = encode_maps(&fig, Format::Png).unwrap();
    assert_ne!(a, b);
    fig.vmax = Some(0.0);
    assert!(matches!(
        encode_maps(&fig, Format::Png),
        Err(FigureError::Invalid(_))
    ));
    fig.vmax = Some(f64::NAN);
    assert!(matches!(
        encode_maps(&fig, Format::Png),
        Err(FigureError::Invalid(_))
    ));
}

#[test]
fn maps_empty_and_bad_shapes() {
    let empty = MapFigure {
        rows: vec![],
        cols: vec![],
        panels: vec![],
        unit: String::new(),
        vmax: None,
        title: String::new(),
    };
    let (w, h, _) = decode(&encode_maps(&empty, Format::Png).unwrap());
    assert!(w > 0 && h > 0);
    // A panel with no triangles, and one with NaN values and coordinates.
    let odd = MapFigure {
        rows: vec!["a".into()],
        cols: vec!["x".into(), "y".into()],
        panels: vec![
            Some(MapPanel {
                title: String::new(),
                triangles: vec![],
                values: vec![],
            }),
            Some(MapPanel {
                title: "nan".into(),
                triangles: vec![
                    [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]],
                    [[f64::NAN, 0.0], [1.0, 0.0], [0.0, 1.0]],
                ],
                values: vec![[f64::NAN, 1.0, 2.0], [1.0; 3]],
            }),
        ],
        unit: "MPa".into(),
        vmax: None,
        title: "odd".into(),
    };
    encode_maps(&odd, Format::Png).unwrap();
    let mut bad = odd.clone();
    bad.panels.pop();
    assert!(matches!(
        encode_maps(&bad, Format::Png),
        Err(FigureError::Invalid(_))
    ));
    let mut bad = odd;
    if let Some(Some(p)) = bad.panels.get_mut(1) {
        p.values.pop();
    }
    assert!(matches!(
        encode_maps(&bad, Format::Png),
        Err(FigureError::Invalid(_))
    ));
}

#[test]
fn long_titles_are_not_cut_off() {
    let title = "a long figure title that is much wider than a single map cell or a small chart";
    font_ready().unwrap();
    let title_w = text_size(title, TITLE_PX).0 as u32;
    let maps = MapFigure {
        rows: vec!["r".into()],
        cols: vec!["c".into()],
        panels: vec![None],
        unit: "MPa".into(),
        vmax: None,
        title: title.into(),
    };
    let bars = BarChart {
        title: title.into(),
        y_label: "y".into(),
        groups: vec!["g".into()],
        series: vec!["s".into()],
        values: vec![vec![Some(1.0)]],
        reference: Vec::new(),
    };
    for png in [
        encode_maps(&maps, Format::Png).unwrap(),
        encode_bars(&bars, Format::Png).unwrap(),
    ] {
        let (w, _, px) = decode(&png);
        assert!(w >= title_w + 32, "{w} px for a {title_w} px title");
        // the title band's outer 12 px columns stay white: nothing is clipped
        let band = text_size(title, TITLE_PX).1 + 16;
        for y in 0..band {
            for x in (0..12).chain(w as usize - 12..w as usize) {
                let i = 3 * (y * w as usize + x);
                assert_eq!(&px[i..i + 3], &[255, 255, 255], "ink at ({x}, {y})");
            }
        }
    }
    assert_eq!(title_centre(100, 400, 432), 216.0);
    assert_eq!(title_centre(300, 100, 1000), 300.0);
}

#[test]
fn bars_render_deterministically() {
    let chart = sample_bars();
    let a = encode_bars(&chart, Format::Png).unwrap();
    assert_eq!(a, encode_bars(&chart, Format::Png).unwrap());
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bars.png");
    render_bars(&chart, &path).unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), a);
    let (_, _, px) = decode(&a);
    for s in 0..6 {
        let col = bars::series_color(s);
        assert!(px.chunks(3).any(|p| p == col), "series {s} colour missing");
    }
    assert!(px.chunks(3).any(|p| p == [0, 0, 0]), "reference markers");
}

#[test]
fn bars_empty_negative_and_bad_shapes() {
    let empty = BarChart {
        title: String::new(),
        y_label: String::new(),
        groups: vec![],
        series: vec![],
        values: vec![],
        reference: vec![],
    };
    decode(&encode_bars(&empty, Format::Png).unwrap());
    let neg = BarChart {
        title: "change".into(),
        y_label: "Δ area (mm²)".into(),
        groups: vec!["walking".into()],
        series: vec!["a".into(), "b".into()],
        values: vec![vec![Some(-3.0)], vec![Some(f64::NAN)]],
        reference: vec![],
    };
    decode(&encode_bars(&neg, Format::Png).unwrap());
    let mut bad = neg.clone();
    bad.values[1].clear();
    assert!(matches!(
        encode_bars(&bad, Format::Png),
        Err(FigureError::Invalid(_))
    ));
    let mut bad = neg;
    bad.reference = vec![vec![None]];
    assert!(matches!(
        encode_bars(&bad, Format::Png),
        Err(FigureError::Invalid(_))
    ));
}

/// Full-size sample pictures; written to `$ARTHRO_FIGURE_SAMPLES` when
/// set (for looking at them), else to a temporary directory.
#[test]
fn sample_pictures() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = std::env::var_os("ARTHRO_FIGURE_SAMPLES")
        .map(PathBuf::from)
        .unwrap_or_else(|| tmp.path().to_path_buf());
    render_maps(&sample_maps(), &dir.join("maps_6x3.png")).unwrap();
    render_bars(&sample_bars(), &dir.join("bars_6x3.png")).unwrap();
    render_maps(&sample_sensor(), &dir.join("sensor_grid.png")).unwrap();
    render_maps(&sample_maps(), &dir.join("maps_6x3.svg")).unwrap();
    render_bars(&sample_bars(), &dir.join("bars_6x3.svg")).unwrap();
    // negative values, a zero line, "n/c" reading upwards in narrow bars
    let change = BarChart {
        title: "Change against intact".into(),
        y_label: "Δ contact area (mm²)".into(),
        groups: vec!["flex0".into(), "flex10".into(), "flex30".into()],
        series: (1..=8).map(|i| format!("case {i}")).collect(),
        values: (0..8)
            .map(|s| {
                (0..3)
                    .map(|g| (s != 2).then_some(12.0 - 5.0 * s as f64 + g as f64))
                    .collect()
            })
            .collect(),
        reference: Vec::new(),
    };
    render_bars(&change, &dir.join("bars_negative.png")).unwrap();
}
