//! `cemdem run SCENE.toml --out DIR`: run a scene, write `DIR/summary.json` and
//! `DIR/trajectory.mcap` and the key figure `DIR/porosity_vs_pressure.png`; with `--rerun` (or `--rerun-connect`, `--save`) also stream it to Rerun.

use crate::output::frame::Frame;
use crate::output::mcap_sink::McapSink;
use crate::output::viewer_options::{Destination, ViewerOptions};
use crate::InputError;
use engine::measures::StateMeasures;
use engine::observer::{Observer, StageReport};
use engine::Simulation;
use indicatif::ProgressBar;
use scenarios::{Overrides, RunError, Scene};
use serde_json::json;
use std::path::Path;
use std::time::Instant;

/// Fans the engine's reports out to the trajectory sink and the progress bar, timing output.
struct Reporter {
    sink: McapSink,
    #[cfg(feature = "viewer")]
    viewer: Option<crate::output::rerun_sink::RerunSink>,
    /// the first error of the viewer stream (the run goes on; reported at the end)
    viewer_error: Option<String>,
    bar: Option<ProgressBar>,
    stages: usize,
    output_seconds: f64,
    started: Instant,
}

impl Observer for Reporter {
    fn frame(&mut self, sim: &Simulation, m: &StateMeasures) {
        let t = Instant::now();
        let frame = Frame::capture(sim, m);
        self.sink.write_frame(&frame);
        #[cfg(feature = "viewer")]
        if let Some(v) = &mut self.viewer {
            if let Err(e) = v.log_frame(&frame) {
                self.viewer_error.get_or_insert(format!("{e:#}"));
            }
        }
        self.output_seconds += t.elapsed().as_secs_f64();
    }
    fn stage(&mut self, sim: &Simulation, r: &StageReport) {
        self.sink.stage(sim, r);
        #[cfg(feature = "viewer")]
        if let Some(v) = &self.viewer {
            let logged = serde_json::to_value(r).map_err(anyhow::Error::from).and_then(|j| v.log_stage(r.stage, &j));
            if let Err(e) = logged {
                self.viewer_error.get_or_insert(format!("{e:#}"));
            }
        }
        if let Some(b) = &self.bar {
            b.set_position(r.stage as u64 + 1);
            b.println(format!(
                "stage {}/{}: {:.3e} Pa  porosity {:.4}  coordination {:.3}  ({} steps)",
                r.stage + 1,
                self.stages,
                r.measures.pressure,
                r.measures.porosity,
                r.measures.coordination,
                r.steps
            ));
        }
    }
    fn progress(&mut self, stage: usize, pressure: f64, steps: u64) {
        if let Some(b) = &self.bar {
            let rate = steps as f64 / self.started.elapsed().as_secs_f64().max(1e-9);
            b.set_message(format!("stage {} · p = {:.3e} Pa · {:.0} steps/s", stage + 1, pressure, rate));
        }
    }
}

pub struct RunArgs<'a> {
    pub scene: &'a Path,
    pub out: &'a Path,
    pub particles: Option<usize>,
    pub threads: usize,
    pub seed: Option<u64>,
    pub quiet: bool,
    /// also stream to Rerun (a spawned viewer, a running one, or an .rrd file)
    pub rerun: Option<Destination>,
    #[cfg_attr(not(feature = "viewer"), allow(dead_code))]
    pub viewer: ViewerOptions,
}

pub fn run(a: RunArgs) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(a.scene)
        .map_err(|e| InputError(format!("cannot read scene {}: {e}", a.scene.display())))?;
    let scene = Scene::from_toml(&text, &a.scene.display().to_string()).map_err(|e| InputError(e.to_string()))?;
    if a.particles.is_some_and(|n| n < 2) {
        return Err(InputError("--particles: need at least 2".into()).into());
    }
    if a.threads == 0 || a.threads > 1024 {
        return Err(InputError(format!("--threads = {}: valid 1..=1024", a.threads)).into());
    }
    let mut check = scene.clone();
    if let Some(n) = a.particles {
        check.pack.particles = n;
    }
    check.validate().map_err(|e| InputError(e.to_string()))?;
    std::fs::create_dir_all(a.out).map_err(|e| InputError(format!("--out {}: {e}", a.out.display())))?;
    let seed = a.seed.unwrap_or(scene.scene.seed);
    let traj = a.out.join("trajectory.mcap");
    // the viewer first: a viewer that cannot start leaves no trajectory behind
    #[cfg(feature = "viewer")]
    let viewer = match &a.rerun {
        Some(d) => {
            let about =
                crate::view_cmd::about_markdown(env!("CARGO_PKG_VERSION"), &seed.to_string(), &text, a.viewer.color_by);
            Some(crate::output::rerun_sink::RerunSink::open(
                d,
                a.viewer.clone(),
                &a.scene.display().to_string(),
                &about,
            )?)
        }
        None => None,
    };
    #[cfg(not(feature = "viewer"))]
    if a.rerun.is_some() {
        anyhow::bail!(crate::view_cmd::VIEWER_MISSING);
    }
    let sink = McapSink::create(&traj, &text, seed)?;
    let bar = if a.quiet {
        None
    } else {
        let b = crate::progress::bar("stages", scene.loading.pressures.len() as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "[{elapsed_precise}] {bar:30} {pos}/{len} stages (ETA {eta}) {msg}",
            )
            .expect("template"),
        );
        Some(b)
    };
    let mut reporter = Reporter {
        sink,
        #[cfg(feature = "viewer")]
        viewer,
        viewer_error: None,
        bar,
        stages: scene.loading.pressures.len(),
        output_seconds: 0.0,
        started: Instant::now(),
    };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(a.threads).build()?;
    let wall = Instant::now();
    let result =
        pool.install(|| scenarios::run(&scene, Overrides { particles: a.particles, seed: a.seed }, &mut reporter));
    if let Some(b) = &reporter.bar {
        b.finish_and_clear();
    }
    let output_seconds = reporter.output_seconds;
    reporter.sink.finish()?;
    #[cfg(feature = "viewer")]
    if let Some(v) = reporter.viewer.take() {
        if let Err(e) = v.finish() {
            reporter.viewer_error.get_or_insert(format!("{e:#}"));
        }
    }
    if let Some(e) = &reporter.viewer_error {
        eprintln!("warning: the Rerun stream failed ({e}); the run and its MCAP trajectory are complete");
    }
    let summary = match result {
        Ok(s) => s,
        Err(RunError::Scene(e)) => return Err(InputError(e.to_string()).into()),
        Err(e) => anyhow::bail!("{e} (the trajectory up to this point is in {})", traj.display()),
    };
    let doc = json!({
        "version": env!("CARGO_PKG_VERSION"),
        "scene_file": a.scene.display().to_string(),
        "scene": toml::from_str::<toml::Value>(&text).ok(),
        "seed": summary.seed,
        "threads": a.threads,
        "particles": summary.particles,
        "time_step": summary.time_step,
        "initial_porosity": summary.initial_porosity,
        "total_steps": summary.total_steps,
        "wall_seconds": wall.elapsed().as_secs_f64(),
        "timers": {
            "neighbor_seconds": summary.timers.neighbor_seconds,
            "force_seconds": summary.timers.force_seconds,
            "integration_seconds": summary.timers.integration_seconds,
            "output_seconds": output_seconds,
            "neighbor_builds": summary.timers.neighbor_builds,
            "steps": summary.timers.steps,
        },
        "curve": summary.curve,
    });
    let figure = a.out.join("porosity_vs_pressure.png");
    let title = format!(
        "Hydrostatic compaction: {} ({} particles, seed {})",
        scene.scene.name, summary.particles, summary.seed
    );
    crate::plot::plot_compaction(&summary.curve, summary.initial_porosity, &title, &figure)?;
    let tmp = a.out.join("summary.json.partial");
    std::fs::write(&tmp, serde_json::to_vec_pretty(&doc)?)?;
    std::fs::rename(&tmp, a.out.join("summary.json"))?;
    if !a.quiet {
        eprintln!("wrote {}, {} and {}", a.out.join("summary.json").display(), traj.display(), figure.display());
    }
    Ok(())
}
