//! `cemdem compare A B [C…] --out DIR`: run several scenes side by side and compare their
//! compaction and damage — the paper's Fig. 8 (crushing of uncemented vs cemented glass beads).
//!
//! Each scene runs as `cemdem run` would, into `DIR/<scene file stem>/`; then `DIR/compare.json`
//! holds every scene's curve and crushing onset (the lowest curve pressure at which at least 1%
//! of the original grains are crushed) and `DIR/compare.png` draws porosity, crushed-grain and
//! broken-bond fractions against pressure.

use crate::output::viewer_options::ViewerOptions;
use crate::run_cmd::{self, load_scene, prepare_output_dir, RunArgs};
use crate::InputError;
use plotters::prelude::*;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// The crushed fraction that defines the crushing onset.
pub const ONSET_FRACTION: f64 = 0.01;

pub struct CompareArgs<'a> {
    pub scenes: &'a [String],
    pub out: &'a Path,
    pub particles: Option<usize>,
    pub threads: Option<usize>,
    pub quiet: bool,
    pub table_dir: Option<&'a Path>,
    /// collect the runs already in DIR/<stem>/ instead of running the scenes
    pub no_run: bool,
}

/// The name a scene's run directory gets: its file stem (or its shipped name).
fn stem(arg: &str) -> String {
    Path::new(arg).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| arg.to_string())
}

/// The lowest curve pressure at which `crushed_fraction ≥ ONSET_FRACTION` (Pa), if any.
pub fn onset_pressure(curve: &[Value]) -> Option<f64> {
    curve
        .iter()
        .filter(|c| c["crushed_fraction"].as_f64().unwrap_or(0.0) >= ONSET_FRACTION)
        .filter_map(|c| c["pressure"].as_f64())
        .fold(None, |m: Option<f64>, p| Some(m.map_or(p, |m| m.min(p))))
}

pub fn run(a: CompareArgs) -> anyhow::Result<()> {
    if a.scenes.len() < 2 {
        return Err(InputError("compare: give at least two scenes".into()).into());
    }
    let mut stems = Vec::new();
    for s in a.scenes {
        // a bad scene stops everything before any run (exit 2), and so does one whose pack
        // cannot be made at --particles (too few grains for its cell): built once here
        let loaded = load_scene(s)?;
        if !a.no_run {
            run_cmd::checked_scene(&loaded, scenarios::Overrides { particles: a.particles, seed: None })?;
        }
        let st = stem(s);
        if stems.contains(&st) {
            return Err(InputError(format!("compare: two scenes would both write {}/{st}", a.out.display())).into());
        }
        stems.push(st);
    }
    if a.threads == Some(0) || a.threads.is_some_and(|t| t > 1024) {
        return Err(InputError("--threads: valid 1..=1024".into()).into());
    }
    prepare_output_dir("--out", a.out)?;
    let threads = a.threads.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
    let workers = threads.min(a.scenes.len()).max(1);
    let per_run = (threads / workers).max(1);
    if !a.quiet && !a.no_run {
        eprintln!(
            "compare: {} scenes, {workers} side by side with {per_run} thread(s) each, into {}",
            a.scenes.len(),
            a.out.display()
        );
    }
    let dirs: Vec<PathBuf> = stems.iter().map(|s| a.out.join(s)).collect();
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results: Vec<std::sync::Mutex<Option<anyhow::Result<()>>>> =
        a.scenes.iter().map(|_| std::sync::Mutex::new(None)).collect();
    std::thread::scope(|scope| {
        if a.no_run {
            for r in &results {
                *r.lock().unwrap() = Some(Ok(()));
            }
            return;
        }
        for _ in 0..workers {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                if k >= a.scenes.len() {
                    break;
                }
                let r = run_cmd::run(RunArgs {
                    scene: &a.scenes[k],
                    out: &dirs[k],
                    particles: a.particles,
                    threads: per_run,
                    seed: None,
                    quiet: a.quiet,
                    restart: None,
                    allow_changed_stages: false,
                    checkpoint_every: None,
                    table_dir: a.table_dir,
                    rerun: None,
                    viewer: ViewerOptions {
                        color_by: crate::output::viewer_options::ColorBy::Pressure,
                        max_contacts: 2000,
                    },
                    label: Some(&stems[k]),
                });
                *results[k].lock().unwrap() = Some(r);
            });
        }
    });
    let mut failures = Vec::new();
    let mut scenes = Vec::new();
    for (k, r) in results.into_iter().enumerate() {
        match r.into_inner().unwrap().expect("every scene ran") {
            Ok(()) => {}
            Err(e) if e.downcast_ref::<crate::Interrupted>().is_some() => return Err(e), // Ctrl-C
            Err(e) => {
                failures.push(format!("{}: {e:#}", stems[k]));
                continue;
            }
        }
        let path = dirs[k].join("summary.json");
        let doc: Value = serde_json::from_slice(
            &std::fs::read(&path).map_err(|e| anyhow::anyhow!("cannot read {}: {e}", path.display()))?,
        )?;
        let curve: Vec<Value> = doc["curve"].as_array().cloned().unwrap_or_default();
        let formed = curve
            .iter()
            .map(|c| c["bonds"].as_u64().unwrap_or(0) + c["broken_bonds"].as_u64().unwrap_or(0))
            .max()
            .unwrap_or(0);
        let points: Vec<Value> = curve
            .iter()
            .filter(|c| c["kind"] == "compact")
            .map(|c| {
                let broken = c["broken_bonds"].as_u64().unwrap_or(0);
                json!({
                    "target_pressure": c["target_pressure"],
                    "pressure": c["pressure"],
                    "porosity": c["porosity"],
                    "coordination": c["coordination"],
                    "crushed_grains": c["crushed_grains"],
                    "crushed_fraction": c["crushed_fraction"],
                    "fragments": c["fragments"],
                    "bonds": c["bonds"],
                    "broken_bonds": broken,
                    "broken_bond_fraction": if formed > 0 { broken as f64 / formed as f64 } else { 0.0 },
                })
            })
            .collect();
        scenes.push(json!({
            "scene": stems[k],
            "scene_file": doc["scene_file"],
            "dir": dirs[k].display().to_string(),
            "particles": curve.first().map(|c| c["particles"].clone()).unwrap_or(doc["particles"].clone()),
            "particles_at_end": doc["particles"],
            "seed": doc["seed"],
            "onset_pressure": onset_pressure(&points),
            "bonds_formed": formed,
            "grain_failures": doc["grain_failures"],
            "bond_failures": doc["bond_failures"],
            "curve": points,
        }));
    }
    let compare = json!({
        "version": env!("CARGO_PKG_VERSION"),
        "onset_definition": format!("lowest curve pressure with crushed_fraction >= {ONSET_FRACTION}"),
        "scenes": scenes,
    });
    let json_path = a.out.join("compare.json");
    crate::output::atomic::write_json(&json_path, &compare)?;
    let png = a.out.join("compare.png");
    if let Err(e) = plot_compare(&compare, &png) {
        failures.push(format!("cannot write the figure {}: {e:#}", png.display()));
    }
    if !a.quiet {
        for s in compare["scenes"].as_array().unwrap() {
            let onset = s["onset_pressure"].as_f64().map(|p| format!("{:.1} MPa", p / 1e6)).unwrap_or("none".into());
            let last = s["curve"].as_array().and_then(|c| c.last()).cloned().unwrap_or(Value::Null);
            eprintln!(
                "{:24} crushing onset {onset:>10}; at {:.1} MPa: porosity {:.4}, crushed {:.2}%, bonds broken {:.1}%",
                s["scene"].as_str().unwrap_or(""),
                last["pressure"].as_f64().unwrap_or(0.0) / 1e6,
                last["porosity"].as_f64().unwrap_or(f64::NAN),
                100.0 * last["crushed_fraction"].as_f64().unwrap_or(0.0),
                100.0 * last["broken_bond_fraction"].as_f64().unwrap_or(0.0),
            );
        }
        eprintln!("wrote {} and {}", json_path.display(), png.display());
    }
    if !failures.is_empty() {
        anyhow::bail!("compare: {}", failures.join("; "));
    }
    Ok(())
}

/// Porosity against pressure for every scene (the paper's Fig. 8), and below it the crushed
/// fraction of the original grains (with the 1% onset line) and the broken fraction of the bonds.
fn plot_compare(compare: &Value, out: &Path) -> anyhow::Result<()> {
    crate::plot::register_fonts();
    let scenes = compare["scenes"].as_array().cloned().unwrap_or_default();
    let series = |s: &Value, key: &str| -> Vec<(f64, f64)> {
        s["curve"]
            .as_array()
            .map(|c| c.iter().filter_map(|p| Some((p["pressure"].as_f64()? / 1e6, p[key].as_f64()?))).collect())
            .unwrap_or_default()
    };
    let all: Vec<(f64, f64)> = scenes.iter().flat_map(|s| series(s, "porosity")).collect();
    if all.is_empty() {
        anyhow::bail!("no scene has a curve to draw");
    }
    let pmax = all.iter().map(|p| p.0).fold(0.0, f64::max) * 1.05;
    let (lo, hi) = all.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.1), b.max(p.1)));
    let pad = 0.08 * (hi - lo).max(1e-3);
    let colors = crate::plot::SERIES_COLORS;
    crate::output::atomic::write_via_path(out, |tmp| {
        let root = BitMapBackend::new(tmp, (1000, 1000)).into_drawing_area();
        root.fill(&WHITE)?;
        let (top, bottom) = root.split_vertically(560);
        let mut chart = ChartBuilder::on(&top)
            .caption("Hydrostatic compaction with grain crushing (cf. Dvorkin & Yin 1995, Fig. 8)", ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..pmax, (lo - pad)..(hi + pad))?;
        chart.configure_mesh().x_desc("pressure (MPa)").y_desc("porosity").label_style(("sans-serif", 16)).draw()?;
        for (k, s) in scenes.iter().enumerate() {
            let c = colors[k % colors.len()];
            let pts = series(s, "porosity");
            let onset =
                s["onset_pressure"].as_f64().map(|p| format!("onset {:.0} MPa", p / 1e6)).unwrap_or("no onset".into());
            chart
                .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))?
                .label(format!("{} ({} grains; {onset})", s["scene"].as_str().unwrap_or(""), s["particles"]))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
            chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled())))?;
        }
        crate::plot::draw_legend(&mut chart, SeriesLabelPosition::LowerLeft, 15.0)?;
        let (left, right) = bottom.split_horizontally(500);
        let crushed_max =
            scenes.iter().flat_map(|s| series(s, "crushed_fraction")).map(|p| p.1 * 100.0).fold(1.0, f64::max) * 1.15;
        let mut crushed_chart = ChartBuilder::on(&left)
            .caption("grains of the initial pack crushed", ("sans-serif", 17))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..pmax, 0.0..crushed_max)?;
        crushed_chart
            .configure_mesh()
            .x_desc("pressure (MPa)")
            .y_desc("crushed (%)")
            .label_style(("sans-serif", 15))
            .draw()?;
        let mut bonds_chart = ChartBuilder::on(&right)
            .caption("bonds broken", ("sans-serif", 17))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..pmax, 0.0..105.0)?;
        bonds_chart
            .configure_mesh()
            .x_desc("pressure (MPa)")
            .y_desc("broken (% of formed)")
            .label_style(("sans-serif", 15))
            .draw()?;
        // the onset line: 1% crushed
        crushed_chart.draw_series(DashedLineSeries::new(
            vec![(0.0, 100.0 * ONSET_FRACTION), (pmax, 100.0 * ONSET_FRACTION)],
            6,
            4,
            BLACK.mix(0.5).stroke_width(1),
        ))?;
        for (k, s) in scenes.iter().enumerate() {
            let c = colors[k % colors.len()];
            let name = s["scene"].as_str().unwrap_or("").to_string();
            let crushed: Vec<(f64, f64)> =
                series(s, "crushed_fraction").into_iter().map(|p| (p.0, 100.0 * p.1)).collect();
            crushed_chart
                .draw_series(LineSeries::new(crushed.clone(), c.stroke_width(2)))?
                .label(name.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
            crushed_chart.draw_series(crushed.iter().map(|&p| Circle::new(p, 3, c.filled())))?;
            if s["bonds_formed"].as_u64().unwrap_or(0) > 0 {
                let broken: Vec<(f64, f64)> =
                    series(s, "broken_bond_fraction").into_iter().map(|p| (p.0, 100.0 * p.1)).collect();
                bonds_chart
                    .draw_series(LineSeries::new(broken.clone(), c.stroke_width(2)))?
                    .label(name)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
                bonds_chart.draw_series(broken.iter().map(|&p| Circle::new(p, 3, c.filled())))?;
            }
        }
        crate::plot::draw_legend(&mut crushed_chart, SeriesLabelPosition::UpperLeft, 14.0)?;
        crate::plot::draw_legend(&mut bonds_chart, SeriesLabelPosition::LowerRight, 14.0)?;
        root.present()?;
        Ok(())
    })
}
