//! Turn a scene into a run: pack → materials → engine → stages → summary.
//!
//! A run is a [`RunState`] — the simulation plus where the run is in its list of stages — that
//! the stages advance one after the other. The state is what a checkpoint stores, so a run
//! continued from a checkpoint ([`resume`]) is bit-identical to one that never stopped.
//!
//! Stage ends: a `compact` or `relax` stage ends at equilibrium — the unbalanced-force ratio
//! below `unbalanced_force` (mean |raw net force| / mean |contact force|, before local
//! damping) and every stress-controlled component within a tenth of `pressure_tolerance` of its
//! target (the servo converges to the target; the tolerance is the band it must be in). A
//! stage that reaches `max_steps` inside the band but short of that is accepted and marked
//! `converged: false`; one outside the band stops the run with a diagnosis. A `strain` stage
//! ends when its axis has strained by `strain`.
//!
//! The modules follow a run: `state` is what it carries and a checkpoint stores, `loading`
//! steps the compact, relax and strain stages to their ends, `cement` and `probe` are the
//! stages that do not step, `diagnosis` says why a stage did not settle and what to change,
//! `restart` writes checkpoints and matches one to a scene, and `records` are what
//! `summary.json` reports.

mod cement;
mod diagnosis;
mod error;
mod loading;
mod probe;
mod records;
mod restart;
mod state;

pub use cement::{default_table_dir, table_for};
pub use diagnosis::TargetSwings;
pub use error::{RunError, Stopped};
pub use records::{
    CementRecord, CrushEnergy, CurvePoint, ModuliRecord, RunSummary, Saturated, StageTimer, StrainPath,
    StrainPathPoint, STRAIN_PATH_POINTS,
};
pub use restart::{checkpoint_matches, read_checkpoint, ChangedStages};
pub use state::{PackCement, RunState, Snapshot, StageProgress};

use crate::checkpoint::Checkpoint;
use crate::scene::{RandomPack, Scene, SceneError};
use crate::stage::Stage;
use cement::cement_stage;
use engine::contact::HertzMindlin;
use engine::observer::Observer;
use engine::{Pack, Simulation};
use loading::{measured_point, run_stage};
use probe::probe_stage;
use restart::save_checkpoint;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// Command-line overrides of a scene.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Overrides {
    pub particles: Option<usize>,
    pub seed: Option<u64>,
}

/// Checkpointing of a run.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// where `checkpoint.ckpt` (every stage end, and every `checkpoint_every` steps) and the
    /// files of `checkpoint` stages go; `None`: no checkpoints
    pub checkpoint_dir: Option<PathBuf>,
    /// also checkpoint every this many steps (at the next servo check)
    pub checkpoint_every: Option<u64>,
    /// where contact-law tables are cached (None: [`default_table_dir`])
    pub table_dir: Option<PathBuf>,
    /// set from outside (e.g. on Ctrl-C) to stop the run at its next servo check, with a
    /// checkpoint of that state ([`RunError::Interrupted`])
    pub interrupt: Option<Arc<AtomicBool>>,
}

impl RunOptions {
    /// Whether the run was asked to stop.
    fn interrupted(&self) -> bool {
        self.interrupt.as_ref().is_some_and(|f| f.load(Ordering::Relaxed))
    }
}

/// The file every stage end (and `checkpoint_every`) replaces.
pub const CHECKPOINT_FILE: &str = "checkpoint.ckpt";

/// The scene with the command-line overrides applied, validated.
pub fn effective_scene(scene: &Scene, overrides: Overrides) -> Result<Scene, RunError> {
    let mut scene = scene.clone();
    if let Some(n) = overrides.particles {
        if scene.pack.file.is_some() {
            return Err(SceneError::Key {
                key: "--particles".into(),
                message: "the scene starts from pack.file: its particle count is the file's".into(),
            }
            .into());
        }
        scene.pack.particles = Some(n);
    }
    if let Some(s) = overrides.seed {
        scene.scene.seed = s;
    }
    scene.validate()?;
    Ok(scene)
}

/// The contact time step of a pack whose smallest grain has radius `r_min`: `time.safety` of
/// the Rayleigh time, lowered for strong viscous damping
/// ([`engine::contact::damping::time_step_factor`]: 1 from restitution 0.5 up), s.
pub fn contact_time_step(scene: &Scene, r_min: f64) -> Result<f64, RunError> {
    let (_, poisson, shear) = scene.elastic()?;
    let m = &scene.material;
    let rayleigh = Simulation::rayleigh_time(r_min, m.density, shear, poisson);
    let factor = engine::contact::damping::time_step_factor(m.restitution);
    // × 1.0 (restitution ≥ 0.5) is exact: those runs keep their step bit for bit
    Ok(scene.time.safety * rayleigh * factor)
}

/// The starting state of `scene` (overrides applied): its pack at rest, no stage begun.
pub fn initial_state(scene: &Scene) -> Result<RunState, RunError> {
    let (young, poisson, _) = scene.elastic()?;
    let m = &scene.material;
    let pack = match scene.random_pack()? {
        Some(RandomPack { particles, radius_min, radius_max, fraction }) => {
            Pack::random_loose(particles, radius_min, radius_max, fraction, scene.scene.seed)?
        }
        None => {
            let path = scene.pack_file().expect("a scene without a random pack has a file");
            let pack = Pack::read(&path)?;
            pack.cell.validate().map_err(engine::pack::PackError::Generation)?;
            pack
        }
    };
    let r_min = pack.radii.iter().cloned().fold(f64::INFINITY, f64::min);
    let law = HertzMindlin::new(young, poisson, m.restitution, m.friction);
    let dt = contact_time_step(scene, r_min)?;
    let mut sim = Simulation::new(&pack, m.density, law, dt, scene.time.skin * r_min);
    sim.options.local_damping = scene.damping.local;
    sim.options.rolling_friction = m.rolling_friction;
    let pack_key = if scene.pack_file().is_some() { "pack.file" } else { "pack.particles" };
    sim.check_cell_width().map_err(|message| SceneError::Key { key: pack_key.into(), message })?;
    let initial_porosity = sim.measures().porosity;
    Ok(RunState {
        sim,
        stage: 0,
        progress: None,
        curve: Vec::new(),
        stage_timers: Vec::new(),
        initial_porosity,
        seed: scene.scene.seed,
        last_checkpoint_step: 0,
        restarted_from_step: None,
        cementation: Vec::new(),
        crush_events: Vec::new(),
        crush_energy: Vec::new(),
        initial_grains: 0,
        crushing_seconds: 0.0,
        pack_cement: None,
        snapshots: Vec::new(),
        moduli: Vec::new(),
        strain_paths: Vec::new(),
    })
    .map(|mut s| {
        s.initial_grains = s.sim.particles.len();
        s
    })
}

/// Run `scene` from its start.
pub fn run(
    scene: &Scene,
    overrides: Overrides,
    options: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<RunSummary, RunError> {
    run_or_stop(scene, overrides, options, observer).map_err(|s| s.error)
}

/// [`run`], keeping on a stop the summary of the stages completed before it.
pub fn run_or_stop(
    scene: &Scene,
    overrides: Overrides,
    options: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<RunSummary, Box<Stopped>> {
    let scene = effective_scene(scene, overrides).map_err(Stopped::before_start)?;
    let mut state = initial_state(&scene).map_err(Stopped::before_start)?;
    let factor = engine::contact::damping::time_step_factor(scene.material.restitution);
    if factor < 1.0 {
        observer.note(&format!(
            "time step {:.3e} s: time.safety × the Rayleigh time × {factor:.3}, the stable-step factor of the strong viscous damping at material.restitution = {} (1 from 0.5 up; README \"Engine\")",
            state.sim.dt, scene.material.restitution
        ));
    }
    drive(&scene, overrides, &mut state, options, observer)
}

/// Continue a run from a checkpoint made by the same scene and overrides (checked by the
/// caller: [`checkpoint_matches`]).
pub fn resume(
    scene: &Scene,
    checkpoint: Checkpoint,
    options: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<RunSummary, RunError> {
    resume_or_stop(scene, checkpoint, options, observer).map_err(|s| s.error)
}

/// [`resume`], keeping on a stop the summary of the stages completed before it.
pub fn resume_or_stop(
    scene: &Scene,
    checkpoint: Checkpoint,
    options: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<RunSummary, Box<Stopped>> {
    let overrides = checkpoint.overrides;
    let scene = effective_scene(scene, overrides).map_err(Stopped::before_start)?;
    let mut state = checkpoint.state;
    state.restarted_from_step = Some(state.sim.step_count);
    // the run's own directory holds a checkpoint from its start on (a restart that stops
    // before its first stage end can be restarted from there), made by this run's scene
    let at_start = state.last_checkpoint_step;
    save_checkpoint(&scene, overrides, options, &mut state, CHECKPOINT_FILE).map_err(Stopped::before_start)?;
    state.last_checkpoint_step = at_start;
    drive(&scene, overrides, &mut state, options, observer)
}

struct Context<'a> {
    scene: &'a Scene,
    overrides: Overrides,
    options: &'a RunOptions,
    crushing: Option<engine::crushing::CrushingModel>,
}

impl Context<'_> {
    /// The stop of an interrupted run, naming its checkpoint (saved by the caller).
    fn interruption(&self, state: &RunState) -> RunError {
        RunError::Interrupted {
            stage: state.stage + 1,
            step: state.sim.step_count,
            checkpoint: self.options.checkpoint_dir.as_ref().map(|d| d.join(CHECKPOINT_FILE).display().to_string()),
        }
    }

    fn save(&self, state: &mut RunState, name: &str) -> Result<(), RunError> {
        save_checkpoint(self.scene, self.overrides, self.options, state, name)
    }
}

/// The stages from `state.stage` on; on a stop, the summary as it stood when the failing
/// stage began (nothing of that stage's last, possibly non-finite, state).
fn drive(
    scene: &Scene,
    overrides: Overrides,
    state: &mut RunState,
    options: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<RunSummary, Box<Stopped>> {
    let mut completed = summary_of(scene, state);
    let mut begun = state.stage;
    let result = drive_stages(scene, overrides, state, options, observer, &mut |s| {
        if s.stage != begun {
            begun = s.stage;
            completed = summary_of(scene, s);
        }
    });
    if let Err(error) = result {
        let stage = state.stage.min(scene.stages.len().saturating_sub(1));
        // an unstable state is not worth measuring
        let measurable = !matches!(error, RunError::Unstable(_));
        let at_stop = scene.stages.get(stage).filter(|_| measurable).and_then(|s| {
            let m = state.sim.measures();
            let finite = [m.pressure, m.porosity, m.coordination, m.kinetic_energy, m.elastic_energy]
                .iter()
                .all(|x| x.is_finite());
            finite.then(|| measured_point(state, stage + 1, s, &m, false, false))
        });
        return Err(Box::new(Stopped {
            error,
            completed: Some(Box::new(completed)),
            stage: stage + 1,
            stage_kind: scene.stages.get(stage).map_or("", Stage::kind),
            step: state.sim.step_count,
            state: at_stop,
        }));
    }
    Ok(summary_of(scene, state))
}

fn drive_stages(
    scene: &Scene,
    overrides: Overrides,
    state: &mut RunState,
    options: &RunOptions,
    observer: &mut dyn Observer,
    stage_begins: &mut dyn FnMut(&RunState),
) -> Result<(), RunError> {
    let crushing = match &scene.crushing {
        Some(c) => {
            let (_, poisson, _) = scene.elastic()?;
            Some(engine::crushing::CrushingModel {
                weibull_modulus: c.weibull_modulus,
                characteristic_strength: c.characteristic_strength,
                reference_diameter: c.reference_diameter,
                min_radius: c.min_radius,
                seed: c.seed.unwrap_or(scene.scene.seed),
                poisson,
            })
        }
        None => None,
    };
    let ctx = Context { scene, overrides, options, crushing };
    while state.stage < scene.stages.len() {
        stage_begins(state);
        if ctx.options.interrupted() {
            // between stages
            ctx.save(state, CHECKPOINT_FILE)?;
            return Err(ctx.interruption(state));
        }
        if let Stage::Checkpoint(c) = &scene.stages[state.stage] {
            // the checkpoint holds the run as it continues: past this stage
            let name = c.file.clone().unwrap_or_else(|| format!("stage_{}.ckpt", state.stage + 1));
            state.stage += 1;
            ctx.save(state, &name)?;
            continue;
        }
        match &scene.stages[state.stage] {
            Stage::Probe(p) => {
                let started = Instant::now();
                let record = probe_stage(&ctx, state, p, observer)?;
                state.moduli.push(record);
                state.stage_timers.push(StageTimer {
                    stage: state.stage + 1,
                    wall_seconds: started.elapsed().as_secs_f64(),
                    ..Default::default()
                });
                state.stage += 1;
                ctx.save(state, CHECKPOINT_FILE)?;
                continue;
            }
            Stage::Snapshot(n) => {
                state.snapshots.retain(|s| s.name != n.name);
                state.snapshots.push(Snapshot {
                    name: n.name.clone(),
                    sim: state.sim.clone(),
                    pack_cement: state.pack_cement,
                });
                state.stage += 1;
                continue;
            }
            Stage::Restore(n) => {
                let snap = state.snapshots.iter().find(|s| s.name == n.name).ok_or_else(|| {
                    RunError::Scene(SceneError::Key {
                        key: format!("stage[{}].name", state.stage + 1),
                        message: format!("no snapshot named \"{}\"", n.name),
                    })
                })?;
                state.sim = snap.sim.clone();
                state.pack_cement = snap.pack_cement;
                observer.note(&format!(
                    "stage {} (restore): back to the state of snapshot \"{}\" (step {})",
                    state.stage + 1,
                    n.name,
                    state.sim.step_count
                ));
                state.stage += 1;
                ctx.save(state, CHECKPOINT_FILE)?;
                continue;
            }
            _ => {}
        }
        if let Stage::Cement(c) = &scene.stages[state.stage] {
            let record = cement_stage(&ctx, state, c, observer)?;
            let previous = state.pack_cement.map_or(0.0, |p| p.volume_fraction);
            state.pack_cement = Some(PackCement {
                volume_fraction: previous + c.volume_fraction,
                shear_modulus: c.shear_modulus,
                poisson: c.poisson,
            });
            state.cementation.push(record);
            state.stage += 1;
            ctx.save(state, CHECKPOINT_FILE)?;
            continue;
        }
        let started = Instant::now();
        let timers_before = state.sim.timers;
        let stage = &scene.stages[state.stage];
        let point = run_stage(&ctx, state, stage, observer)?;
        let t = state.sim.timers;
        state.stage_timers.push(StageTimer {
            stage: state.stage + 1,
            wall_seconds: started.elapsed().as_secs_f64(),
            steps: t.steps - timers_before.steps,
            neighbor_seconds: t.neighbor_seconds - timers_before.neighbor_seconds,
            force_seconds: t.force_seconds - timers_before.force_seconds,
            integration_seconds: t.integration_seconds - timers_before.integration_seconds,
        });
        state.curve.push(point);
        state.stage += 1;
        state.progress = None;
        ctx.save(state, CHECKPOINT_FILE)?;
    }
    Ok(())
}

/// The summary of `state` as it stands.
fn summary_of(scene: &Scene, state: &RunState) -> RunSummary {
    let sim = &state.sim;
    RunSummary {
        scene: scene.scene.name.clone(),
        seed: state.seed,
        particles: sim.particles.len(),
        time_step: sim.dt,
        initial_porosity: state.initial_porosity,
        curve: state.curve.clone(),
        stage_timers: state.stage_timers.clone(),
        timers: sim.timers,
        total_steps: sim.step_count,
        schedule_blocks: sim.schedule.blocks(),
        restarted_from_step: state.restarted_from_step,
        cementation: state.cementation.clone(),
        bond_events: sim.bonds.broken.clone(),
        bonds: sim.bonds.intact(),
        crush_events: state.crush_events.clone(),
        crush_energy: state.crush_energy.clone(),
        fines_volume: sim.fines_volume,
        crushing_seconds: state.crushing_seconds,
        moduli: state.moduli.clone(),
        strain_paths: state.strain_paths.clone(),
    }
}
