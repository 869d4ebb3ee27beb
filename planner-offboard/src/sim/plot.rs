//! Pictures of a run (PNG, plotters' bitmap backend): a top view — tables, the robots'
//! footprints at start (light) and end, their tool paths, the people's paths, the grasp
//! candidates (grey arrows) and the adapted grasps the controller was given (coloured
//! arrows) — and a clearance-over-time panel per robot. A robot running the pick-and-place
//! task has its phases drawn too: a dot on its tool path where each phase began, and a
//! strip under the clearance curves, one colour per phase (one strip per such robot, in
//! the scene's robot order, the first on top).
//!
//! Text is drawn by plotters' pure-Rust `ab_glyph` path with the font shipped in the
//! repository (`planner-offboard/assets/fonts/`, a DejaVu Sans subset), registered as
//! "sans-serif" on the first draw: no fontconfig, no system font.

use super::result::{RobotResult, RunResult, Sample};
use super::scenario::Scene;
use crate::task::{drive::phase_name, Phase};
use nalgebra::Vector3;
use plotters::prelude::*;
use std::path::Path;

const COLORS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
];

/// The task's phases in order, each with its colour (strip, dots, legend).
const PHASE_COLORS: [(Phase, RGBColor); 9] = [
    (Phase::Approach, RGBColor(158, 202, 225)),
    (Phase::Grasp, RGBColor(49, 130, 189)),
    (Phase::Close, RGBColor(8, 48, 107)),
    (Phase::Lift, RGBColor(161, 217, 155)),
    (Phase::Carry, RGBColor(49, 163, 84)),
    (Phase::Place, RGBColor(253, 174, 107)),
    (Phase::Open, RGBColor(230, 85, 13)),
    (Phase::Retreat, RGBColor(188, 189, 220)),
    (Phase::Home, RGBColor(117, 107, 177)),
];

fn phase_color(p: Phase) -> RGBColor {
    PHASE_COLORS
        .iter()
        .find(|(q, _)| *q == p)
        .map_or(BLACK, |&(_, c)| c)
}

/// A robot's legend entry: a pick robot's objects placed, a grasp robot's outcome (and when
/// it grasped); either with "contact" if it touched something, "HAL fault" if one stopped it.
fn robot_label(namespace: &str, res: &RobotResult) -> String {
    let trouble = match res.success {
        -1 => Some("contact"),
        -3 => Some("HAL fault"),
        _ => None,
    };
    match (&res.pick, trouble) {
        (Some(p), t) => {
            let t = t.map_or(String::new(), |t| format!(", {t}"));
            format!("{namespace}: placed {} / {}{t}", p.placed, p.objects)
        }
        (None, Some(t)) => format!("{namespace}: {t}"),
        (None, None) => match (res.success, res.time_to_grasp_s) {
            (1, Some(t)) => format!("{namespace}: grasped at {t:.1} s"),
            (1, None) => format!("{namespace}: grasped"),
            _ => format!("{namespace}: not reached"),
        },
    }
}

/// The trace's runs of one phase: (start time, end time, phase, tool [x, y] at the start).
fn phase_spans(tr: &[Sample]) -> Vec<(f64, f64, Phase, [f64; 2])> {
    let mut spans: Vec<(f64, f64, Phase, [f64; 2])> = Vec::new();
    for s in tr {
        match (spans.last_mut(), s.phase) {
            (Some(last), Some(p)) if last.2 == p => last.1 = s.t,
            (_, Some(p)) => spans.push((s.t, s.t, p, [s.ee[0], s.ee[1]])),
            (_, None) => {}
        }
    }
    spans
}

/// Chassis footprint half extents (m), from the robot's chassis spheres.
const CHASSIS: [f64; 2] = [0.43, 0.30];

fn z_axis(q: [f64; 4]) -> Vector3<f64> {
    rgf_controller::quat::unit(q) * Vector3::z()
}

fn footprint(x: f64, y: f64, yaw: f64) -> Vec<(f64, f64)> {
    let (s, c) = yaw.sin_cos();
    [
        (-1.0, -1.0),
        (1.0, -1.0),
        (1.0, 1.0),
        (-1.0, 1.0),
        (-1.0, -1.0),
    ]
    .iter()
    .map(|(a, b)| {
        let (px, py) = (a * CHASSIS[0], b * CHASSIS[1]);
        (x + c * px - s * py, y + s * px + c * py)
    })
    .collect()
}

/// The picture's font (see `planner-offboard/assets/fonts/README.md`).
const FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans-subset.ttf");

/// Registers [`FONT`] as plotters' "sans-serif" (once per process).
fn register_font() -> Result<(), String> {
    static REGISTERED: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).map_err(|_| {
                "assets/fonts/DejaVuSans-subset.ttf: not a valid TrueType font".to_string()
            })
        })
        .clone()
}

/// Draws `run` of `scene` into `path` (PNG).
pub fn draw(path: &Path, scene: &Scene, run: &RunResult) -> Result<(), String> {
    register_font()?;
    draw_inner(path, scene, run).map_err(|e| e.to_string())
}

fn draw_inner(
    path: &Path,
    scene: &Scene,
    run: &RunResult,
) -> Result<(), Box<dyn std::error::Error>> {
    // Extent of everything drawn in the top view.
    let mut xs: Vec<f64> = Vec::new();
    let mut ys: Vec<f64> = Vec::new();
    for t in &scene.tables {
        for c in t.corners() {
            xs.push(c[0]);
            ys.push(c[1]);
        }
    }
    for tr in &run.trace {
        for s in tr {
            xs.push(s.q[0]);
            ys.push(s.q[1]);
            xs.push(s.ee[0]);
            ys.push(s.ee[1]);
        }
    }
    for p in &scene.people {
        for w in &p.path {
            xs.push(w[0]);
            ys.push(w[1]);
        }
    }
    for r in &scene.robots {
        xs.push(r.start[0]);
        ys.push(r.start[1]);
    }
    for (c, r) in &scene.spheres {
        xs.extend([c.x - r, c.x + r]);
        ys.extend([c.y - r, c.y + r]);
    }
    let (x0, x1) = (
        xs.iter().cloned().fold(f64::INFINITY, f64::min) - 0.7,
        xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max) + 0.7,
    );
    let (y0, y1) = (
        ys.iter().cloned().fold(f64::INFINITY, f64::min) - 0.7,
        ys.iter().cloned().fold(f64::NEG_INFINITY, f64::max) + 0.7,
    );
    // Equal aspect: widen the shorter side.
    let (w, h) = (x1 - x0, y1 - y0);
    let side = w.max(h);
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let (x0, x1, y0, y1) = (
        cx - side / 2.0,
        cx + side / 2.0,
        cy - side / 2.0,
        cy + side / 2.0,
    );

    let root = BitMapBackend::new(path, (1500, 900)).into_drawing_area();
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(860);
    let picks: Vec<_> = run.robots.iter().filter_map(|r| r.pick.as_ref()).collect();
    let outcome = if picks.is_empty() {
        match run.success {
            1 => "all grasped",
            -1 => "collision",
            _ => "not reached / deadlock",
        }
        .to_string()
    } else {
        let placed: usize = picks.iter().map(|p| p.placed).sum();
        let objects: usize = picks.iter().map(|p| p.objects).sum();
        format!("placed {placed} / {objects}")
    };
    let title = format!(
        "{} | {} | seed {} | {outcome}",
        run.scenario,
        run.mode.name(),
        run.seed,
    );
    let mut top = ChartBuilder::on(&left)
        .caption(title, ("sans-serif", 24))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    top.configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style(("sans-serif", 16))
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    for t in &scene.tables {
        let c = t.corners();
        let poly: Vec<(f64, f64)> = c.iter().map(|p| (p[0], p[1])).collect();
        top.draw_series(std::iter::once(Polygon::new(
            poly.clone(),
            RGBColor(205, 170, 125).mix(0.6).filled(),
        )))?;
        let mut closed = poly;
        closed.push(closed[0]);
        top.draw_series(std::iter::once(PathElement::new(
            closed,
            RGBColor(139, 90, 43).stroke_width(2),
        )))?;
    }
    // Static spheres (a standing person, a bin): their horizontal section through the
    // centre, in data coordinates.
    for (k, (c, r)) in scene.spheres.iter().enumerate() {
        let disc: Vec<(f64, f64)> = (0..=32)
            .map(|i| {
                let a = i as f64 * std::f64::consts::TAU / 32.0;
                (c.x + r * a.cos(), c.y + r * a.sin())
            })
            .collect();
        top.draw_series(std::iter::once(Polygon::new(
            disc.clone(),
            BLACK.mix(0.25).filled(),
        )))?
        .label(if k == 0 { "static obstacle" } else { "" })
        .legend(|(x, y)| Circle::new((x + 10, y), 5, BLACK.mix(0.25).filled()));
        top.draw_series(std::iter::once(PathElement::new(
            disc,
            BLACK.mix(0.6).stroke_width(1),
        )))?;
    }
    for (k, p) in scene.people.iter().enumerate() {
        let mut pts: Vec<(f64, f64)> = p.path.iter().map(|w| (w[0], w[1])).collect();
        if p.closed {
            pts.push(pts[0]);
        }
        top.draw_series(std::iter::once(PathElement::new(
            pts,
            BLACK.mix(0.3).stroke_width(2),
        )))?
        .label(if k == 0 { "person path" } else { "" })
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.3)));
        if let Some(last) = run.people_trace.last() {
            let q = last[k];
            top.draw_series(std::iter::once(Circle::new(
                (q[0], q[1]),
                (p.radius / side * 800.0) as i32,
                BLACK.mix(0.5).filled(),
            )))?;
        }
    }
    for (i, (r, tr)) in scene.robots.iter().zip(&run.trace).enumerate() {
        let col = COLORS[i % COLORS.len()];
        top.draw_series(std::iter::once(PathElement::new(
            footprint(r.start[0], r.start[1], r.start[2]),
            col.mix(0.35).stroke_width(2),
        )))?;
        if let Some(last) = tr.last() {
            top.draw_series(std::iter::once(Polygon::new(
                footprint(last.q[0], last.q[1], last.q[2]),
                col.mix(0.25).filled(),
            )))?;
            top.draw_series(std::iter::once(PathElement::new(
                footprint(last.q[0], last.q[1], last.q[2]),
                col.stroke_width(2),
            )))?;
        }
        top.draw_series(std::iter::once(PathElement::new(
            tr.iter().map(|s| (s.q[0], s.q[1])).collect::<Vec<_>>(),
            col.mix(0.5).stroke_width(1),
        )))?;
        let res = &run.robots[i];
        top.draw_series(LineSeries::new(
            tr.iter().map(|s| (s.ee[0], s.ee[1])),
            col.stroke_width(3),
        ))?
        .label(robot_label(&r.namespace, res))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(3)));
        top.draw_series(
            phase_spans(tr)
                .into_iter()
                .map(|(_, _, p, xy)| Circle::new((xy[0], xy[1]), 5, phase_color(p).filled())),
        )?;
        // Candidate (grey) and the adapted grasp the controller was given last (colour):
        // arrows from 0.2 m behind the grasp point along the approach axis.
        let obj = &scene.objects[r.object];
        let p = obj.position;
        let zc = obj.rotation.column(2).into_owned();
        let arrow = |z: Vector3<f64>| {
            let a = p - z * 0.22;
            vec![(a.x, a.y), (p.x, p.y)]
        };
        top.draw_series(std::iter::once(PathElement::new(
            arrow(zc),
            BLACK.mix(0.45).stroke_width(4),
        )))?;
        if let Some(q) = tr.iter().rev().find_map(|s| s.subgoal_quat) {
            top.draw_series(std::iter::once(PathElement::new(
                arrow(z_axis(q)),
                col.mix(0.9).stroke_width(4),
            )))?;
        }
        top.draw_series(std::iter::once(Circle::new((p.x, p.y), 5, BLACK.filled())))?;
    }
    top.draw_series(std::iter::once(PathElement::new(
        vec![(x0, y0), (x0, y0)],
        BLACK.mix(0.45).stroke_width(4),
    )))?
    .label("grasp candidate (approach)")
    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.45).stroke_width(4)));
    top.configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;

    // Clearance over time.
    let t_end = run.sim_time_s.max(1.0);
    let cmax = run
        .trace
        .iter()
        .flat_map(|tr| tr.iter().map(|s| s.clearance))
        .filter(|c| c.is_finite())
        .fold(0.1f64, f64::max)
        .min(1.0);
    let cmin = run
        .trace
        .iter()
        .flat_map(|tr| tr.iter().map(|s| s.clearance))
        .fold(0.0f64, f64::min)
        .max(-0.5)
        - 0.02;
    // Below the curves, one phase strip per robot that runs the task.
    let spans: Vec<_> = run.trace.iter().map(|tr| phase_spans(tr)).collect();
    let rows = spans.iter().filter(|s| !s.is_empty()).count();
    let row_h = 0.05 * (cmax * 1.05 - cmin);
    let strip_top = cmin;
    let cmin = cmin - rows as f64 * row_h;
    let mut ch = ChartBuilder::on(&right)
        .caption("min clearance (true geometry)", ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_end, cmin..cmax * 1.05)?;
    ch.configure_mesh()
        .x_desc("t (s)")
        .y_desc("clearance (m)")
        .label_style(("sans-serif", 16))
        .draw()?;
    ch.draw_series(std::iter::once(PathElement::new(
        vec![(0.0, 0.0), (t_end, 0.0)],
        RED.stroke_width(2),
    )))?;
    if let Some(stop) = run.people_stop_s.filter(|s| *s < t_end) {
        ch.draw_series(std::iter::once(PathElement::new(
            vec![(stop, cmin), (stop, cmax)],
            BLACK.mix(0.4).stroke_width(2),
        )))?
        .label("person stops")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.4)));
    }
    for (i, (r, tr)) in scene.robots.iter().zip(&run.trace).enumerate() {
        let col = COLORS[i % COLORS.len()];
        ch.draw_series(LineSeries::new(
            tr.iter()
                .map(|s| (s.t, s.clearance.clamp(cmin, cmax * 1.05))),
            col.stroke_width(2),
        ))?
        .label(r.namespace.clone())
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2)));
        // Grasp scenes: the triangle where the grasp was reached (a pick run's first grasp
        // is one phase of many: its phases are in the strip below).
        let grasp_at = run.robots[i].time_to_grasp_s;
        if let (Some(t), None) = (grasp_at, &run.robots[i].pick) {
            ch.draw_series(std::iter::once(TriangleMarker::new(
                (t, 0.0),
                8,
                col.filled(),
            )))?;
        }
    }
    let mut seen = Vec::new();
    for (row, s) in spans.iter().filter(|s| !s.is_empty()).enumerate() {
        let y1 = strip_top - row as f64 * row_h;
        let y0 = y1 - 0.8 * row_h;
        for &(t0, t1, p, _) in s {
            if !seen.contains(&p) {
                seen.push(p);
            }
            ch.draw_series(std::iter::once(Rectangle::new(
                [(t0, y0), (t1 + 0.1, y1)],
                phase_color(p).filled(),
            )))?;
        }
    }
    for p in PHASE_COLORS
        .iter()
        .map(|e| e.0)
        .filter(|p| seen.contains(p))
    {
        let c = phase_color(p);
        ch.draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
            .label(phase_name(p))
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 20, y + 5)], c.filled()));
    }
    ch.configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t: f64, x: f64, phase: Option<Phase>) -> Sample {
        Sample {
            t,
            q: [0.0; 9],
            qd: [0.0; 9],
            ee: [x, 0.0, 0.5],
            ee_quat: [0.0, 0.0, 0.0, 1.0],
            subgoal: None,
            subgoal_quat: None,
            clearance: 1.0,
            phase,
        }
    }

    /// A phase strip has one span per run of a phase, from its first sample to its last,
    /// starting where the tool was; ticks without a task draw nothing.
    #[test]
    fn phase_spans_follow_the_trace() {
        use Phase::*;
        let phases = [
            None,
            Some(Approach),
            Some(Approach),
            Some(Grasp),
            None,
            Some(Home),
        ];
        let tr: Vec<Sample> = phases
            .iter()
            .enumerate()
            .map(|(k, &p)| sample(k as f64 * 0.1, k as f64, p))
            .collect();
        let spans = phase_spans(&tr);
        let got: Vec<(f64, f64, Phase, f64)> =
            spans.iter().map(|s| (s.0, s.1, s.2, s.3[0])).collect();
        assert_eq!(
            got,
            [
                (0.1, 0.2, Approach, 1.0),
                (0.30000000000000004, 0.30000000000000004, Grasp, 3.0),
                (0.5, 0.5, Home, 5.0)
            ]
        );
        assert!(phase_spans(&tr[..1]).is_empty());
        // Every phase has a colour of its own (none falls back to black).
        let all = [
            Approach, Grasp, Close, Lift, Carry, Place, Open, Retreat, Home,
        ];
        let c: Vec<RGBColor> = all.iter().map(|&p| phase_color(p)).collect();
        for (k, a) in c.iter().enumerate() {
            assert_ne!(*a, BLACK, "{:?}", all[k]);
            assert!(!c[..k].contains(a), "{:?} shares a colour", all[k]);
        }
    }

    /// The legend says what a robot did: a pick robot's count, a grasp robot's outcome, and
    /// a contact or a HAL fault whichever it ran.
    #[test]
    fn the_legend_names_the_outcome() {
        let grasp = |success, t| RobotResult {
            success,
            time_to_grasp_s: t,
            ..Default::default()
        };
        assert_eq!(
            robot_label("r", &grasp(1, Some(4.25))),
            "r: grasped at 4.2 s"
        );
        assert_eq!(robot_label("r", &grasp(-1, Some(4.0))), "r: contact");
        assert_eq!(robot_label("r", &grasp(-2, None)), "r: not reached");
        assert_eq!(robot_label("r", &grasp(-3, None)), "r: HAL fault");
        let mut pick = grasp(-1, Some(6.6));
        pick.pick = Some(super::super::pick::PickResult {
            objects: 3,
            placed: 2,
            ..Default::default()
        });
        assert_eq!(robot_label("r", &pick), "r: placed 2 / 3, contact");
        pick.success = 1;
        assert_eq!(robot_label("r", &pick), "r: placed 2 / 3");
    }

    /// Text in a picture comes out of the shipped font: without it registered plotters has
    /// no "sans-serif" (FontUnavailable) and nothing is drawn.
    #[test]
    fn text_is_drawn_with_the_shipped_font() {
        register_font().unwrap();
        register_font().unwrap();
        let (w, h) = (240u32, 40u32);
        let mut buf = vec![255u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            let style = ("sans-serif", 20).into_font().color(&BLACK);
            root.draw(&Text::new("clearance (m)", (4, 10), style))
                .unwrap();
            root.present().unwrap();
        }
        let dark = buf.chunks(3).filter(|p| p[0] < 128).count();
        assert!(
            dark > 200,
            "only {dark} dark pixels: the text was not drawn"
        );
        let (tw, th) = ("sans-serif", 20)
            .into_font()
            .box_size("clearance (m)")
            .unwrap();
        assert!(tw > 80 && th > 10, "layout {tw}×{th} px");
    }
}
