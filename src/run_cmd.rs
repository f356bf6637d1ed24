//! `cemdem run SCENE --out DIR`: run a scene (a file, or a shipped scene by name), write
//! `DIR/summary.json`, `DIR/trajectory.mcap`, `DIR/checkpoint.ckpt` (every stage end) and the
//! key figure `DIR/porosity_vs_pressure.png`; `--restart CKPT` continues a run from a
//! checkpoint; with `--rerun` (or `--rerun-connect`, `--save`) also stream it to Rerun.
//!
//! Order of the outputs: the summary is written first once the run ends, then the figure, then
//! the viewer stream is flushed (with a timeout): an optional output that fails never takes
//! the results with it. A run that stops (exit 1) writes `DIR/partial_summary.json` (the
//! stages it finished, and why it stopped) instead of `summary.json`.

use crate::output::frame::{BondEventMessage, Frame};
use crate::output::mcap_sink::McapSink;
use crate::output::viewer_options::{Destination, ViewerOptions};
use crate::InputError;
use engine::measures::StateMeasures;
use engine::observer::{Observer, StageReport};
use engine::Simulation;
use indicatif::ProgressBar;
use scenarios::runner::{self, RunOptions};
use scenarios::{Overrides, RunError, Scene};
use serde_json::json;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::Instant;

/// Fans the engine's reports out to the trajectory sink, the viewer and the progress output,
/// timing output.
struct Reporter {
    sink: McapSink,
    #[cfg(feature = "viewer")]
    viewer: Option<crate::output::rerun_sink::RerunSink>,
    /// the first error of the viewer stream (the run goes on; reported at the end)
    viewer_error: Option<String>,
    progress: Progress,
    /// `[label] ` before every line (empty for a single run)
    prefix: String,
    stages: usize,
    output_seconds: f64,
    started: Instant,
    stage_started: Instant,
    last_frame_step: Option<u64>,
    /// bond events already written to `/bond_events`
    events_written: usize,
}

/// Progress output: a bar on a terminal, one line per stage otherwise, or nothing.
enum Progress {
    Bar(ProgressBar),
    Lines,
    Quiet,
}

impl Reporter {
    fn log_frame(&mut self, sim: &Simulation, m: &StateMeasures) {
        // a stage that ends on a frame step has its frame already (the `/stages` message
        // references it by step)
        if self.last_frame_step == Some(sim.step_count) {
            return;
        }
        self.last_frame_step = Some(sim.step_count);
        let t = Instant::now();
        let frame = Frame::capture(sim, m);
        self.sink.write_frame(&frame);
        let events = sim.bond_events();
        if events.len() > self.events_written {
            let new: Vec<_> = events[self.events_written..].iter().map(BondEventMessage::from_event).collect();
            self.sink.write_bond_events(&new);
            self.events_written = events.len();
        }
        #[cfg(feature = "viewer")]
        if let Some(v) = &mut self.viewer {
            if let Err(e) = v.log_frame(&frame) {
                self.viewer_error.get_or_insert(format!("{e:#}"));
            }
        }
        self.output_seconds += t.elapsed().as_secs_f64();
    }
}

impl Observer for Reporter {
    fn frame(&mut self, sim: &Simulation, m: &StateMeasures) {
        self.log_frame(sim, m);
    }
    fn stage_end_frame(&mut self, sim: &Simulation, m: &StateMeasures) {
        self.log_frame(sim, m);
    }
    fn stage(&mut self, sim: &Simulation, r: &StageReport) {
        self.sink.stage(sim, r);
        #[cfg(feature = "viewer")]
        if let Some(v) = &self.viewer {
            let logged = serde_json::to_value(r).map_err(anyhow::Error::from).and_then(|j| v.log_stage(&j));
            if let Err(e) = logged {
                self.viewer_error.get_or_insert(format!("{e:#}"));
            }
        }
        let m = &r.measures;
        let line = format!(
            "stage {}/{} ({}): p = {:.4} MPa  porosity {:.4}  Z = {:.3}  step {}  {:.1} s{}",
            r.stage,
            self.stages,
            r.kind,
            m.pressure / 1e6,
            m.porosity,
            m.coordination,
            r.steps,
            self.stage_started.elapsed().as_secs_f64(),
            if r.equilibrated { "" } else { "  (not equilibrated)" }
        );
        self.stage_started = Instant::now();
        match &self.progress {
            Progress::Bar(b) => {
                b.set_position(r.stage as u64);
                b.println(line);
            }
            Progress::Lines => eprintln!("{}{line}", self.prefix),
            Progress::Quiet => {}
        }
    }
    fn note(&mut self, message: &str) {
        match &self.progress {
            Progress::Bar(b) => b.println(format!("note: {message}")),
            Progress::Lines => eprintln!("{}note: {message}", self.prefix),
            Progress::Quiet => {}
        }
    }
    fn progress(&mut self, stage: usize, pressure: f64, steps: u64) {
        if let Progress::Bar(b) = &self.progress {
            let rate = steps as f64 / self.started.elapsed().as_secs_f64().max(1e-9);
            b.set_message(format!("stage {stage} · p = {:.4} MPa · step {steps} · {rate:.0} steps/s", pressure / 1e6));
        }
    }
}

pub struct RunArgs<'a> {
    pub scene: &'a str,
    pub out: &'a Path,
    pub particles: Option<usize>,
    pub threads: usize,
    pub seed: Option<u64>,
    pub quiet: bool,
    pub restart: Option<&'a Path>,
    /// `--allow-changed-stages`: the stages the checkpoint's run had not begun may differ
    pub allow_changed_stages: bool,
    pub checkpoint_every: Option<u64>,
    /// where contact-law tables are cached (None: the runner's default)
    pub table_dir: Option<&'a Path>,
    /// also stream to Rerun (a spawned viewer, a running one, or an .rrd file)
    pub rerun: Option<Destination>,
    #[cfg_attr(not(feature = "viewer"), allow(dead_code))]
    pub viewer: ViewerOptions,
    /// prefix of every progress line, and lines instead of a bar (runs side by side)
    pub label: Option<&'a str>,
}

/// The scene of a run: its text, parsed scene and the name it goes by.
pub struct LoadedScene {
    pub name: String,
    pub text: String,
    pub scene: Scene,
}

/// The scene with `overrides` applied and validated, its starting pack built once: the bad
/// input a run would find at its start (a value out of range, a pack too small for its cell, a
/// pack file that does not fit) as exit 2 naming the scene, before a study that runs scenes
/// (`compare`, `tradeoff`) writes anything.
pub fn checked_scene(loaded: &LoadedScene, overrides: runner::Overrides) -> anyhow::Result<Scene> {
    let bad = |e: runner::RunError| InputError(format!("{}: {e}", loaded.name));
    let effective = runner::effective_scene(&loaded.scene, overrides).map_err(bad)?;
    runner::initial_state(&effective).map_err(bad)?;
    Ok(effective)
}

/// A scene file, or a shipped scene by name (`hydrostatic-uncemented`); exit 2 if neither.
pub fn load_scene(arg: &str) -> anyhow::Result<LoadedScene> {
    load_scene_noting(arg, true)
}

/// [`load_scene`], printing the unit notes only when `print_notes` (the runs that `compare` and
/// `tradeoff` make have had their scene's notes printed once already).
fn load_scene_noting(arg: &str, print_notes: bool) -> anyhow::Result<LoadedScene> {
    let path = Path::new(arg);
    let (name, text, base) = if path.is_file() {
        let text = std::fs::read_to_string(path)
            .map_err(|e| InputError(format!("cannot read scene {}: {e}", path.display())))?;
        (path.display().to_string(), text, path.parent().map(Path::to_path_buf))
    } else if let Some((file, text)) = crate::shipped::find(arg) {
        (format!("{file} (shipped)"), text.to_string(), None)
    } else {
        return Err(InputError(format!(
            "scene {arg}: no such file, and no shipped scene of that name (shipped: {}; `cemdem scenarios` lists them)",
            crate::shipped::names().join(", ")
        ))
        .into());
    };
    scenarios::units::take_notes();
    let mut scene = Scene::from_toml(&text, &name).map_err(|e| InputError(e.to_string()))?;
    scene.base_dir = base;
    // what each unit suffix was read as, once per distinct value, on one line
    let mut notes = scenarios::units::take_notes();
    let mut seen = std::collections::HashSet::new();
    notes.retain(|n| seen.insert(n.clone()));
    if print_notes && !notes.is_empty() {
        eprintln!("{}: units read as {}", name, notes.join(", "));
    }
    Ok(LoadedScene { name, text, scene })
}

/// Make `dir` (and its parents) for outputs and check a file can be written there; exit 2
/// naming the path otherwise. Every command treats an output directory this way.
pub fn prepare_output_dir(flag: &str, dir: &Path) -> anyhow::Result<()> {
    if dir.exists() && !dir.is_dir() {
        return Err(InputError(format!("{flag} {}: exists and is not a directory", dir.display())).into());
    }
    if !dir.exists() {
        std::fs::create_dir_all(dir)
            .map_err(|e| InputError(format!("{flag} {}: cannot create the directory: {e}", dir.display())))?;
    }
    tempfile::NamedTempFile::new_in(dir)
        .map_err(|e| InputError(format!("{flag} {}: cannot write there: {e}", dir.display())))?;
    Ok(())
}

/// An output file named by `flag`: its directory is made like [`prepare_output_dir`]'s (every
/// command creates missing parents, as `run` does) and checked writable, and the file must not
/// be a directory — all before any work (exit 2 naming the path).
pub fn prepare_output_file(flag: &str, file: &Path) -> anyhow::Result<()> {
    if file.is_dir() {
        return Err(InputError(format!("{flag} {}: is a directory; give a file name", file.display())).into());
    }
    let dir = file.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    prepare_output_dir(flag, dir)
}

/// The output files of a run: none of them may be a directory (exit 2 before the run).
fn check_output_files(files: &[PathBuf]) -> anyhow::Result<()> {
    for f in files {
        if f.is_dir() {
            return Err(
                InputError(format!("{}: is a directory, so the run could not write this output", f.display())).into()
            );
        }
    }
    Ok(())
}

/// Where a stopped run puts the summary of the stages it completed (`summary.json` is written
/// by a finished run only, so that its presence means the run finished).
pub const PARTIAL_SUMMARY_FILE: &str = "partial_summary.json";

/// The moduli figure of a run with probe stages.
pub const MODULI_FIGURE: &str = "moduli_vs_cement.png";

/// The stress–strain figure of a run with strain stages.
pub const STRAIN_FIGURE: &str = "stress_strain.png";

/// The process' Ctrl-C flag, its handler installed on first use: the first Ctrl-C (SIGINT,
/// SIGTERM, SIGHUP) asks every run to stop at its next servo check with a checkpoint of that state
/// (exit 130), a second one quits at once.
fn interrupt_flag() -> Arc<AtomicBool> {
    static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    FLAG.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        let seen = flag.clone();
        let installed = ctrlc::set_handler(move || {
            if seen.swap(true, Ordering::Relaxed) {
                eprintln!("\ninterrupted again: quitting now (the last checkpoint stays)");
                std::process::exit(130);
            }
            eprintln!("\ninterrupt: stopping at the next check, with a checkpoint (Ctrl-C again to quit now)");
        });
        if let Err(e) = installed {
            eprintln!("warning: Ctrl-C will end the run without a checkpoint ({e})");
        }
        flag
    })
    .clone()
}

/// What `summary.json` records besides the runner's summary.
struct SummaryContext<'a> {
    loaded: &'a LoadedScene,
    effective: &'a Scene,
    threads: usize,
    wall_seconds: f64,
    output_seconds: f64,
    restarted_from: Option<&'a str>,
}

/// `summary.json`'s document (and a stopped run's `partial_summary.json`'s, less its
/// `"status"` and `"stopped"`).
fn summary_doc(c: &SummaryContext, summary: &runner::RunSummary) -> serde_json::Value {
    let blocks = summary.schedule_blocks;
    json!({
        "version": env!("CARGO_PKG_VERSION"),
        "scene_file": c.loaded.name,
        "scene": toml::from_str::<toml::Value>(&c.loaded.text).ok(),
        "scene_si": c.effective.canonical_json(),
        "seed": summary.seed,
        "threads": c.threads,
        "parallelism": {
            "threads_requested": c.threads,
            "schedule_blocks": blocks,
            "threads_used_by_pair_loop": c.threads.min(blocks),
        },
        "particles": summary.particles,
        "time_step": summary.time_step,
        "initial_porosity": summary.initial_porosity,
        "total_steps": summary.total_steps,
        "wall_seconds": c.wall_seconds,
        "restarted_from": c.restarted_from.map(|p| json!({"checkpoint": p, "step": summary.restarted_from_step})),
        "timers": {
            "neighbor_seconds": summary.timers.neighbor_seconds,
            "force_seconds": summary.timers.force_seconds,
            "integration_seconds": summary.timers.integration_seconds,
            "output_seconds": c.output_seconds,
            "crushing_seconds": summary.crushing_seconds,
            "neighbor_builds": summary.timers.neighbor_builds,
            "steps": summary.timers.steps,
        },
        "stage_timers": summary.stage_timers,
        "curve": summary.curve,
        "bonds": summary.bonds,
        "bond_failures": bond_failures(&summary.bond_events),
        "cement": summary.cementation,
        "grain_failures": grain_failures(&summary.crush_events),
        "crushing": crushing_report(c.effective, summary),
        "crush_events": summary.crush_events,
        "moduli": summary.moduli,
        "strain_paths": summary.strain_paths,
    })
}

/// Broken bonds by where their cement failed (the engine's events, counted).
fn bond_failures(events: &[engine::bonds::BondEvent]) -> serde_json::Value {
    let mut counts = serde_json::Map::new();
    for k in ["center", "contact_edge", "cement_edge", "interior", "bond", "grain_crushed"] {
        counts.insert(k.into(), json!(events.iter().filter(|e| e.location_name() == k).count()));
    }
    serde_json::Value::Object(counts)
}

/// Crushed grains by where on the grain the failing stress sat.
fn grain_failures(events: &[engine::crushing::CrushEvent]) -> serde_json::Value {
    let mut counts = serde_json::Map::new();
    for k in ["hertz_contact", "contact_edge", "cement_edge"] {
        counts.insert(k.into(), json!(events.iter().filter(|e| e.point.name() == k).count()));
    }
    serde_json::Value::Object(counts)
}

/// The crushing model, its calibration and what it did (null when the scene has no crushing).
fn crushing_report(scene: &scenarios::Scene, summary: &runner::RunSummary) -> serde_json::Value {
    let Some(c) = &scene.crushing else { return serde_json::Value::Null };
    let jumps: Vec<f64> =
        summary.crush_energy.iter().filter(|e| e.before > 0.0).map(|e| (e.after - e.before) / e.before).collect();
    json!({
        "criterion": "largest tensile surface stress of the grain's contacts (Boussinesq; (1-2nu)p0/3 at a Hertz contact edge) >= Weibull strength",
        "weibull_modulus": c.weibull_modulus,
        "characteristic_strength": c.characteristic_strength,
        "reference_diameter": c.reference_diameter,
        "min_radius": c.min_radius,
        "seed": c.seed.unwrap_or(summary.seed),
        "calibration": c.calibration,
        "crushed_grains": summary.crush_events.len(),
        "crushed_original_grains": summary.crush_events.iter().filter(|e| e.generation == 0).count(),
        "fines_volume": summary.fines_volume,
        "energy_checks": summary.crush_energy.len(),
        "max_relative_energy_jump": jumps.iter().copied().fold(0.0f64, |m, j| m.max(j.abs())),
        "mean_relative_energy_jump": if jumps.is_empty() { 0.0 } else { jumps.iter().sum::<f64>() / jumps.len() as f64 },
    })
}

pub fn run(a: RunArgs) -> anyhow::Result<()> {
    // a labelled run is one of several (compare, tradeoff), whose command printed the notes
    let loaded = load_scene_noting(a.scene, a.label.is_none())?;
    let scene = &loaded.scene;
    if a.particles.is_some_and(|n| n < 2) {
        return Err(InputError("--particles: need at least 2".into()).into());
    }
    if a.threads == 0 || a.threads > 1024 {
        return Err(InputError(format!("--threads = {}: valid 1..=1024", a.threads)).into());
    }
    if a.checkpoint_every == Some(0) {
        return Err(InputError("--checkpoint-every = 0: valid 1 and up (steps)".into()).into());
    }
    let cli_overrides = Overrides { particles: a.particles, seed: a.seed };
    // a restart: the checkpoint must be sound and made by this scene (overrides default to its own)
    let restart = match a.restart {
        None => None,
        Some(path) => {
            let c = runner::read_checkpoint(path).map_err(|e| InputError(format!("--restart: {e}")))?;
            let overrides =
                Overrides { particles: a.particles.or(c.overrides.particles), seed: a.seed.or(c.overrides.seed) };
            let changed = runner::checkpoint_matches(scene, overrides, &c).map_err(|e| {
                InputError(format!(
                    "--restart {}: {e}; restart with the scene (and --particles, --seed) that made it",
                    path.display()
                ))
            })?;
            if let Some(changed) = changed {
                if !a.allow_changed_stages {
                    return Err(InputError(format!(
                        "--restart {}: the checkpoint was made by another scene (first difference at {}, in stage {}, which its run had not begun); restart with the scene that made it, or add --allow-changed-stages to go on with this scene's stages from stage {}",
                        path.display(),
                        changed.at,
                        changed.first,
                        changed.first
                    ))
                    .into());
                }
                eprintln!(
                    "note: --restart {}: this scene differs from the checkpoint's from stage {} on (first difference at {}), which its run had not begun; it goes on from step {} with this scene's stages",
                    path.display(),
                    changed.first,
                    changed.at,
                    c.state.sim.step_count
                );
            }
            Some(c)
        }
    };
    let overrides = restart.as_ref().map(|c| c.overrides).unwrap_or(cli_overrides);
    let effective = runner::effective_scene(scene, overrides).map_err(|e| InputError(e.to_string()))?;
    let out_existed = a.out.exists();
    prepare_output_dir("--out", a.out)?;
    let traj = a.out.join("trajectory.mcap");
    let summary_path = a.out.join("summary.json");
    let figure = a.out.join("porosity_vs_pressure.png");
    check_output_files(&[
        traj.clone(),
        summary_path.clone(),
        a.out.join(PARTIAL_SUMMARY_FILE),
        figure.clone(),
        a.out.join(MODULI_FIGURE),
        a.out.join(STRAIN_FIGURE),
        a.out.join(runner::CHECKPOINT_FILE),
    ])?;
    let seed = effective.scene.seed;
    // the viewer first: a viewer that cannot start leaves no trajectory behind
    #[cfg(feature = "viewer")]
    let viewer = match &a.rerun {
        Some(d) => {
            let about = crate::view_cmd::about_markdown(
                env!("CARGO_PKG_VERSION"),
                &seed.to_string(),
                &loaded.text,
                a.viewer.color_by,
            );
            Some(crate::output::rerun_sink::RerunSink::open(d, a.viewer.clone(), &loaded.name, &about)?)
        }
        None => None,
    };
    #[cfg(not(feature = "viewer"))]
    if a.rerun.is_some() {
        anyhow::bail!(crate::view_cmd::VIEWER_MISSING);
    }
    // this run replaces the directory's trajectory: what described an earlier run goes with it
    // (a summary left beside a new trajectory would pass for this run's)
    for stale in [
        &summary_path,
        &a.out.join(PARTIAL_SUMMARY_FILE),
        &figure,
        &a.out.join(MODULI_FIGURE),
        &a.out.join(STRAIN_FIGURE),
    ] {
        if stale.is_file() {
            std::fs::remove_file(stale).map_err(|e| anyhow::anyhow!("cannot replace {}: {e}", stale.display()))?;
        }
    }
    // Ctrl-C is handled from here on (before the trajectory exists)
    let interrupt = interrupt_flag();
    let sink = McapSink::create(&traj, &loaded.text, seed)
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e:#}", traj.display()))?;
    let stages = effective.stages.len();
    let progress = if a.quiet {
        Progress::Quiet
    } else if std::io::stderr().is_terminal() && a.label.is_none() {
        let b = crate::progress::bar("stages", stages as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("[{elapsed_precise}] {bar:30} {pos}/{len} stages  {msg}")
                .expect("template"),
        );
        Progress::Bar(b)
    } else {
        Progress::Lines
    };
    let mut reporter = Reporter {
        sink,
        prefix: a.label.map(|l| format!("[{l}] ")).unwrap_or_default(),
        #[cfg(feature = "viewer")]
        viewer,
        viewer_error: None,
        progress,
        stages,
        output_seconds: 0.0,
        started: Instant::now(),
        stage_started: Instant::now(),
        last_frame_step: None,
        events_written: 0,
    };
    let options = RunOptions {
        checkpoint_dir: Some(a.out.to_path_buf()),
        checkpoint_every: a.checkpoint_every,
        table_dir: a.table_dir.map(Path::to_path_buf),
        interrupt: Some(interrupt),
    };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(a.threads).build()?;
    let wall = Instant::now();
    let restarted_from = a.restart.map(|p| p.display().to_string());
    let result = pool.install(|| match restart {
        Some(c) => runner::resume_or_stop(scene, c, &options, &mut reporter),
        None => scenarios::run_or_stop(scene, overrides, &options, &mut reporter),
    });
    if let Progress::Bar(b) = &reporter.progress {
        b.finish_and_clear();
    }
    let output_seconds = reporter.output_seconds;
    let trajectory_result = reporter.sink.finish();
    let context = SummaryContext {
        loaded: &loaded,
        effective: &effective,
        threads: a.threads,
        wall_seconds: wall.elapsed().as_secs_f64(),
        output_seconds,
        restarted_from: restarted_from.as_deref(),
    };
    let summary = match result {
        Ok(s) => s,
        Err(stop) => {
            if let RunError::Scene(e) = &stop.error {
                // bad input found once the run had started (the pack, a stage's values): exit
                // 2 and leave no trajectory of it behind (nor the directory, if this run made it)
                let _ = std::fs::remove_file(&traj);
                if !out_existed {
                    let _ = std::fs::remove_dir(a.out);
                }
                return Err(InputError(e.to_string()).into());
            }
            // what the run had finished goes to partial_summary.json (summary.json is a
            // finished run's alone), with where and why it stopped
            let mut kept = vec![traj.display().to_string()];
            if let Some(done) = &stop.completed {
                let mut doc = summary_doc(&context, done);
                doc["status"] = json!("stopped");
                doc["stopped"] = json!({
                    "cause": stop.error.cause(),
                    "reason": stop.error.to_string(),
                    "stage": stop.stage,
                    "stage_kind": stop.stage_kind,
                    "step": stop.step,
                    "state": stop.state,
                });
                let partial = a.out.join(PARTIAL_SUMMARY_FILE);
                match crate::output::atomic::write_json(&partial, &doc) {
                    Ok(()) => kept.push(partial.display().to_string()),
                    Err(e) => eprintln!("warning: cannot write {}: {e:#}", partial.display()),
                }
            }
            let checkpoint = a.out.join(runner::CHECKPOINT_FILE);
            if checkpoint.exists() {
                kept.push(if matches!(stop.error, RunError::Interrupted { .. }) {
                    format!("{} (the state it stopped at)", checkpoint.display())
                } else {
                    format!("{} (the last checkpoint before the stop: --restart from there)", checkpoint.display())
                });
            }
            let message = format!("{} (kept: {})", stop.error, kept.join(", "));
            if matches!(stop.error, RunError::Interrupted { .. }) {
                return Err(crate::Interrupted(message).into());
            }
            anyhow::bail!(message);
        }
    };
    let blocks = summary.schedule_blocks;
    if blocks < a.threads && !a.quiet {
        eprintln!(
            "note: {} particles make {blocks} block(s) of the pair loop's schedule (≈ {} particles each): the pair loop used at most {blocks} of the {} threads",
            summary.particles,
            engine::schedule::PARTICLES_PER_BLOCK,
            a.threads
        );
    }
    let mut doc = summary_doc(&context, &summary);
    doc["status"] = json!("completed");
    crate::output::atomic::write_json(&summary_path, &doc)?;
    let mut failures = Vec::new();
    if let Err(e) = trajectory_result {
        failures.push(format!("the trajectory {} is incomplete: {e:#}", traj.display()));
    }
    let title = format!("{} ({} particles, seed {})", effective.scene.name, summary.particles, summary.seed);
    let cemented: Vec<scenarios::CurvePoint> = summary.cementation.iter().filter_map(|c| c.state.clone()).collect();
    // the figures this run has data for, each written or its failure noted
    let mut written = vec![summary_path.display().to_string(), traj.display().to_string()];
    let moduli_figure = a.out.join(MODULI_FIGURE);
    let strain_figure = a.out.join(STRAIN_FIGURE);
    type Figure<'a> = (&'a Path, bool, &'a dyn Fn() -> anyhow::Result<()>);
    let figures: [Figure; 3] = [
        (&figure, summary.curve.iter().any(|c| c.pressure > 0.0), &|| {
            crate::plot::plot_compaction(&summary.curve, &cemented, summary.initial_porosity, &title, &figure)
        }),
        (&moduli_figure, !summary.moduli.is_empty(), &|| {
            crate::plot::plot_moduli(&summary.moduli, &title, &moduli_figure)
        }),
        (&strain_figure, !summary.strain_paths.is_empty(), &|| {
            crate::plot::plot_strain_paths(&summary.strain_paths, &title, &strain_figure)
        }),
    ];
    for (path, has_data, draw) in figures {
        if !has_data {
            continue;
        }
        match draw() {
            Ok(()) => written.push(path.display().to_string()),
            Err(e) => failures.push(format!("cannot write the figure {}: {e:#}", path.display())),
        }
    }
    #[cfg(feature = "viewer")]
    if let Some(v) = reporter.viewer.take() {
        if let Err(e) = v.finish() {
            reporter.viewer_error.get_or_insert(format!("{e:#}"));
        }
    }
    if let Some(e) = &reporter.viewer_error {
        eprintln!("warning: the Rerun stream failed ({e}); the run, its summary and its MCAP trajectory are complete");
    }
    if !a.quiet {
        let last = written.pop().expect("the summary at least");
        eprintln!("wrote {} and {last}", written.join(", "));
    }
    if !failures.is_empty() {
        anyhow::bail!("the run completed and {} is written, but: {}", summary_path.display(), failures.join("; "));
    }
    Ok(())
}
