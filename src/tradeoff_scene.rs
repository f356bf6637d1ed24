//! `cemdem tradeoff SCENE --out DIR`: the speed/accuracy trade of one scene. The scene runs at
//! several settings — contact-law fidelity of its cement stages (exact, table at resolutions 1
//! and 2, fit, punch), time-step safety factor, particle count — and each run's wall time is
//! set against the change of the key outputs from the most accurate setting (the reference:
//! exact fidelity at the scene's time-step safety factor and particle count; the `safety-half`
//! row shows what a smaller step changes, and the `seed-2` and `seed-3` rows — the same
//! setting as `table-r1` with the next two seeds — the pack-to-pack scatter that any change
//! below it is lost in; `"scatter"` in the JSON is the larger of their changes, per output;
//! a scene without cement stages has no fidelity axis, so its reference is the scene as it is
//! and its seed rows repeat that setting):
//!
//! * `bulk_modulus`, `shear_modulus` — the relaxed moduli of every probe stage (largest
//!   relative change over the probes);
//! * `porosity_at_max_pressure` — the porosity at the highest curve pressure (relative);
//! * `crushing_onset_pressure` — the lowest curve pressure with ≥ 1% of the grains crushed
//!   (relative; only for scenes with crushing).
//!
//! Each setting's scene is written to `DIR/runs/NAME.toml` and run into `DIR/runs/NAME/` (its
//! own summary, trajectory, figures), so every row can be reproduced with `cemdem run`.
//! The settings after the reference get a step budget per stage: [`STEP_BUDGET_FACTOR`] times
//! the reference's longest stage, scaled by the ratio of their time steps (written into their
//! scene as `loading.max_steps_per_stage` and each stage's own `max_steps`, where lower), so
//! that a setting which never settles — a time step past the stable range — fails within a
//! few times the reference's cost instead of running out the scene's budget (2e6 steps by
//! default).
//! Outputs: `DIR/tradeoff.json` (`{"reference": {...}, "rows": [{"setting": {...}, "seconds",
//! "outputs", "errors"}...], "scatter": {...}}`), `DIR/tradeoff.md`, and the Pareto plot
//! `DIR/tradeoff.png` (wall time against the largest error of each setting). Runs are sequential, each with all
//! the threads, so their times compare.

use crate::compare_cmd::onset_pressure;
use crate::output::viewer_options::{ColorBy, ViewerOptions};
use crate::run_cmd::{self, load_scene, prepare_output_dir, RunArgs};
use crate::InputError;
use plotters::prelude::*;
use serde_json::{json, Value};
use std::path::Path;
use std::time::Instant;

pub struct TradeoffArgs<'a> {
    pub scene: &'a str,
    pub out: &'a Path,
    pub particles: Option<usize>,
    pub threads: Option<usize>,
    pub quiet: bool,
    pub table_dir: Option<&'a Path>,
}

/// One setting of the scene.
#[derive(Clone, Debug)]
struct Setting {
    name: String,
    fidelity: Option<&'static str>,
    table_resolution: usize,
    safety: f64,
    particles: usize,
    seed: u64,
    /// the step budget per stage (None: the scene's own; the reference)
    step_budget: Option<u64>,
}

impl Setting {
    fn json(&self) -> Value {
        json!({
            "name": self.name,
            "fidelity": self.fidelity,
            "table_resolution": if self.fidelity == Some("table") { json!(self.table_resolution) } else { Value::Null },
            "time_step_safety": self.safety,
            "particles": self.particles,
            "seed": self.seed,
            "step_budget": self.step_budget,
        })
    }
}

/// A setting after the reference may take this many times the reference's longest stage (in
/// steps, scaled by the ratio of the time steps) per stage.
pub const STEP_BUDGET_FACTOR: f64 = 5.0;

/// The step budget per stage of a setting at time-step safety `safety`, from the reference's
/// summary (its `stage_timers`) at `reference_safety`: [`STEP_BUDGET_FACTOR`] × its longest
/// stage × `reference_safety / safety` (a step that much shorter needs that many more), at
/// least 1000. None when the summary has no stage steps.
fn step_budget(reference: &Value, reference_safety: f64, safety: f64) -> Option<u64> {
    let longest = reference["stage_timers"].as_array()?.iter().filter_map(|s| s["steps"].as_u64()).max()?;
    let budget = STEP_BUDGET_FACTOR * longest as f64 * reference_safety / safety;
    Some((budget.ceil() as u64).max(1000))
}

/// The scene text with the setting applied (every cement stage's fidelity and resolution,
/// `time.safety`, `pack.particles`, and the step budget: `loading.max_steps_per_stage` and the
/// stages' own `max_steps` lowered to it; `scene_budget` is the scene's
/// `loading.max_steps_per_stage`).
fn apply(text: &str, s: &Setting, scene_budget: u64) -> anyhow::Result<String> {
    let mut doc: toml::Table = toml::from_str(text)?;
    let cap = |v: Option<&toml::Value>, budget: u64| -> toml::Value {
        let current = v.and_then(|v| v.as_integer()).map_or(scene_budget, |n| n.max(0) as u64);
        toml::Value::Integer(current.min(budget) as i64)
    };
    if let Some(budget) = s.step_budget {
        let loading = doc.entry("loading").or_insert(toml::Value::Table(Default::default()));
        let loading = loading.as_table_mut().ok_or_else(|| anyhow::anyhow!("[loading] is not a table"))?;
        let capped = cap(loading.get("max_steps_per_stage"), budget);
        loading.insert("max_steps_per_stage".into(), capped);
    }
    if let Some(toml::Value::Array(stages)) = doc.get_mut("stage") {
        for st in stages.iter_mut().filter_map(|v| v.as_table_mut()) {
            if let (Some(budget), true) = (s.step_budget, st.contains_key("max_steps")) {
                let capped = cap(st.get("max_steps"), budget);
                st.insert("max_steps".into(), capped);
            }
            if st.get("kind").and_then(|k| k.as_str()) == Some("cement") {
                if let Some(f) = s.fidelity {
                    st.insert("fidelity".into(), toml::Value::String(f.into()));
                    if f == "table" {
                        st.insert("table_resolution".into(), toml::Value::Integer(s.table_resolution as i64));
                    } else {
                        st.remove("table_resolution");
                    }
                }
            }
        }
    }
    if let Some(scene) = doc.get_mut("scene").and_then(|p| p.as_table_mut()) {
        scene.insert("seed".into(), toml::Value::Integer(s.seed as i64));
    }
    let time = doc.entry("time").or_insert(toml::Value::Table(Default::default()));
    time.as_table_mut().expect("[time] is a table").insert("safety".into(), toml::Value::Float(s.safety));
    if let Some(pack) = doc.get_mut("pack").and_then(|p| p.as_table_mut()) {
        if pack.contains_key("particles") {
            pack.insert("particles".into(), toml::Value::Integer(s.particles as i64));
        }
    }
    Ok(toml::to_string(&doc)?)
}

/// The key outputs of a run's summary.
fn outputs(doc: &Value) -> Value {
    let curve: Vec<Value> = doc["curve"].as_array().cloned().unwrap_or_default();
    let last = curve
        .iter()
        .filter(|c| c["pressure"].as_f64().is_some())
        .max_by(|a, b| a["pressure"].as_f64().unwrap().total_cmp(&b["pressure"].as_f64().unwrap()));
    let moduli = doc["moduli"].as_array().cloned().unwrap_or_default();
    let list = |k: &str| moduli.iter().map(|m| m[k].clone()).collect::<Vec<_>>();
    json!({
        "bulk_modulus": list("bulk_modulus"),
        "shear_modulus": list("shear_modulus"),
        "probe_labels": list("label"),
        "porosity_at_max_pressure": last.map(|c| c["porosity"].clone()),
        "max_pressure": last.map(|c| c["pressure"].clone()),
        "crushing_onset_pressure": onset_pressure(&curve),
        "crushes": doc["crushing"].is_object(),
    })
}

/// Largest relative change of the numbers in `x` from those in `reference` (scalars or lists);
/// None when there is nothing to compare.
fn relative_error(x: &Value, reference: &Value) -> Option<f64> {
    let nums = |v: &Value| -> Vec<Option<f64>> {
        match v {
            Value::Array(a) => a.iter().map(|x| x.as_f64()).collect(),
            other => vec![other.as_f64()],
        }
    };
    let (a, b) = (nums(x), nums(reference));
    if a.len() != b.len() || a.is_empty() {
        return None;
    }
    let mut worst: Option<f64> = None;
    for (p, q) in a.iter().zip(&b) {
        match (p, q) {
            (Some(p), Some(q)) if *q != 0.0 => worst = Some(worst.unwrap_or(0.0).max((p / q - 1.0).abs())),
            (None, None) => {}
            _ => return Some(f64::INFINITY),
        }
    }
    worst
}

pub fn run(a: TradeoffArgs) -> anyhow::Result<()> {
    let loaded = load_scene(a.scene)?;
    if a.threads == Some(0) || a.threads.is_some_and(|t| t > 1024) {
        return Err(InputError("--threads: valid 1..=1024".into()).into());
    }
    // the reference's pack is built once before anything is written (bad input: exit 2)
    let effective = run_cmd::checked_scene(&loaded, scenarios::Overrides { particles: a.particles, seed: None })?;
    let n = effective.pack.particles.ok_or_else(|| {
        InputError(format!("{}: tradeoff needs a random pack (pack.particles), not pack.file", loaded.name))
    })?;
    let out_existed = a.out.exists();
    prepare_output_dir("--out", a.out)?;
    let runs = a.out.join("runs");
    let runs_existed = runs.exists();
    std::fs::create_dir_all(&runs).map_err(|e| InputError(format!("--out: cannot create {}: {e}", runs.display())))?;
    let threads = a.threads.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
    let cemented = effective.stages.iter().any(|s| matches!(s, scenarios::Stage::Cement(_)));
    let safety = effective.time.safety;
    let seed = effective.scene.seed;
    let base = |name: &str, fidelity: Option<&'static str>, resolution: usize, safety: f64, particles: usize| Setting {
        name: name.into(),
        fidelity,
        table_resolution: resolution,
        safety,
        particles,
        seed,
        step_budget: None,
    };
    let table = cemented.then_some("table");
    let mut settings = vec![base("reference", cemented.then_some("exact"), 1, safety, n)];
    // the fidelity axis (an uncemented scene has none: its default setting is the reference)
    if cemented {
        settings.push(base("table-r2", Some("table"), 2, safety, n));
        settings.push(base("table-r1", table, 1, safety, n));
        settings.push(base("fit", Some("fit"), 1, safety, n));
        settings.push(base("punch", Some("punch"), 1, safety, n));
    }
    settings.push(base("safety-half", table, 1, 0.5 * safety, n));
    settings.push(base("safety-x2", table, 1, (2.0 * safety).min(1.0), n));
    for (name, f) in [("particles-half", 2), ("particles-quarter", 4)] {
        if n / f >= 50 {
            settings.push(base(name, table, 1, safety, n / f));
        }
    }
    // the pack-to-pack scatter: the default setting on the next two seeds (one seed alone
    // can land close to the reference by chance; small packs scatter by several percent)
    for k in 1..=SCATTER_SEEDS {
        let mut other = base(&format!("seed-{}", k + 1), table, 1, safety, n);
        other.seed = seed.wrapping_add(k);
        settings.push(other);
    }
    if !a.quiet {
        eprintln!(
            "tradeoff: {} settings of {} ({n} particles), one after the other with {threads} thread(s), into {}",
            settings.len(),
            loaded.name,
            a.out.display()
        );
    }
    let mut rows = Vec::new();
    let mut reference: Option<Value> = None;
    let mut reference_summary: Option<Value> = None;
    let scene_budget = effective.loading.max_steps_per_stage;
    for s in &mut settings {
        if let Some(r) = &reference_summary {
            s.step_budget = step_budget(r, safety, s.safety);
        }
        let text = apply(&loaded.text, s, scene_budget)?;
        let path = runs.join(format!("{}.toml", s.name));
        crate::output::atomic::write_bytes(&path, text.as_bytes())?;
        let dir = runs.join(&s.name);
        let started = Instant::now();
        let scene_arg = path.to_string_lossy().into_owned();
        let result = run_cmd::run(RunArgs {
            scene: &scene_arg,
            out: &dir,
            particles: None,
            threads,
            seed: None,
            quiet: true,
            restart: None,
            allow_changed_stages: false,
            checkpoint_every: None,
            table_dir: a.table_dir,
            rerun: None,
            viewer: ViewerOptions { color_by: ColorBy::Pressure, max_contacts: 2000 },
            label: Some(&s.name),
        });
        let seconds = started.elapsed().as_secs_f64();
        if let Err(e) = result {
            if e.downcast_ref::<crate::Interrupted>().is_some() {
                return Err(e); // Ctrl-C: the study stops here (the run's checkpoint stays)
            }
            if reference.is_none() {
                if e.downcast_ref::<InputError>().is_some() {
                    // bad input the reference run found: leave nothing of the study behind
                    let _ = std::fs::remove_file(&path);
                    if !runs_existed {
                        let _ = std::fs::remove_dir_all(&runs);
                    }
                    if !out_existed {
                        let _ = std::fs::remove_dir(a.out);
                    }
                }
                return Err(e.context(format!("the reference setting ({})", path.display())));
            }
            eprintln!("tradeoff: setting {} failed: {e:#}", s.name);
            rows.push(json!({"setting": s.json(), "seconds": seconds, "failed": format!("{e:#}")}));
            continue;
        }
        let summary: Value = serde_json::from_slice(&std::fs::read(dir.join("summary.json"))?)?;
        let out = outputs(&summary);
        if reference_summary.is_none() {
            reference_summary = Some(summary.clone());
        }
        let r = reference.get_or_insert_with(|| out.clone()).clone();
        let errors: serde_json::Map<String, Value> = OUTPUTS
            .iter()
            .filter_map(|k| relative_error(&out[*k], &r[*k]).map(|e| (k.to_string(), json!(e))))
            .collect();
        if !a.quiet {
            let worst = errors.values().filter_map(|v| v.as_f64()).fold(0.0, f64::max);
            eprintln!("  {:18} {:8.1} s   largest change {:.2e}", s.name, seconds, worst);
        }
        rows.push(json!({"setting": s.json(), "seconds": seconds, "outputs": out, "errors": errors}));
    }
    let reference_row = rows[0].clone();
    let scatter = scatter(&rows);
    let doc = json!({
        "cemdem_version": env!("CARGO_PKG_VERSION"),
        "scene": loaded.name,
        "threads": threads,
        "reference": reference_row,
        "rows": rows,
        "scatter": scatter,
        "error_definition": "largest relative change from the reference over the probes (moduli), at the highest curve pressure (porosity), of the 1%-crushed onset pressure",
    });
    crate::output::atomic::write_json(&a.out.join("tradeoff.json"), &doc)?;
    crate::output::atomic::write_bytes(&a.out.join("tradeoff.md"), markdown(&doc).as_bytes())?;
    if let Err(e) = plot(&doc, &a.out.join("tradeoff.png")) {
        eprintln!("warning: cannot write {}: {e:#}", a.out.join("tradeoff.png").display());
    }
    if !a.quiet {
        eprintln!("wrote {}, tradeoff.md and tradeoff.png", a.out.join("tradeoff.json").display());
    }
    Ok(())
}

/// The key outputs whose changes the study reports.
const OUTPUTS: [&str; 4] = ["bulk_modulus", "shear_modulus", "porosity_at_max_pressure", "crushing_onset_pressure"];

/// How many other seeds measure the pack-to-pack scatter.
const SCATTER_SEEDS: u64 = 2;

/// The pack-to-pack scatter: per output, the largest change of the rows that differ from the
/// default setting by their seed only (`seed-*`), `null` where none finished.
fn scatter(rows: &[Value]) -> Value {
    let seeds: Vec<&Value> = rows
        .iter()
        .filter(|r| r["setting"]["name"].as_str().is_some_and(|n| n.starts_with("seed-")) && r.get("errors").is_some())
        .collect();
    Value::Object(
        OUTPUTS
            .iter()
            .filter_map(|k| {
                let largest = seeds.iter().filter_map(|r| r["errors"][*k].as_f64()).reduce(f64::max)?;
                Some((k.to_string(), json!(largest)))
            })
            .collect(),
    )
}

fn markdown(doc: &Value) -> String {
    let rows = doc["rows"].as_array().cloned().unwrap_or_default();
    let ref_seconds = rows.first().and_then(|r| r["seconds"].as_f64()).unwrap_or(f64::NAN);
    // a scene without cement stages has no fidelity axis: its reference is the scene as it is
    let cemented = rows.first().is_some_and(|r| r["setting"]["fidelity"].is_string());
    let (reference, seeds) = if cemented {
        ("exact fidelity at the scene's time-step safety factor", "`table-r1`")
    } else {
        ("the scene as it is: it has no cement stage, so no fidelity to vary", "the reference's setting")
    };
    // studies made before the step budget have none to describe
    let budgeted = rows.iter().any(|r| r["setting"]["step_budget"].is_u64());
    let budget_note = if budgeted {
        format!(" The settings after the reference have a step budget per stage of {STEP_BUDGET_FACTOR} times the reference's longest stage, scaled by their time step (`step_budget` in tradeoff.json): one that does not settle within it fails.")
    } else {
        String::new()
    };
    let mut s = format!(
        "# Speed/accuracy trade of {}\n\nRelative change of each output from the reference ({reference}); time relative to the reference's ({:.1} s, {} thread(s)). `seed-2` and `seed-3` are {seeds} on the next two seeds: the pack-to-pack scatter (last line), below which a setting's change is not resolved by one run.{budget}\n\n| setting | fidelity | safety | particles | seed | time | K | G | porosity | onset |\n|---|---|---|---|---|---|---|---|---|---|\n",
        doc["scene"].as_str().unwrap_or(""),
        ref_seconds,
        doc["threads"],
        budget = budget_note,
    );
    let e = |r: &Value, k: &str| r["errors"][k].as_f64().map(|x| format!("{x:.2e}")).unwrap_or("–".into());
    for r in &rows {
        let st = &r["setting"];
        let fid = match (st["fidelity"].as_str(), st["table_resolution"].as_u64()) {
            (Some("table"), Some(n)) => format!("table (resolution {n})"),
            (Some(f), _) => f.to_string(),
            (None, _) => "–".into(),
        };
        if let Some(f) = r["failed"].as_str() {
            // the diagnosis without the list of the files the stopped run kept (in tradeoff.json)
            let f = f.split(" (kept: ").next().unwrap_or(f);
            s += &format!(
                "| {} | {fid} | {} | {} | {} | failed: {f} | | | | |\n",
                st["name"].as_str().unwrap_or(""),
                st["time_step_safety"],
                st["particles"],
                st["seed"]
            );
            continue;
        }
        s += &format!(
            "| {} | {fid} | {} | {} | {} | {:.2}× | {} | {} | {} | {} |\n",
            st["name"].as_str().unwrap_or(""),
            st["time_step_safety"],
            st["particles"],
            st["seed"],
            r["seconds"].as_f64().unwrap_or(f64::NAN) / ref_seconds,
            e(r, "bulk_modulus"),
            e(r, "shear_modulus"),
            e(r, "porosity_at_max_pressure"),
            e(r, "crushing_onset_pressure"),
        );
    }
    let sc = |k: &str| doc["scatter"][k].as_f64().map(|x| format!("{x:.2e}")).unwrap_or("–".into());
    s += &format!(
        "| **pack-to-pack scatter** (largest of the seed rows) | | | | | | {} | {} | {} | {} |\n",
        sc("bulk_modulus"),
        sc("shear_modulus"),
        sc("porosity_at_max_pressure"),
        sc("crushing_onset_pressure"),
    );
    s
}

/// `cemdem figure DIR` on a study's directory: `DIR/tradeoff.md` and `DIR/tradeoff.png` redrawn
/// from `DIR/tradeoff.json`.
pub fn redraw(dir: &Path) -> anyhow::Result<()> {
    let path = dir.join("tradeoff.json");
    let text = std::fs::read(&path).map_err(|e| InputError(format!("cannot read {}: {e}", path.display())))?;
    let doc: Value = serde_json::from_slice(&text)
        .map_err(|e| InputError(format!("{}: not a tradeoff study ({e})", path.display())))?;
    if doc["rows"].as_array().is_none_or(|r| r.is_empty()) {
        return Err(InputError(format!("{}: not a tradeoff study (no \"rows\")", path.display())).into());
    }
    crate::output::atomic::write_bytes(&dir.join("tradeoff.md"), markdown(&doc).as_bytes())?;
    eprintln!("wrote {}", dir.join("tradeoff.md").display());
    // as the study itself does: a plot without points is not drawn, and the table stands
    match plot(&doc, &dir.join("tradeoff.png")) {
        Ok(()) => eprintln!("wrote {}", dir.join("tradeoff.png").display()),
        Err(e) => eprintln!("warning: cannot write {}: {e:#}", dir.join("tradeoff.png").display()),
    }
    Ok(())
}

/// Pareto plot: wall time (relative to the reference) against the largest error of each row.
fn plot(doc: &Value, out: &Path) -> anyhow::Result<()> {
    crate::plot::register_fonts();
    let rows = doc["rows"].as_array().cloned().unwrap_or_default();
    let ref_seconds = rows.first().and_then(|r| r["seconds"].as_f64()).unwrap_or(1.0);
    let pts: Vec<(String, f64, f64)> = rows
        .iter()
        .skip(1)
        .filter_map(|r| {
            let worst = r["errors"].as_object()?.values().filter_map(|v| v.as_f64()).fold(0.0, f64::max);
            Some((r["setting"]["name"].as_str()?.to_string(), r["seconds"].as_f64()? / ref_seconds, worst.max(1e-7)))
        })
        .collect();
    if pts.is_empty() {
        anyhow::bail!("no setting besides the reference finished");
    }
    let (tmin, tmax) = pts.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| (a.min(p.1), b.max(p.1)));
    let (emin, emax) = pts.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| (a.min(p.2), b.max(p.2)));
    crate::output::atomic::write_via_path(out, |tmp| {
        let root = BitMapBackend::new(tmp, (900, 650)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(format!("speed/accuracy: {}", doc["scene"].as_str().unwrap_or("")), ("sans-serif", 22))
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(
                (tmin / 1.5..tmax * 1.5).log_scale().with_key_points(crate::plot::ticks_125(tmin / 1.5, tmax * 1.5)),
                (emin / 3.0..emax * 3.0).log_scale(),
            )?;
        chart
            .configure_mesh()
            .x_desc("wall time / reference's")
            .y_desc("largest relative change of K, G, porosity, onset")
            .label_style(("sans-serif", 15))
            .draw()?;
        let blue = RGBColor(40, 100, 200);
        // each setting's name beside its point, not on it
        chart.draw_series(pts.iter().map(|(name, t, e)| {
            EmptyElement::at((*t, *e))
                + Circle::new((0, 0), 6, blue.filled())
                + Text::new(name.clone(), (9, -7), ("sans-serif", 15).into_font())
        }))?;
        // the settings that did not finish have no point: say which
        let failed: Vec<&str> =
            rows.iter().filter(|r| r.get("failed").is_some()).filter_map(|r| r["setting"]["name"].as_str()).collect();
        if !failed.is_empty() {
            root.draw(&Text::new(
                format!("failed (no point; see tradeoff.md): {}", failed.join(", ")),
                (110, 628),
                ("sans-serif", 15).into_font().color(&RGBColor(180, 40, 40)),
            ))?;
        }
        root.present()?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(name: &str, fidelity: Option<&str>, extra: Value) -> Value {
        let mut r = json!({
            "setting": {"name": name, "fidelity": fidelity, "table_resolution": 1, "time_step_safety": 0.15, "particles": 100, "seed": 1},
            "seconds": 2.0,
            "errors": {"porosity_at_max_pressure": 0.0},
        });
        r.as_object_mut().unwrap().extend(extra.as_object().unwrap().clone());
        r
    }

    /// The table says what its reference is: exact fidelity for a cemented scene, the scene
    /// itself for an uncemented one (no fidelity axis); a failed setting's cell gives the
    /// diagnosis without the stopped run's file list, which stays in the JSON.
    #[test]
    fn the_markdown_names_the_reference_and_keeps_failures_short() {
        let failed =
            json!({"failed": "stage 5 did not reach equilibrium; lower time.safety (kept: runs/x/trajectory.mcap)"});
        let uncemented = json!({"scene": "u", "threads": 2, "rows": [row("reference", None, json!({})), row("safety-x2", None, failed)]});
        let md = markdown(&uncemented);
        assert!(md.contains("no fidelity to vary") && md.contains("the reference's setting"), "{md}");
        assert!(md.contains("failed: stage 5 did not reach equilibrium; lower time.safety |"), "{md}");
        assert!(!md.contains("kept:"), "{md}");
        assert!(!md.contains("step budget"), "a study without budgets (made before them): {md}");
        let mut budgeted = row("safety-x2", None, json!({}));
        budgeted["setting"]["step_budget"] = json!(25_000);
        let with_budget = json!({"scene": "u", "threads": 2, "rows": [row("reference", None, json!({})), budgeted]});
        assert!(markdown(&with_budget).contains("step budget per stage of 5 times"));
        let cemented = json!({"scene": "c", "threads": 2, "rows": [row("reference", Some("exact"), json!({}))]});
        let md = markdown(&cemented);
        assert!(md.contains("exact fidelity") && md.contains("`table-r1` on the next two seeds"), "{md}");
    }

    /// A setting after the reference may take the factor times the reference's longest stage,
    /// scaled by the ratio of the time steps, and its scene says so where that is lower than
    /// what the scene allows.
    #[test]
    fn a_setting_after_the_reference_gets_a_step_budget_scaled_by_its_time_step() {
        let reference = json!({"stage_timers": [{"steps": 4000}, {"steps": 10000}, {"steps": 300}]});
        assert_eq!(step_budget(&reference, 0.25, 0.25), Some(50_000));
        assert_eq!(step_budget(&reference, 0.25, 0.5), Some(25_000));
        assert_eq!(step_budget(&reference, 0.25, 0.125), Some(100_000));
        assert_eq!(step_budget(&json!({"stage_timers": [{"steps": 10}]}), 0.25, 0.25), Some(1000));
        assert_eq!(step_budget(&json!({}), 0.25, 0.25), None);
        let scene = "[scene]\nname = \"x\"\n[[stage]]\nkind = \"compact\"\npressure = 1e6\nmax_steps = 3000000\n[[stage]]\nkind = \"probe\"\nmax_steps = 1000\n[[stage]]\nkind = \"compact\"\npressure = 2e6\n";
        let setting = |budget| Setting {
            name: "s".into(),
            fidelity: None,
            table_resolution: 1,
            safety: 0.5,
            particles: 100,
            seed: 1,
            step_budget: budget,
        };
        let doc: toml::Table = toml::from_str(&apply(scene, &setting(Some(25_000)), 2_000_000).unwrap()).unwrap();
        assert_eq!(doc["loading"]["max_steps_per_stage"].as_integer(), Some(25_000));
        assert_eq!(doc["stage"][0]["max_steps"].as_integer(), Some(25_000));
        assert_eq!(doc["stage"][1]["max_steps"].as_integer(), Some(1000), "already below the budget");
        assert!(doc["stage"][2].get("max_steps").is_none(), "the scene's budget applies to it");
        // the reference: the scene's own budgets
        let doc: toml::Table = toml::from_str(&apply(scene, &setting(None), 2_000_000).unwrap()).unwrap();
        assert!(doc.get("loading").is_none());
        assert_eq!(doc["stage"][0]["max_steps"].as_integer(), Some(3_000_000));
    }
}
