//! `cemdem contact-plot`: traction profiles for a family of cement stiffnesses (like the
//! paper's Figs 2, 5, 6), drawn with plotters into a PNG.

use crate::contact_cmd::{solve_input, ContactArgs};
use crate::InputError;
use contact_laws::{Elastic, Mode};
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use std::path::Path;

/// Font embedded in the binary (DejaVu Sans, see `assets/fonts/LICENSE-DejaVu.txt`).
static FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");

/// The colours of a figure's series (scenes, stages), in turn.
pub(crate) const SERIES_COLORS: [RGBColor; 4] =
    [RGBColor(40, 100, 200), RGBColor(200, 60, 40), RGBColor(40, 150, 60), RGBColor(150, 60, 170)];

/// Default multipliers of the cement shear modulus (1 = the modulus given on the command line).
pub const DEFAULT_FAMILY: [f64; 5] = [0.01, 0.1, 1.0, 10.0, 100.0];

pub fn register_fonts() {
    // registering twice is harmless; failure leaves plotters without text, so report it
    if register_font("sans-serif", FontStyle::Normal, FONT).is_err() {
        eprintln!("warning: could not register the embedded font; plot text may be missing");
    }
}

pub fn run_contact_plot(args: &ContactArgs, mode: &str, family: &[f64], out: &Path) -> anyhow::Result<()> {
    let mode: Mode = mode.parse().map_err(|e: String| InputError(format!("--mode: {e}")))?;
    if family.is_empty() || family.iter().any(|f| !(f.is_finite() && *f > 0.0)) {
        return Err(InputError("--family: multipliers must be finite and > 0".into()).into());
    }
    if out.extension().and_then(|e| e.to_str()).map(|e| e.eq_ignore_ascii_case("png")) != Some(true) {
        return Err(InputError(format!("--out {}: must end in .png", out.display())).into());
    }
    let input = args.parse()?;
    crate::run_cmd::prepare_output_file("--out", out)?;
    let mut curves = Vec::new();
    for &f in family {
        let mut member = input.clone();
        member.contact.cement = Elastic::new(input.contact.cement.shear_modulus * f, input.contact.cement.poisson);
        let s = solve_input(&member, mode)?;
        curves.push((member.contact.cement.shear_modulus, s));
    }
    register_fonts();
    let c = &input.contact;
    let um = |x: f64| format!("{} µm", (x * 1e10).round() / 1e4);
    let geometry = match c.geometry {
        contact_laws::Geometry::PointContact => "grains in point contact".to_string(),
        contact_laws::Geometry::Precompacted { contact_radius } => {
            format!("precompacted grains, direct contact a = {}", um(contact_radius))
        }
        contact_laws::Geometry::Separated { half_gap } => {
            format!("separated grains, minimum half-gap h0 = {}", um(half_gap))
        }
    };
    let title = format!("{} traction on the grain: {geometry}", mode.name());
    let subtitle = format!(
        "R = {}, b = {} (b/R = {:.3}); grain G = {:.2} GPa, ν = {:.3}; cement νc = {:.3}",
        um(c.grain_radius),
        um(c.cement_radius),
        c.cement_radius / c.grain_radius,
        c.grain.shear_modulus / 1e9,
        c.grain.poisson,
        c.cement.poisson
    );
    // a log axis that reaches below 1 when every traction is positive; linear otherwise
    let values = || curves.iter().flat_map(|(_, s)| s.profile.stress.iter().copied());
    let ymax = values().map(f64::abs).fold(0.0f64, f64::max).max(1e-12);
    let positive_min = values().filter(|v| *v > 0.0).fold(f64::INFINITY, f64::min);
    let use_log = values().all(|v| v > 0.0) && ymax / positive_min > 20.0;
    let ymin_lin = values().fold(0.0f64, f64::min);
    // write to a temporary file, then rename: no half-written PNG on failure
    crate::output::atomic::write_via_path(out, |tmp| {
        let root = BitMapBackend::new(tmp, (1200, 720)).into_drawing_area();
        root.fill(&WHITE)?;
        let (head, body) = root.split_vertically(70);
        head.draw(&Text::new(title, (15, 8), ("sans-serif", 22)))?;
        head.draw(&Text::new(subtitle, (15, 40), ("sans-serif", 16)))?;
        let (plot_area, legend_area) = body.split_horizontally(880);
        let y_desc = match mode {
            Mode::Normal | Mode::Shear => "traction / mean traction (load / πb²)",
            Mode::Torsion => "traction / rim stress of a linear profile (2M/πb³)",
            Mode::Bending => "traction / outer-fibre stress (4M/πb³)",
        };
        let labels: Vec<(String, RGBAColor, u32)> = curves
            .iter()
            .enumerate()
            .map(|(i, (gc, _))| {
                let mine = (gc / input.contact.cement.shear_modulus - 1.0).abs() < 1e-9;
                let label = format!(
                    "Gc = {:.4} GPa (Gc/G = {:.3}){}",
                    gc / 1e9,
                    gc / c.grain.shear_modulus,
                    if mine { " ← yours" } else { "" }
                );
                (label, Palette99::pick(i).to_rgba(), if mine { 4 } else { 2 })
            })
            .collect();
        let draw_curves = |pts: &dyn Fn(&contact_laws::ModeSolution) -> Vec<(f64, f64)>| -> Vec<Vec<(f64, f64)>> {
            curves.iter().map(|(_, s)| pts(s)).collect()
        };
        let all: Vec<Vec<(f64, f64)>> =
            draw_curves(&|s| s.profile.r.iter().zip(&s.profile.stress).map(|(r, v)| (*r, *v)).collect());
        if use_log {
            let mut chart = ChartBuilder::on(&plot_area)
                .margin(15)
                .x_label_area_size(50)
                .y_label_area_size(80)
                .build_cartesian_2d(0.0f64..1.0f64, ((positive_min / 1.5)..(ymax * 1.5)).log_scale())?;
            chart
                .configure_mesh()
                .x_desc("r / b (radius over cement radius)")
                .y_desc(format!("{y_desc}, log scale"))
                .y_label_formatter(&|v| format!("{v:.3}"))
                .label_style(("sans-serif", 16))
                .draw()?;
            for (pts, (_, color, w)) in all.iter().zip(&labels) {
                chart.draw_series(LineSeries::new(pts.clone(), color.stroke_width(*w)))?;
            }
            chart.draw_series(std::iter::once(PathElement::new(vec![(0.0, 1.0), (1.0, 1.0)], BLACK.mix(0.4))))?;
        } else {
            let mut chart = ChartBuilder::on(&plot_area)
                .margin(15)
                .x_label_area_size(50)
                .y_label_area_size(80)
                .build_cartesian_2d(0.0f64..1.0f64, (ymin_lin * 1.05)..(ymax * 1.05))?;
            chart
                .configure_mesh()
                .x_desc("r / b (radius over cement radius)")
                .y_desc(y_desc)
                .label_style(("sans-serif", 16))
                .draw()?;
            for (pts, (_, color, w)) in all.iter().zip(&labels) {
                chart.draw_series(LineSeries::new(pts.clone(), color.stroke_width(*w)))?;
            }
        }
        // the legend beside the curves, never over them
        legend_area.draw(&Text::new("cement shear modulus", (10, 20), ("sans-serif", 16)))?;
        for (k, (label, color, w)) in labels.iter().enumerate() {
            let y = 50 + 28 * k as i32;
            legend_area.draw(&PathElement::new(vec![(10, y + 8), (40, y + 8)], color.stroke_width(*w)))?;
            legend_area.draw(&Text::new(label.clone(), (48, y), ("sans-serif", 14)))?;
        }
        root.present()?;
        Ok(())
    })?;
    eprintln!("wrote {}", out.display());
    Ok(())
}

/// `cemdem figure DIR`: the figures of a finished run, from its `summary.json`; of a
/// stopped run, from its `partial_summary.json` (the stages it finished; the title says where
/// it stopped).
pub fn redraw_run_figure(dir: &Path) -> anyhow::Result<()> {
    let finished = dir.join("summary.json");
    let partial = dir.join(crate::run_cmd::PARTIAL_SUMMARY_FILE);
    let path = if !finished.exists() && partial.exists() { partial } else { finished };
    let text = std::fs::read(&path).map_err(|e| InputError(format!("cannot read {}: {e}", path.display())))?;
    let doc: serde_json::Value = serde_json::from_slice(&text)
        .map_err(|e| InputError(format!("{}: not a run summary ({e})", path.display())))?;
    let curve: Vec<scenarios::CurvePoint> = serde_json::from_value(doc["curve"].clone())
        .map_err(|e| InputError(format!("{}: its curve is unreadable ({e})", path.display())))?;
    let name = doc["scene_si"]["scene"]["name"].as_str().unwrap_or("run");
    let mut title = format!("{name} ({} particles, seed {})", doc["particles"], doc["seed"]);
    if let Some(stage) = doc["stopped"]["stage"].as_u64() {
        title.push_str(&format!(", stopped in stage {stage}"));
    }
    // the cemented states (runs before they were recorded have none: their figure is as it was)
    let cemented: Vec<scenarios::CurvePoint> = doc["cement"]
        .as_array()
        .map(|c| c.iter().filter_map(|r| serde_json::from_value(r["state"].clone()).ok()).collect())
        .unwrap_or_default();
    let out = dir.join("porosity_vs_pressure.png");
    plot_compaction(&curve, &cemented, doc["initial_porosity"].as_f64().unwrap_or(f64::NAN), &title, &out)?;
    eprintln!("wrote {}", out.display());
    let paths: Vec<scenarios::runner::StrainPath> =
        serde_json::from_value(doc["strain_paths"].clone()).unwrap_or_default();
    if !paths.is_empty() {
        let out = dir.join(crate::run_cmd::STRAIN_FIGURE);
        plot_strain_paths(&paths, &title, &out)?;
        eprintln!("wrote {}", out.display());
    }
    let moduli: Vec<scenarios::runner::ModuliRecord> =
        serde_json::from_value(doc["moduli"].clone()).unwrap_or_default();
    if !moduli.is_empty() {
        let out = dir.join(crate::run_cmd::MODULI_FIGURE);
        plot_moduli(&moduli, &title, &out)?;
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}

/// Log-axis ticks at 1, 2, 5 × 10ⁿ inside `lo..hi`.
pub(crate) fn ticks_125(lo: f64, hi: f64) -> Vec<f64> {
    let mut t = Vec::new();
    let mut decade = 10f64.powf(lo.log10().floor());
    while decade <= hi {
        for m in [1.0, 2.0, 5.0] {
            let v = m * decade;
            if v >= lo && v <= hi {
                t.push(v);
            }
        }
        decade *= 10.0;
    }
    t
}

/// The curve's points with the cemented states (`cemented`, each the state a cement stage
/// left) among them, in stage order: a cement stage's point follows the curve's points of the
/// stages before it.
fn with_cemented_states<'a>(
    curve: &'a [scenarios::CurvePoint],
    cemented: &'a [scenarios::CurvePoint],
) -> Vec<&'a scenarios::CurvePoint> {
    let mut points: Vec<&scenarios::CurvePoint> = curve.iter().chain(cemented).collect();
    // stable: the curve's own order is kept where stage numbers tie
    points.sort_by_key(|c| c.stage);
    points
}

/// The loading curve's key figure: porosity (left axis) and coordination (right axis) against
/// pressure (log scale, MPa, ticks 1, 2, 5, 10, …), one marker per stage, the states that
/// cement stages left (`cemented`) among them at their pressure — so that the coordination and
/// the bonds jump where the cement set, marked by a dashed vertical line; when the run has
/// bonds or crushing, a lower panel with the damage — the fraction of bonds broken and of
/// grains crushed — against the same pressure. Written atomically.
pub fn plot_compaction(
    curve: &[scenarios::CurvePoint],
    cemented: &[scenarios::CurvePoint],
    initial_porosity: f64,
    title: &str,
    out: &Path,
) -> anyhow::Result<()> {
    let curve: Vec<&scenarios::CurvePoint> =
        with_cemented_states(curve, cemented).into_iter().filter(|c| c.pressure > 0.0).collect();
    let cement_pressures: Vec<f64> = cemented.iter().filter(|c| c.pressure > 0.0).map(|c| c.pressure / 1e6).collect();
    if curve.is_empty() {
        anyhow::bail!("no stage finished with a pressure: nothing to plot");
    }
    register_fonts();
    let mpa: Vec<f64> = curve.iter().map(|c| c.pressure / 1e6).collect();
    let (pmin, pmax) = mpa.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &p| (a.min(p), b.max(p)));
    let (x0, x1) = ((pmin / 1.3).max(1e-9), pmax * 1.3);
    let phi: Vec<f64> = curve.iter().map(|c| c.porosity).collect();
    let (phi_lo, phi_hi) = phi.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &p| (a.min(p), b.max(p)));
    let pad = 0.1 * (phi_hi - phi_lo).max(1e-3);
    let z_hi = curve.iter().map(|c| c.coordination.max(c.mechanical_coordination)).fold(0.0f64, f64::max);
    let formed = curve.iter().map(|c| c.bonds + c.broken_bonds).max().unwrap_or(0);
    let damage = formed > 0;
    let ticks = ticks_125(x0, x1);
    crate::output::atomic::write_via_path(out, |tmp| {
        let root = BitMapBackend::new(tmp, (1000, if damage { 950 } else { 650 })).into_drawing_area();
        root.fill(&WHITE)?;
        let (top, bottom) = if damage { root.split_vertically(620) } else { (root.clone(), root.clone()) };
        let caption = format!("{title}; loose porosity {initial_porosity:.3}");
        let mut chart = ChartBuilder::on(&top)
            .caption(caption, ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .right_y_label_area_size(70)
            .build_cartesian_2d((x0..x1).log_scale().with_key_points(ticks.clone()), (phi_lo - pad)..(phi_hi + pad))?
            .set_secondary_coord((x0..x1).log_scale().with_key_points(ticks.clone()), 0.0..(z_hi * 1.15).max(1.0));
        chart
            .configure_mesh()
            .x_desc("pressure (MPa)")
            .y_desc("porosity")
            .x_label_formatter(&|x| format!("{x}"))
            .label_style(("sans-serif", 16))
            .draw()?;
        chart.configure_secondary_axes().y_desc("coordination number").label_style(("sans-serif", 16)).draw()?;
        let blue = RGBColor(40, 100, 200);
        let pts: Vec<(f64, f64)> = mpa.iter().zip(&curve).map(|(&p, c)| (p, c.porosity)).collect();
        chart
            .draw_series(LineSeries::new(pts.clone(), blue.stroke_width(2)))?
            .label("porosity (left axis)")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], blue.stroke_width(2)));
        chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, blue.filled())))?;
        for (k, (name, color)) in [
            ("coordination Z (right axis)", RGBColor(60, 160, 60)),
            ("mechanical Z, no rattlers (right axis)", RGBColor(200, 90, 40)),
        ]
        .into_iter()
        .enumerate()
        {
            let pts: Vec<(f64, f64)> = mpa
                .iter()
                .zip(&curve)
                .map(|(&p, c)| (p, if k == 0 { c.coordination } else { c.mechanical_coordination }))
                .collect();
            chart
                .draw_secondary_series(LineSeries::new(pts.clone(), color.stroke_width(2)))?
                .label(name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
            chart.draw_secondary_series(pts.iter().map(|&p| TriangleMarker::new(p, 5, color.filled())))?;
        }
        let (y_lo, y_hi) = (phi_lo - pad, phi_hi + pad);
        for (k, &p) in cement_pressures.iter().enumerate() {
            let grey = BLACK.mix(0.45);
            let line =
                chart.draw_series(DashedLineSeries::new(vec![(p, y_lo), (p, y_hi)], 6, 4, grey.stroke_width(1)))?;
            if k == 0 {
                line.label("cement set (coordination and bonds jump here)")
                    .legend(move |(x, y)| EmptyElement::at((x, y)) + Dashes::sample(6, 4, grey.stroke_width(1)));
            }
        }
        draw_legend(&mut chart, SeriesLabelPosition::LowerLeft, 15.0)?;
        if damage {
            let mut lower = ChartBuilder::on(&bottom)
                .margin(15)
                .x_label_area_size(50)
                .y_label_area_size(70)
                .right_y_label_area_size(70)
                .build_cartesian_2d((x0..x1).log_scale().with_key_points(ticks), 0.0..1.05)?;
            lower
                .configure_mesh()
                .x_desc("pressure (MPa)")
                .y_desc("fraction")
                .x_label_formatter(&|x| format!("{x}"))
                .label_style(("sans-serif", 16))
                .draw()?;
            let red = RGBColor(200, 40, 40);
            let pts: Vec<(f64, f64)> = mpa
                .iter()
                .zip(&curve)
                .filter(|(_, c)| c.bonds + c.broken_bonds > 0)
                .map(|(&p, c)| (p, c.broken_bonds as f64 / formed as f64))
                .collect();
            lower
                .draw_series(LineSeries::new(pts.clone(), red.stroke_width(2)))?
                .label(format!("bonds broken (of {formed} formed)"))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], red.stroke_width(2)));
            lower.draw_series(pts.iter().map(|&p| Circle::new(p, 4, red.filled())))?;
            draw_legend(&mut lower, SeriesLabelPosition::UpperLeft, 15.0)?;
        }
        root.present()?;
        Ok(())
    })
}

/// The strain stages' stress–strain paths, as a triaxial or oedometric test is read, in the
/// geomechanics convention (compression positive): the deviatoric stress q = σa − σr (MPa, above) and
/// the volumetric strain (%, below) against the axial strain (%), one line per strain stage.
/// Written atomically.
pub fn plot_strain_paths(paths: &[scenarios::runner::StrainPath], title: &str, out: &Path) -> anyhow::Result<()> {
    // per stage: its name, and (axial strain %, q MPa, volumetric strain %) per point
    type Line = (String, Vec<(f64, f64, Option<f64>)>);
    let lines: Vec<Line> = paths
        .iter()
        .map(|p| {
            let name = format!("stage {}: {} along {}", p.stage, p.lateral, p.axis);
            let pts = p
                .points
                .iter()
                .map(|q| (-100.0 * q.axial_strain, q.deviatoric_stress / 1e6, q.volumetric_strain.map(|e| -100.0 * e)))
                .collect();
            (name, pts)
        })
        .collect();
    let all = || lines.iter().flat_map(|(_, p)| p.iter());
    if all().next().is_none() {
        anyhow::bail!("no strain stage has a path: nothing to plot");
    }
    register_fonts();
    let range = |v: &mut dyn Iterator<Item = f64>| {
        let (lo, hi) = v.fold((0.0f64, 0.0f64), |(a, b), x| (a.min(x), b.max(x)));
        let pad = 0.05 * (hi - lo).max(1e-9);
        (lo - pad)..(hi + pad)
    };
    let xr = range(&mut all().map(|p| p.0));
    let qr = range(&mut all().map(|p| p.1));
    let vr = range(&mut all().filter_map(|p| p.2));
    let colors = SERIES_COLORS;
    crate::output::atomic::write_via_path(out, |tmp| {
        let root = BitMapBackend::new(tmp, (1000, 900)).into_drawing_area();
        root.fill(&WHITE)?;
        let (top, bottom) = root.split_vertically(470);
        let mut q_chart = ChartBuilder::on(&top)
            .caption(format!("{title}: stress–strain"), ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(xr.clone(), qr)?;
        q_chart
            .configure_mesh()
            .x_desc("axial strain (%), shortening positive")
            .y_desc("deviatoric stress q = σa − σr (MPa)")
            .label_style(("sans-serif", 16))
            .draw()?;
        let mut v_chart = ChartBuilder::on(&bottom)
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(xr, vr)?;
        v_chart
            .configure_mesh()
            .x_desc("axial strain (%), shortening positive")
            .y_desc("volumetric strain (%), compaction positive")
            .label_style(("sans-serif", 16))
            .draw()?;
        for (k, (name, pts)) in lines.iter().enumerate() {
            let c = colors[k % colors.len()];
            let q: Vec<(f64, f64)> = pts.iter().map(|p| (p.0, p.1)).collect();
            q_chart
                .draw_series(LineSeries::new(q, c.stroke_width(2)))?
                .label(name.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
            let v: Vec<(f64, f64)> = pts.iter().filter_map(|p| Some((p.0, p.2?))).collect();
            v_chart.draw_series(LineSeries::new(v, c.stroke_width(2)))?;
        }
        draw_legend(&mut q_chart, SeriesLabelPosition::LowerRight, 15.0)?;
        root.present()?;
        Ok(())
    })
}

/// A legend's sample of a dashed curve: the 20 pixels of a `DashedLineSeries` with the same
/// `dash` and `gap` (pixels), so that the legend shows the style its curve is drawn in. In pixel
/// offsets, for composing on an `EmptyElement` at the legend's anchor (`+ Circle::new((10, 0), …)`
/// marks its middle).
pub(crate) struct Dashes {
    /// each dash's two ends, one after the other
    ends: Vec<(i32, i32)>,
    style: ShapeStyle,
}

impl Dashes {
    /// The legend's sample width, pixels (as plotters' own line samples).
    const WIDTH: i32 = 20;

    pub(crate) fn sample(dash: i32, gap: i32, style: ShapeStyle) -> Self {
        let period = (dash + gap).max(1);
        let ends = (0..Self::WIDTH)
            .step_by(period as usize)
            .flat_map(|start| [(start, 0), ((start + dash).min(Self::WIDTH), 0)])
            .collect();
        Dashes { ends, style }
    }
}

impl<'a> plotters::element::PointCollection<'a, (i32, i32)> for &'a Dashes {
    type Point = &'a (i32, i32);
    type IntoIter = &'a [(i32, i32)];
    fn point_iter(self) -> Self::IntoIter {
        &self.ends
    }
}

impl<DB: DrawingBackend> plotters::element::Drawable<DB> for Dashes {
    fn draw<I: Iterator<Item = (i32, i32)>>(
        &self,
        points: I,
        backend: &mut DB,
        _: (u32, u32),
    ) -> Result<(), plotters_backend::DrawingErrorKind<DB::ErrorType>> {
        let ends: Vec<(i32, i32)> = points.collect();
        for dash in ends.chunks_exact(2) {
            backend.draw_line(dash[0], dash[1], &self.style)?;
        }
        Ok(())
    }
}

/// A chart's legend box, as every figure draws it: translucent white, black border, sans-serif
/// labels of `size` px, at `position`.
pub(crate) fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
    size: f64,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", size))
        .draw()
}

/// `(Vp, Vs)` of the contact-cement theory with solved `S_n`, `S_t`, where there is one.
fn solved_velocities(r: &scenarios::runner::ModuliRecord) -> Option<(f64, f64)> {
    let moduli = engine::probe::Moduli { bulk: r.bulk_modulus_theory_solved?, shear: r.shear_modulus_theory_solved? };
    Some(engine::probe::velocities(moduli, r.density))
}

/// The moduli figure (like the paper's Fig. 7): bulk and shear moduli (GPa) and the wave
/// velocities (m/s) of the probed states against the cement fraction of the pore space (%)
/// (against the pressure, MPa, when every probe has the same cement):
/// relaxed DEM (filled circles, solid), affine DEM (open squares), the uniform-strain sum on the
/// pack's own network (crosses), the closed-form theory (dashed: contact-cement for cemented
/// states, Digby/Walton for uncemented) and the contact-cement form with solved `S_n`, `S_t`
/// (dotted, open circles). Written atomically.
pub fn plot_moduli(records: &[scenarios::runner::ModuliRecord], title: &str, out: &Path) -> anyhow::Result<()> {
    if records.is_empty() {
        anyhow::bail!("no probe stage: nothing to plot");
    }
    register_fonts();
    let mut recs: Vec<&scenarios::runner::ModuliRecord> = records.iter().collect();
    // against cement when the probes differ in cement, else against pressure
    let by_cement = recs.iter().any(|r| r.cement_fraction != recs[0].cement_fraction);
    let xval =
        |r: &scenarios::runner::ModuliRecord| if by_cement { 100.0 * r.cement_fraction } else { r.pressure / 1e6 };
    recs.sort_by(|a, b| xval(a).total_cmp(&xval(b)));
    let x: Vec<f64> = recs.iter().map(|r| xval(r)).collect();
    let x1 = x.iter().cloned().fold(0.0f64, f64::max).max(1.0) * 1.08;
    let x0 = if by_cement { -0.04 * x1 } else { 0.0 };
    let xdesc = if by_cement { "cement (% of the pore space)" } else { "pressure (MPa)" };
    crate::output::atomic::write_via_path(out, |tmp| {
        let root = BitMapBackend::new(tmp, (1500, 560)).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(title, ("sans-serif", 22))?;
        let panels = root.split_evenly((1, 3));
        let blue = RGBColor(40, 100, 200);
        let red = RGBColor(200, 40, 40);
        type Get = fn(&scenarios::runner::ModuliRecord) -> [Option<f64>; 5];
        let k: Get = |r| {
            [
                r.bulk_modulus,
                Some(r.bulk_modulus_affine),
                Some(r.bulk_modulus_uniform_strain),
                Some(r.bulk_modulus_theory),
                r.bulk_modulus_theory_solved,
            ]
            .map(|v| v.map(|v| v / 1e9))
        };
        let g: Get = |r| {
            [
                r.shear_modulus,
                Some(r.shear_modulus_affine),
                Some(r.shear_modulus_uniform_strain),
                Some(r.shear_modulus_theory),
                r.shear_modulus_theory_solved,
            ]
            .map(|v| v.map(|v| v / 1e9))
        };
        let vp: Get = |r| {
            let t = engine::probe::velocities(
                engine::probe::Moduli { bulk: r.bulk_modulus_theory, shear: r.shear_modulus_theory },
                r.density,
            );
            [r.vp, Some(r.vp_affine), None, Some(t.0), solved_velocities(r).map(|v| v.0)]
        };
        let vs: Get = |r| {
            let t = engine::probe::velocities(
                engine::probe::Moduli { bulk: r.bulk_modulus_theory, shear: r.shear_modulus_theory },
                r.density,
            );
            [r.vs, Some(r.vs_affine), None, Some(t.1), solved_velocities(r).map(|v| v.1)]
        };
        type Panel<'a> = (&'a str, Vec<(&'a str, Get, RGBColor)>);
        let specs: [Panel; 3] = [
            ("bulk modulus K (GPa)", vec![("K", k, blue)]),
            ("shear modulus G (GPa)", vec![("G", g, red)]),
            ("velocity (m/s)", vec![("Vp", vp, blue), ("Vs", vs, red)]),
        ];
        for (panel, (ylabel, series)) in panels.iter().zip(specs) {
            let hi = series
                .iter()
                .flat_map(|(_, f, _)| recs.iter().flat_map(move |r| f(r).into_iter().flatten()))
                .filter(|v| v.is_finite())
                .fold(0.0f64, f64::max);
            let mut chart = ChartBuilder::on(panel)
                .margin(15)
                .x_label_area_size(50)
                .y_label_area_size(70)
                .build_cartesian_2d(x0..x1, 0.0..(hi * 1.12).max(1e-9))?;
            chart.configure_mesh().x_desc(xdesc).y_desc(ylabel).label_style(("sans-serif", 16)).draw()?;
            for (name, f, color) in series {
                let col = |i: usize| -> Vec<(f64, f64)> {
                    x.iter()
                        .zip(&recs)
                        .filter_map(|(&xv, r)| f(r)[i].filter(|v| v.is_finite()).map(|v| (xv, v)))
                        .collect()
                };
                let relaxed = col(0);
                chart
                    .draw_series(LineSeries::new(relaxed.clone(), color.stroke_width(2)))?
                    .label(format!("{name} DEM relaxed"))
                    .legend(move |(x, y)| {
                        EmptyElement::at((x, y))
                            + PathElement::new(vec![(0, 0), (20, 0)], color.stroke_width(2))
                            + Circle::new((10, 0), 4, color.filled())
                    });
                chart.draw_series(relaxed.iter().map(|&p| Circle::new(p, 5, color.filled())))?;
                chart
                    .draw_series(col(1).into_iter().map(|p| Rectangle::new([p, p], color.stroke_width(1))))?
                    .label(format!("{name} DEM affine"))
                    .legend(move |(x, y)| Rectangle::new([(x + 5, y - 5), (x + 15, y + 5)], color.stroke_width(2)));
                chart.draw_series(
                    col(1)
                        .into_iter()
                        .map(|p| EmptyElement::at(p) + Rectangle::new([(-5, -5), (5, 5)], color.stroke_width(2))),
                )?;
                let us = col(2);
                if !us.is_empty() {
                    chart
                        .draw_series(us.iter().map(|&p| Cross::new(p, 7, color.stroke_width(2))))?
                        .label(format!("{name} uniform-strain sum"))
                        .legend(move |(x, y)| Cross::new((x + 10, y), 6, color.stroke_width(2)));
                }
                let theory = col(3);
                chart
                    .draw_series(DashedLineSeries::new(theory.clone(), 8, 6, color.stroke_width(2)))?
                    .label(if by_cement {
                        format!("{name} theory (Digby; contact cement)")
                    } else {
                        format!("{name} theory (Digby/Walton)")
                    })
                    .legend(move |(x, y)| {
                        EmptyElement::at((x, y))
                            + Dashes::sample(8, 6, color.stroke_width(2))
                            + TriangleMarker::new((10, 0), 5, color.mix(0.6).filled())
                    });
                chart.draw_series(theory.iter().map(|&p| TriangleMarker::new(p, 5, color.mix(0.6).filled())))?;
                let solved = col(4);
                if !solved.is_empty() {
                    chart
                        .draw_series(DashedLineSeries::new(solved.clone(), 2, 4, color.stroke_width(2)))?
                        .label(format!("{name} contact cement, solved S"))
                        .legend(move |(x, y)| {
                            EmptyElement::at((x, y))
                                + Dashes::sample(2, 4, color.stroke_width(2))
                                + Circle::new((10, 0), 4, color.stroke_width(1))
                        });
                    chart.draw_series(solved.iter().map(|&p| Circle::new(p, 4, color.stroke_width(1))))?;
                }
            }
            // the moduli rise with cement (and pressure): the lower right is free for the legend
            draw_legend(&mut chart, SeriesLabelPosition::LowerRight, 14.0)?;
        }
        root.present()?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(stage: usize, kind: &str) -> scenarios::CurvePoint {
        scenarios::CurvePoint {
            stage,
            kind: kind.into(),
            target_pressure: None,
            pressure: 1e6 * stage as f64,
            porosity: 0.4,
            coordination: 4.0,
            mechanical_coordination: 4.0,
            stress: [[0.0; 3]; 3],
            deviatoric_ratio: 0.0,
            unbalanced_force_ratio: None,
            kinetic_energy: 0.0,
            elastic_energy: 0.0,
            contacts: 0,
            bonds: 0,
            broken_bonds: 0,
            cracked_bonds: 0,
            crushed_grains: 0,
            crushed_fraction: 0.0,
            fragments: 0,
            particles: 1,
            steps: 0,
            time: 0.0,
            equilibrated: true,
            converged: true,
            servo_gain_held: None,
        }
    }

    /// A cement stage's state sits after the stage ends before it and before those after it,
    /// also when a scene cements several times (snapshot/restore between them).
    #[test]
    fn cemented_states_fall_between_the_stages_around_them() {
        let curve = [point(1, "compact"), point(2, "compact"), point(5, "compact"), point(8, "compact")];
        let cemented = [point(3, "cement"), point(6, "cement")];
        let merged: Vec<(usize, &str)> =
            with_cemented_states(&curve, &cemented).iter().map(|c| (c.stage, c.kind.as_str())).collect();
        assert_eq!(
            merged,
            [(1, "compact"), (2, "compact"), (3, "cement"), (5, "compact"), (6, "cement"), (8, "compact")]
        );
        assert_eq!(with_cemented_states(&curve, &[]).len(), curve.len());
    }
}
