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

use crate::checkpoint::{self, Checkpoint};
use crate::scene::{Loading, RandomPack, Scene, SceneError, TimeSpec};
use crate::stage::{Compact, Hold, Lateral, Stage};
use engine::contact::HertzMindlin;
use engine::measures::StateMeasures;
use engine::observer::{Observer, StageReport};
use engine::probe::ProbeError;
use engine::servo::{rows, Control, StressServo};
use engine::simulation::StepTimers;
use engine::{Pack, Simulation, VelocityGradient};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// One point of the loading curve: the state at the end of a stage.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    /// stage number, counted from 1 as in the scene file
    pub stage: usize,
    pub kind: String,
    /// mean target stress of a stress-controlled stage, Pa
    pub target_pressure: Option<f64>,
    /// measured contact pressure, Pa (compression positive)
    pub pressure: f64,
    pub porosity: f64,
    pub coordination: f64,
    pub mechanical_coordination: f64,
    /// Love–Weber contact stress, Pa, compression positive (rows)
    pub stress: [[f64; 3]; 3],
    /// von Mises deviatoric stress over the pressure, q/p
    pub deviatoric_ratio: f64,
    /// undefined (null) when the pack has no contact
    pub unbalanced_force_ratio: Option<f64>,
    pub kinetic_energy: f64,
    pub elastic_energy: f64,
    pub contacts: usize,
    /// intact cemented bonds (0 in an uncemented scene)
    pub bonds: usize,
    /// bonds broken so far
    pub broken_bonds: usize,
    /// of those, bonds whose cracked cement stays and carries compression
    /// (`after_failure = "confined"`)
    #[serde(default)]
    pub cracked_bonds: usize,
    /// original grains crushed so far
    #[serde(default)]
    pub crushed_grains: usize,
    /// that over the original grain count
    #[serde(default)]
    pub crushed_fraction: f64,
    /// fragments in the pack (grains of generation ≥ 1)
    #[serde(default)]
    pub fragments: usize,
    pub particles: usize,
    /// the step count at the end of the stage (the trajectory's stage-end frame)
    pub steps: u64,
    /// simulated time at the end of the stage, s
    pub time: f64,
    /// the stage met its equilibrium criterion (strain stages: the ratio at its end)
    pub equilibrated: bool,
    /// the stress reached a tenth of the tolerance band (false: accepted inside the band
    /// when max_steps ran out)
    pub converged: bool,
    /// the lowest gain the pack's stiffness held the stage's servo to, 1/s (null: the servo ran
    /// at the stage's `servo_gain` throughout, or the stage has none)
    #[serde(default)]
    pub servo_gain_held: Option<f64>,
}

/// Samples of a strain stage's path (see [`StrainPath`]): one every `1/STRAIN_PATH_POINTS` of
/// its strain, at the first servo check past it, and its end.
pub const STRAIN_PATH_POINTS: usize = 100;

/// A strain stage's stress–strain path: what a triaxial or oedometric test is read by
/// (deviatoric stress and volumetric strain against axial strain).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StrainPath {
    /// stage number, counted from 1
    pub stage: usize,
    /// the strained axis: "x", "y" or "z"
    pub axis: String,
    /// "oedometric" (lateral strain held at zero) or "triaxial" (lateral stress held)
    pub lateral: String,
    /// `I = ε̇ d √(ρ/p)` at the stage's start (mean grain diameter d, mean stress p; null for a
    /// pack that carried none): below ≈ 1e-3 the test is quasi-static (GDR MiDi 2004)
    #[serde(default)]
    pub inertial_number: Option<f64>,
    /// in order of strain; the last is the stage's end (its curve point)
    pub points: Vec<StrainPathPoint>,
}

/// One state on a strain stage's path. Strains are the cell's, from the stage's start,
/// extension positive (as the scene's `strain`); stresses compression positive, as the curve's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StrainPathPoint {
    pub step: u64,
    /// engineering strain of the strained axis: `(L − L0)/L0`
    pub axial_strain: f64,
    /// `(V − V0)/V0` of the cell (null: the stage resumed from a checkpoint that did not
    /// record `V0`)
    pub volumetric_strain: Option<f64>,
    /// σxx, σyy, σzz, Pa
    pub stress: [f64; 3],
    /// mean stress p, Pa
    pub pressure: f64,
    /// the triaxial test's q = σa − σr, Pa: the axial stress less the mean of the two lateral
    /// ones (signed: negative while the axis carries less than its sides)
    pub deviatoric_stress: f64,
    pub porosity: f64,
    pub coordination: f64,
    /// intact bonds, and bonds broken so far
    pub bonds: usize,
    pub broken_bonds: usize,
}

/// Wall time and step timers of one stage (not part of the curve: they differ run to run).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StageTimer {
    pub stage: usize,
    pub wall_seconds: f64,
    pub steps: u64,
    pub neighbor_seconds: f64,
    pub force_seconds: f64,
    pub integration_seconds: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct RunSummary {
    pub scene: String,
    pub seed: u64,
    pub particles: usize,
    /// s
    pub time_step: f64,
    pub initial_porosity: f64,
    pub curve: Vec<CurvePoint>,
    pub stage_timers: Vec<StageTimer>,
    pub timers: StepTimers,
    pub total_steps: u64,
    /// blocks of the pair loop's schedule at the end (1: the pack is too small to split)
    pub schedule_blocks: usize,
    /// the run continued from a checkpoint written at this step
    pub restarted_from_step: Option<u64>,
    pub cementation: Vec<CementRecord>,
    /// every bond that broke, in order
    pub bond_events: Vec<engine::bonds::BondEvent>,
    /// intact bonds at the end
    pub bonds: usize,
    pub crush_events: Vec<engine::crushing::CrushEvent>,
    pub crush_energy: Vec<CrushEnergy>,
    pub fines_volume: f64,
    /// wall time of the crushing checks, s
    pub crushing_seconds: f64,
    pub moduli: Vec<ModuliRecord>,
    /// the strain stages' stress–strain paths
    pub strain_paths: Vec<StrainPath>,
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error("pack: {0}")]
    Pack(#[from] engine::pack::PackError),
    #[error("unstable run: {0}")]
    Unstable(String),
    /// the fines of crushed grains no longer fit in the pore space
    /// ([`engine::simulation::Simulation::check_fines`])
    #[error("crushing beyond the model: {0}")]
    Crushing(String),
    /// compaction narrowed the periodic cell below twice the pair cutoff
    #[error("pack too small for its periodic cell: {0}")]
    PackTooSmall(String),
    #[error("stage {stage} ({kind}, target {target}) did not reach equilibrium within {steps} steps: pressure {pressure:.4e} Pa, unbalanced-force ratio {}, coordination {coordination:.2}; {advice}", ratio_text(*.ufr))]
    NotEquilibrated {
        stage: usize,
        kind: String,
        target: String,
        steps: u64,
        pressure: f64,
        ufr: f64,
        coordination: f64,
        advice: String,
    },
    /// a stage that cannot finish, seen at its start: a strain beyond its step budget, a relax
    /// stage with no stress to hold
    #[error("stage {stage} ({kind}): {message}")]
    StageCannotFinish { stage: usize, kind: &'static str, message: String },
    #[error("cannot write checkpoint {path}: {source}")]
    Checkpoint { path: String, source: std::io::Error },
    #[error("contact-law table: {0}")]
    Table(String),
    #[error("stage {stage} (cement): {message}")]
    Cement { stage: usize, message: String },
    #[error("stage {stage} (probe): {message}")]
    Probe { stage: usize, message: String },
    /// asked to stop from outside ([`RunOptions::interrupt`])
    #[error("interrupted at step {step} (stage {stage}){}", match checkpoint { Some(c) => format!(": the state is in {c}; continue with --restart {c}"), None => String::new() })]
    Interrupted { stage: usize, step: u64, checkpoint: Option<String> },
}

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

/// Where a stage in progress is.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StageProgress {
    /// the step count when the stage started
    pub start_step: u64,
    /// the stage's servo, its targets fixed at its start (a relax stage holds the stress it
    /// started at), its gain the stage's or lower where the pack's stiffness holds it
    pub servo: Option<StressServo>,
    /// strain stages: the strained axis' length at the start, m
    pub axis_length: Option<f64>,
    /// the step of the last crushing event in this stage: the stage's step budget for
    /// re-equilibrating counts from it
    #[serde(default)]
    pub last_crush_step: Option<u64>,
    /// how the stress has swung across its target in this stage (for the diagnosis of a
    /// stage that never settles; a crossing also has the servo's gain judged again)
    #[serde(default)]
    pub swings: TargetSwings,
    /// the lowest gain the pack's stiffness held the servo to in this stage, 1/s (None: it ran
    /// at the stage's gain throughout)
    #[serde(default)]
    pub lowest_held_gain: Option<f64>,
    /// strain stages: the cell's volume at the start, m³
    #[serde(default)]
    pub cell_volume: Option<f64>,
    /// strain stages: the path sampled so far
    #[serde(default)]
    pub path: Vec<StrainPathPoint>,
    /// strain stages: the inertial number at the start
    #[serde(default)]
    pub inertial_number: Option<f64>,
}

impl StageProgress {
    /// A strain stage's engineering strain of its axis so far: `(L − L0)/L0`.
    fn axial_strain(&self, sim: &Simulation, axis: usize) -> f64 {
        let l0 = self.axis_length.expect("strain stages record their axis");
        (sim.cell.lengths()[axis] - l0) / l0
    }
}

/// Above this inertial number a strain stage is not quasi-static: the dense-flow regime of
/// GDR MiDi (2004), "On dense granular flows", Eur. Phys. J. E 14, 341.
const QUASI_STATIC_INERTIAL_NUMBER: f64 = 1e-3;

/// `I = ε̇ d √(ρ/p)` of straining the pack at `rate` (mean grain diameter d, grain density ρ,
/// mean stress p; None when the pack carries no compressive stress).
fn inertial_number(sim: &Simulation, density: f64, rate: f64) -> Option<f64> {
    let p = sim.pressure();
    let radii = &sim.particles.radius;
    let d = 2.0 * radii.iter().sum::<f64>() / radii.len() as f64;
    (p > 0.0).then(|| rate * d * (density / p).sqrt())
}

/// The servo's overshoots in a stage: each time the mean stress goes from more than the
/// tolerance band below its target to more than the band above it, or back, is a crossing.
/// A servo that keeps crossing is overshooting (its gain is too high for how stiff the pack is
/// relative to the target), not settling slowly: the two want opposite advice.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TargetSwings {
    /// the side of the band the stress was last seen outside of: −1 below, +1 above, 0 not yet
    pub side: i8,
    /// servo checks recorded
    pub checks: u64,
    /// crossings from one side of the band to the other
    pub crossings: u64,
    /// the lowest and the highest relative error `(p − p*)/|p*|` seen
    pub lowest: f64,
    pub highest: f64,
}

/// A stage that never settles is diagnosed as an overshooting servo when its stress crossed
/// its target at least this many times, and at one servo check in a hundred or more (an
/// overshooting servo crosses at nearly every check; a stage that overshot a few times on its
/// way and then settled too slowly did not overshoot for want of a lower gain).
const OVERSHOOTING: u64 = 4;

impl TargetSwings {
    /// Whether the servo kept overshooting its target (see [`OVERSHOOTING`]).
    fn overshooting(&self) -> bool {
        self.crossings >= OVERSHOOTING && 100 * self.crossings >= self.checks
    }

    /// Record one servo check's relative error of the mean stress; true where the stress
    /// crossed from one side of the band to the other since the last check outside it.
    fn record(&mut self, relative_error: f64, band: f64) -> bool {
        if !relative_error.is_finite() {
            return false;
        }
        self.checks += 1;
        // the swing is measured from the first crossing on: the stage's approach to its target
        // (from a loose pack, or from a much higher pressure) is no overshoot
        if self.crossings > 0 {
            self.lowest = self.lowest.min(relative_error);
            self.highest = self.highest.max(relative_error);
        }
        let side = if relative_error > band {
            1
        } else if relative_error < -band {
            -1
        } else {
            return false;
        };
        let crossed = self.side != 0 && side != self.side;
        if crossed {
            if self.crossings == 0 {
                (self.lowest, self.highest) = (relative_error, relative_error);
            }
            self.crossings += 1;
        }
        self.side = side;
        crossed
    }
}

/// A run in progress: what a checkpoint stores.
#[derive(Clone, Serialize, Deserialize)]
pub struct RunState {
    pub sim: Simulation,
    /// index (from 0) of the stage in progress, or of the next one
    pub stage: usize,
    /// the stage in progress (None: the stage at `stage` has not started)
    pub progress: Option<StageProgress>,
    pub curve: Vec<CurvePoint>,
    pub stage_timers: Vec<StageTimer>,
    pub initial_porosity: f64,
    pub seed: u64,
    /// the step of the last checkpoint written
    pub last_checkpoint_step: u64,
    /// the run was restarted from a checkpoint written at this step
    pub restarted_from_step: Option<u64>,
    /// what each cement stage did
    pub cementation: Vec<CementRecord>,
    /// every grain that broke, in order
    #[serde(default)]
    pub crush_events: Vec<engine::crushing::CrushEvent>,
    /// the pack's elastic energy before and after each crushing check that broke grains (J)
    #[serde(default)]
    pub crush_energy: Vec<CrushEnergy>,
    /// grains at the start of the run
    #[serde(default)]
    pub initial_grains: usize,
    /// wall time spent in crushing checks, s
    #[serde(default)]
    pub crushing_seconds: f64,
    /// the cement in the pack as it is now (None: uncemented), for the probes' theory
    #[serde(default)]
    pub pack_cement: Option<PackCement>,
    /// states remembered by `snapshot` stages
    #[serde(default)]
    pub snapshots: Vec<Snapshot>,
    /// what each probe stage measured
    #[serde(default)]
    pub moduli: Vec<ModuliRecord>,
    /// the finished strain stages' paths
    #[serde(default)]
    pub strain_paths: Vec<StrainPath>,
}

/// The cement a pack carries: the fraction of the pore volume it was given (summed over the
/// cement stages since the pack was uncemented) and the last cement's moduli.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PackCement {
    pub volume_fraction: f64,
    /// Pa
    pub shear_modulus: f64,
    pub poisson: f64,
}

/// A state remembered by a `snapshot` stage.
#[derive(Clone, Serialize, Deserialize)]
pub struct Snapshot {
    pub name: String,
    pub sim: Simulation,
    pub pack_cement: Option<PackCement>,
}

/// Gassmann's fluid-saturated moduli of a probed state.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Saturated {
    /// Pa
    pub fluid_modulus: f64,
    /// kg/m³
    pub fluid_density: f64,
    /// `K_sat = K + (1 − K/K_s)² / (φ/K_f + (1−φ)/K_s − K/K_s²)`, Pa
    pub bulk_modulus: f64,
    /// `G_sat = G`, Pa
    pub shear_modulus: f64,
    /// `ρ + φ ρ_f`, kg/m³
    pub density: f64,
    pub vp: f64,
    pub vs: f64,
}

/// What a probe stage measured (`summary.json`'s `"moduli"`): relaxed DEM, affine DEM, the
/// uniform-strain sum on the pack's own network, and the closed-form theory (contact-cement
/// for a cemented state, Digby/Walton Hertz–Mindlin for an uncemented one). Pa, m/s, kg/m³.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModuliRecord {
    pub stage: usize,
    pub label: String,
    /// cement volume over the pore volume it was deposited in (0: uncemented)
    pub cement_fraction: f64,
    /// measured pressure of the probed state, Pa
    pub pressure: f64,
    pub porosity: f64,
    pub coordination: f64,
    pub bonds: usize,
    /// dry bulk density Σm/V (grains; the cement's mass is not counted), kg/m³
    pub density: f64,
    /// relaxed DEM (null when the probe does not relax)
    pub bulk_modulus: Option<f64>,
    pub shear_modulus: Option<f64>,
    pub vp: Option<f64>,
    pub vs: Option<f64>,
    pub bulk_modulus_affine: f64,
    pub shear_modulus_affine: f64,
    pub vp_affine: f64,
    pub vs_affine: f64,
    pub bulk_modulus_uniform_strain: f64,
    pub shear_modulus_uniform_strain: f64,
    pub bulk_modulus_theory: f64,
    pub shear_modulus_theory: f64,
    /// the contact-cement closed form with each bond's `S_n`, `S_t` solved from the contact
    /// laws instead of fitted (`contact_laws::effective_medium::contact_cement_network_solved`):
    /// the theory without its fitting error, Pa; absent for an uncemented state
    #[serde(default)]
    pub bulk_modulus_theory_solved: Option<f64>,
    #[serde(default)]
    pub shear_modulus_theory_solved: Option<f64>,
    /// "contact_cement" or "digby_walton"
    pub theory: String,
    /// the theory's inputs: coordination, porosity, pressure or α = b/R, Λn, Λt
    pub theory_inputs: serde_json::Value,
    /// largest |affine/uniform-strain − 1| of K and G: the consistency check
    pub affine_vs_uniform_strain: f64,
    /// the increment's nonlinearity (affine K at ε/4 over K at ε, minus 1)
    pub linearity: f64,
    pub strain: f64,
    /// every relaxation reached its unbalanced-force limit
    pub relaxed_converged: bool,
    /// steps of the longest relaxation
    pub relax_steps_max: u64,
    /// largest asymmetry of the +ε and −ε relaxed responses (sliding, nonlinearity)
    pub sign_asymmetry: f64,
    /// bonds that broke in the probes, the base's coming to rest included (the state is
    /// restored after them)
    pub bonds_broken_in_probes: usize,
    pub saturated: Option<Saturated>,
    /// every mode's stress response per unit strain (Voigt columns of the stiffness)
    pub modes: Vec<engine::probe::ModeResponse>,
}

/// The elastic-energy jump of one crushing check.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CrushEnergy {
    pub step: u64,
    pub grains: usize,
    pub before: f64,
    pub after: f64,
}

/// A cement stage's report: the cement, its strength and where it comes from, what formed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CementRecord {
    pub stage: usize,
    pub name: String,
    pub shear_modulus: f64,
    pub poisson: f64,
    pub fidelity: String,
    pub distribution: engine::cementation::Distribution,
    /// which near-contacts were bonded
    #[serde(default)]
    pub gaps: engine::cementation::GapBonds,
    pub strength: contact_laws::yield_check::YieldCriterion,
    pub strength_source: String,
    /// the table file used (fidelity "table")
    pub table: Option<String>,
    pub report: engine::cementation::CementReport,
    /// the pack just cemented, measured as a curve point is (kind "cement"): where the curve's
    /// coordination and bond counts jump; not a point of `curve`, which holds the ends of the
    /// loading stages (absent from checkpoints written before it was recorded)
    #[serde(default)]
    pub state: Option<CurvePoint>,
}

/// Where contact-law tables are kept: `CEMDEM_TABLE_DIR`, else `$XDG_CACHE_HOME/cemdem/tables`,
/// else `~/.cache/cemdem/tables`, else `./cemdem-tables`. A table's file name is the hash of
/// everything that made it, and every load checks its key and checksum, so the cache is safe.
pub fn default_table_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("CEMDEM_TABLE_DIR") {
        return PathBuf::from(d);
    }
    if let Some(d) = std::env::var_os("XDG_CACHE_HOME") {
        return PathBuf::from(d).join("cemdem/tables");
    }
    if let Some(h) = std::env::var_os("HOME") {
        return PathBuf::from(h).join(".cache/cemdem/tables");
    }
    PathBuf::from("cemdem-tables")
}

/// Load (or build and save) the table of a grain/cement pair in `dir`.
pub fn table_for(
    dir: &Path,
    grain: contact_laws::Elastic,
    cement: contact_laws::Elastic,
    resolution: usize,
    note: &mut dyn FnMut(&str),
) -> Result<(contact_laws::table::ContactTable, PathBuf), RunError> {
    use contact_laws::table::{ContactTable, TableKey};
    use sha2::Digest;
    let key = TableKey::new(grain, cement, resolution).map_err(|e| RunError::Table(e.to_string()))?;
    let hash = sha2::Sha256::digest(serde_json::to_vec(&key).expect("keys serialise"));
    let name: String = hash.iter().take(8).map(|b| format!("{b:02x}")).collect();
    std::fs::create_dir_all(dir)
        .map_err(|e| RunError::Table(format!("cannot create the table directory {}: {e}", dir.display())))?;
    let path = dir.join(format!("table-{name}.json"));
    if !path.exists() {
        note(&format!(
            "building the contact-law table for this grain/cement pair (resolution {resolution}, ≈ {} s on 2 cores) into {}",
            8 * resolution * resolution,
            path.display()
        ));
    }
    let warnings = std::sync::Mutex::new(Vec::<String>::new());
    let table = ContactTable::load_or_build(&path, key, &|w| warnings.lock().unwrap().push(w.to_string()), &|_, _| {})
        .map_err(|e| RunError::Table(e.to_string()))?;
    for w in warnings.into_inner().unwrap() {
        note(&w);
    }
    Ok((table, path))
}

fn cement_stage(
    ctx: &Context,
    state: &mut RunState,
    c: &crate::stage::CementStage,
    observer: &mut dyn Observer,
) -> Result<CementRecord, RunError> {
    use contact_laws::fidelity::{BondModel, Fidelity};
    let scene = ctx.scene;
    let number = state.stage + 1;
    let (_, grain_poisson, grain_shear) = scene.elastic()?;
    let grain = contact_laws::Elastic::new(grain_shear, grain_poisson);
    let cement = contact_laws::Elastic::new(c.shear_modulus, c.poisson);
    let mut note = |m: &str| observer.note(m);
    let table = match c.fidelity {
        Fidelity::Table => {
            let dir = ctx.options.table_dir.clone().unwrap_or_else(default_table_dir);
            Some(table_for(&dir, grain, cement, c.table_resolution, &mut note)?)
        }
        _ => None,
    };
    let model = BondModel {
        fidelity: c.fidelity,
        grain,
        cement,
        solver: contact_laws::SolverOptions::default(),
        table: table.as_ref().map(|t| &t.0),
    };
    let spec = engine::cementation::CementSpec {
        name: c.name.clone(),
        criterion: c.strength,
        volume_fraction: c.volume_fraction,
        distribution: c.distribution,
        gaps: c.gaps,
        model: &model,
        restitution: scene.material.restitution,
        time_step_safety: scene.time.safety,
        after_failure: match c.after_failure {
            crate::stage::AfterFailureChoice::Contact => engine::bonds::AfterFailure::Contact,
            crate::stage::AfterFailureChoice::Confined => {
                engine::bonds::AfterFailure::Confined { friction: c.crack_friction.unwrap_or(scene.material.friction) }
            }
        },
    };
    let report = engine::cementation::cement(&mut state.sim, &spec)
        .map_err(|e| RunError::Cement { stage: number, message: e.to_string() })?;
    for w in &report.warnings {
        observer.note(&format!("stage {number} (cement): {w}"));
    }
    if report.time_step_after < report.time_step_before {
        observer.note(&format!(
            "stage {number} (cement): time step lowered from {:.3e} s to {:.3e} s for the stiffest bond",
            report.time_step_before, report.time_step_after
        ));
    }
    let sim = &state.sim;
    let m = sim.measures();
    let point = measured_point(state, number, &scene.stages[state.stage], &m, true, true);
    observer.stage_end_frame(sim, &m);
    observer.stage(
        sim,
        &StageReport {
            stage: number,
            kind: "cement".into(),
            target_pressure: None,
            steps: sim.step_count,
            time: sim.time,
            measures: m,
            equilibrated: true,
        },
    );
    Ok(CementRecord {
        stage: number,
        name: c.name.clone(),
        shear_modulus: c.shear_modulus,
        poisson: c.poisson,
        fidelity: c.fidelity.name().into(),
        distribution: c.distribution,
        gaps: c.gaps,
        strength: c.strength,
        strength_source: c.strength_source.clone(),
        table: table.map(|t| t.1.display().to_string()),
        report,
        state: Some(point),
    })
}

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

/// A run that stopped before its last stage: why, where, and the summary of what it had
/// finished (the stages completed before the one that failed; `None` when it stopped before
/// its first stage, e.g. on a scene error).
#[derive(Debug)]
pub struct Stopped {
    pub error: RunError,
    pub completed: Option<Box<RunSummary>>,
    /// the stage it stopped in (1-based) and its kind
    pub stage: usize,
    pub stage_kind: &'static str,
    /// the step it stopped at
    pub step: u64,
    /// the pack where it stopped, measured as a curve point is (the stopped stage's kind, not
    /// equilibrated); None before the first stage, for an unstable stop, and where a measure
    /// is not finite
    pub state: Option<CurvePoint>,
}

impl Stopped {
    fn before_start(error: RunError) -> Box<Self> {
        Box::new(Stopped { error, completed: None, stage: 0, stage_kind: "", step: 0, state: None })
    }
}

impl RunError {
    /// The kind of stop, one word (`summary.json`'s `"stopped"."cause"`).
    pub fn cause(&self) -> &'static str {
        match self {
            RunError::Scene(_) => "scene",
            RunError::Pack(_) => "pack",
            RunError::Unstable(_) => "unstable",
            RunError::PackTooSmall(_) => "pack_too_small",
            RunError::Crushing(_) => "crushing",
            RunError::NotEquilibrated { .. } | RunError::StageCannotFinish { .. } => "not_equilibrated",
            RunError::Checkpoint { .. } => "checkpoint",
            RunError::Table(_) => "table",
            RunError::Cement { .. } => "cement",
            RunError::Probe { .. } => "probe",
            RunError::Interrupted { .. } => "interrupted",
        }
    }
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

/// Whether the run of `checkpoint` can go on under `scene` with `overrides`. What made the
/// checkpoint's state must be the same: the overrides, the scene outside its stages, and every
/// stage the state has begun (a stage under way at a mid-stage checkpoint included). The
/// stages it has not begun may differ, be added or be removed: a run stopped with a diagnosis
/// restarts from its last stage-end checkpoint with the setting the diagnosis names, and a
/// finished run goes on with more stages — the same state as a fresh run of the new scene
/// reaches there, so the restarted run equals that run bit for bit (the CLI asks for
/// `--allow-changed-stages` to accept it). `Ok(Some(..))`: where the stages first differ from
/// the checkpoint's scene; `Err` says how it differs where it may not.
pub fn checkpoint_matches(
    scene: &Scene,
    overrides: Overrides,
    checkpoint: &Checkpoint,
) -> Result<Option<ChangedStages>, String> {
    if checkpoint.overrides != overrides {
        return Err(format!(
            "the checkpoint was made with overrides {:?}, this run asks for {:?}",
            checkpoint.overrides, overrides
        ));
    }
    let mine = effective_scene(scene, overrides).map_err(|e| e.to_string())?.canonical_json();
    let text = mine.to_string();
    if text == checkpoint.scene {
        return Ok(None);
    }
    let theirs: serde_json::Value = serde_json::from_str(&checkpoint.scene).unwrap_or_default();
    let without_stages = |v: &serde_json::Value| {
        let mut v = v.clone();
        if let Some(o) = v.as_object_mut() {
            o.remove("stages");
        }
        v
    };
    if let Some(differs) = first_difference(&without_stages(&theirs), &without_stages(&mine), "") {
        return Err(format!("the checkpoint was made by another scene (first difference at {differs})"));
    }
    let stages = |v: &serde_json::Value| v["stages"].as_array().cloned().unwrap_or_default();
    let (theirs, mine) = (stages(&theirs), stages(&mine));
    let begun = checkpoint.state.stage + usize::from(checkpoint.state.progress.is_some());
    if mine.len() < begun {
        return Err(format!("the checkpoint's run had begun {begun} stages, this scene has {}", mine.len()));
    }
    for (i, (t, m)) in theirs.iter().zip(&mine).enumerate().take(begun) {
        if let Some(differs) = first_difference(t, m, &format!("stages[{i}]")) {
            return Err(format!(
                "the checkpoint was made by another scene (first difference at {differs}, in a stage its run had begun; only the stages from {} on may change)",
                begun + 1
            ));
        }
    }
    let first = (begun..theirs.len().max(mine.len())).find(|&i| theirs.get(i) != mine.get(i));
    Ok(first.map(|i| {
        let at = match (theirs.get(i), mine.get(i)) {
            (Some(t), Some(m)) => first_difference(t, m, &format!("stages[{i}]")),
            _ => None,
        };
        let at = at.unwrap_or_else(|| format!("stages (length {} vs {})", theirs.len(), mine.len()));
        ChangedStages { first: i + 1, at }
    }))
}

/// Where a scene's stages first differ from a checkpoint's, past the stages its run had begun.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ChangedStages {
    /// the first differing stage, counted from 1
    pub first: usize,
    /// the first differing key (`stages[i].…`, counted from 0 as in the canonical scene)
    pub at: String,
}

fn first_difference(a: &serde_json::Value, b: &serde_json::Value, path: &str) -> Option<String> {
    use serde_json::Value::*;
    match (a, b) {
        (Object(x), Object(y)) => {
            for (k, v) in x {
                let p = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                match y.get(k) {
                    Some(w) => {
                        if let Some(d) = first_difference(v, w, &p) {
                            return Some(d);
                        }
                    }
                    None => return Some(p),
                }
            }
            y.keys().find(|k| !x.contains_key(*k)).map(|k| format!("{path}.{k}"))
        }
        (Array(x), Array(y)) => {
            if x.len() != y.len() {
                return Some(format!("{path} (length {} vs {})", x.len(), y.len()));
            }
            x.iter().zip(y).enumerate().find_map(|(i, (v, w))| first_difference(v, w, &format!("{path}[{i}]")))
        }
        _ => (a != b).then(|| path.to_string()),
    }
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

/// Write `state` as the checkpoint `name` in the run's checkpoint directory (none: nothing).
fn save_checkpoint(
    scene: &Scene,
    overrides: Overrides,
    options: &RunOptions,
    state: &mut RunState,
    name: &str,
) -> Result<(), RunError> {
    let Some(dir) = &options.checkpoint_dir else { return Ok(()) };
    let path = dir.join(name);
    state.last_checkpoint_step = state.sim.step_count;
    let c = Checkpoint {
        cemdem_version: env!("CARGO_PKG_VERSION").into(),
        scene: scene.canonical_json().to_string(),
        overrides,
        state: state.clone(),
    };
    checkpoint::write(&path, &c).map_err(|e| RunError::Checkpoint { path: path.display().to_string(), source: e })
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

/// A probe stage: the moduli of the current state (left as it was), with the theory.
fn probe_stage(
    ctx: &Context,
    state: &mut RunState,
    p: &crate::stage::ProbeStage,
    observer: &mut dyn Observer,
) -> Result<ModuliRecord, RunError> {
    use engine::probe::{velocities, ProbeSettings, RelaxSettings, StrainMode};
    let scene = ctx.scene;
    let number = state.stage + 1;
    let mut modes = Vec::new();
    if p.isotropic {
        modes.push(StrainMode::Isotropic);
    }
    if p.axial {
        modes.extend((0..3).map(StrainMode::Axial));
    }
    if p.shear {
        modes.extend((0..3).map(StrainMode::Shear));
    }
    let settings = ProbeSettings {
        strain: p.strain,
        modes,
        affine_substeps: 10,
        relax: p.relax.then(|| RelaxSettings {
            unbalanced_force: p.unbalanced_force,
            max_steps: p.max_steps.unwrap_or(scene.loading.max_steps_per_stage),
            check_interval: scene.loading.check_interval,
        }),
    };
    let sim = &state.sim;
    let stop = || if ctx.options.interrupted() { ControlFlow::Break(()) } else { ControlFlow::Continue(()) };
    let result = match engine::probe::probe(sim, &settings, &mut |_, _| stop()) {
        Ok(r) => r,
        Err(ProbeError::Failed(e)) => return Err(RunError::Unstable(format!("stage {number} (probe): {e}"))),
        Err(ProbeError::Stopped) => {
            // the probe works on copies: the state is the stage's start, which a restart probes again
            ctx.save(state, CHECKPOINT_FILE)?;
            return Err(ctx.interruption(state));
        }
    };
    let m = sim.measures();
    let (young, nu, g) = scene.elastic()?;
    let grain = contact_laws::Elastic::new(g, nu);
    let n = sim.particles.len().max(1) as f64;
    let intact = sim.bonds.intact();
    let mut solved = None;
    let (theory, (k_theory, g_theory), theory_inputs) = match state.pack_cement {
        Some(c) if intact > 0 => {
            let cement = contact_laws::Elastic::new(c.shear_modulus, c.poisson);
            let cb = 2.0 * intact as f64 / n;
            let alphas: Vec<f64> = (0..sim.bonds.len())
                .filter(|&b| sim.bonds.is_intact(b))
                .map(|b| sim.bonds.geometry[b].cement_radius / sim.bonds.geometry[b].equivalent_radius)
                .collect();
            let alpha = alphas.iter().sum::<f64>() / alphas.len() as f64;
            let (ln, lt) = contact_laws::analytic::dny94_lambdas(&grain, &cement);
            solved = Some(
                contact_laws::effective_medium::contact_cement_network_solved(
                    &grain,
                    &cement,
                    cb,
                    m.porosity,
                    &alphas,
                    &Default::default(),
                )
                .map_err(|e| RunError::Probe {
                    stage: number,
                    message: format!("the contact-cement theory's solved S_n, S_t: {e}"),
                })?,
            );
            (
                "contact_cement",
                contact_laws::effective_medium::contact_cement_network(&grain, &cement, cb, m.porosity, &alphas),
                serde_json::json!({"coordination": cb, "porosity": m.porosity, "mean_alpha": alpha, "lambda_n": ln, "lambda_t": lt, "fit_window": "0.1 <= lambda <= 1 (Dvorkin, Nur & Yin 1994)"}),
            )
        }
        _ => (
            "digby_walton",
            contact_laws::effective_medium::hertz_mindlin_pack(&grain, m.coordination, m.porosity, result.pressure),
            serde_json::json!({"coordination": m.coordination, "porosity": m.porosity, "pressure": result.pressure}),
        ),
    };
    let rho = result.density;
    let relaxed = result.relaxed;
    let (vp, vs) = match relaxed {
        Some(r) => {
            let (a, b) = velocities(r, rho);
            (Some(a), Some(b))
        }
        None => (None, None),
    };
    let (vp_affine, vs_affine) = velocities(result.affine, rho);
    let rel = |a: f64, b: f64| (a / b - 1.0).abs();
    let consistency =
        rel(result.affine.bulk, result.uniform_strain.bulk).max(rel(result.affine.shear, result.uniform_strain.shear));
    let saturated = p.fluid.and_then(|(kf, rho_f)| {
        let dry = relaxed?;
        let ks = young / (3.0 * (1.0 - 2.0 * nu));
        let phi = m.porosity;
        let k_sat = dry.bulk + (1.0 - dry.bulk / ks).powi(2) / (phi / kf + (1.0 - phi) / ks - dry.bulk / (ks * ks));
        let density = rho + phi * rho_f;
        let sat = engine::probe::Moduli { bulk: k_sat, shear: dry.shear };
        let (vp, vs) = velocities(sat, density);
        Some(Saturated {
            fluid_modulus: kf,
            fluid_density: rho_f,
            bulk_modulus: k_sat,
            shear_modulus: dry.shear,
            density,
            vp,
            vs,
        })
    });
    let record = ModuliRecord {
        stage: number,
        label: p.label.clone(),
        cement_fraction: state.pack_cement.map_or(0.0, |c| c.volume_fraction),
        pressure: result.pressure,
        porosity: m.porosity,
        coordination: m.coordination,
        bonds: intact,
        density: rho,
        bulk_modulus: relaxed.map(|r| r.bulk),
        shear_modulus: relaxed.map(|r| r.shear),
        vp,
        vs,
        bulk_modulus_affine: result.affine.bulk,
        shear_modulus_affine: result.affine.shear,
        vp_affine,
        vs_affine,
        bulk_modulus_uniform_strain: result.uniform_strain.bulk,
        shear_modulus_uniform_strain: result.uniform_strain.shear,
        bulk_modulus_theory: k_theory,
        shear_modulus_theory: g_theory,
        bulk_modulus_theory_solved: solved.map(|s| s.0),
        shear_modulus_theory_solved: solved.map(|s| s.1),
        theory: theory.into(),
        theory_inputs,
        affine_vs_uniform_strain: consistency,
        linearity: result.linearity,
        strain: p.strain,
        relaxed_converged: result.base_converged && result.modes.iter().all(|m| m.converged),
        relax_steps_max: result.modes.iter().flat_map(|m| m.relax_steps).max().unwrap_or(0),
        sign_asymmetry: result.modes.iter().map(|m| m.sign_asymmetry).fold(0.0, f64::max),
        bonds_broken_in_probes: result.bonds_broken_at_rest
            + result.modes.iter().map(|m| m.bonds_broken).sum::<usize>(),
        saturated,
        modes: result.modes,
    };
    let gpa = |x: f64| x / 1e9;
    let relaxed_text = match relaxed {
        Some(r) => format!(
            "relaxed K = {:.3} GPa, G = {:.3} GPa, Vp = {:.0} m/s, Vs = {:.0} m/s; ",
            gpa(r.bulk),
            gpa(r.shear),
            vp.unwrap_or(f64::NAN),
            vs.unwrap_or(f64::NAN)
        ),
        None => String::new(),
    };
    observer.note(&format!(
        "stage {number} (probe \"{}\", cement {:.0}% of the pores): {relaxed_text}affine K = {:.3}, G = {:.3} GPa (uniform-strain sum {:.3}, {:.3}; {:.2e} apart); theory ({theory}) K = {:.3}, G = {:.3} GPa",
        p.label,
        100.0 * record.cement_fraction,
        gpa(result.affine.bulk),
        gpa(result.affine.shear),
        gpa(result.uniform_strain.bulk),
        gpa(result.uniform_strain.shear),
        consistency,
        gpa(k_theory),
        gpa(g_theory),
    ));
    if !record.relaxed_converged && p.relax {
        observer.note(&format!(
            "stage {number} (probe): a relaxation stopped at max_steps before the unbalanced-force ratio reached {:e}; the relaxed moduli are approximate (raise stage[{number}].max_steps)",
            p.unbalanced_force
        ));
    }
    if record.bonds_broken_in_probes > 0 {
        observer.note(&format!(
            "stage {number} (probe): {} bond(s) broke under the probe strain {:e} (the state is restored; use a smaller strain)",
            record.bonds_broken_in_probes, p.strain
        ));
    }
    Ok(record)
}

/// The servo gain a stage sets, or `[loading]`'s, 1/s (the servo may run lower where the pack's
/// stiffness holds it: [`StressServo::limited_by_stiffness`]).
fn stage_gain(stage: &Stage, l: &Loading) -> f64 {
    match stage {
        Stage::Compact(c) => c.equilibrium.servo_gain,
        Stage::Relax(r) => r.equilibrium.servo_gain,
        _ => None,
    }
    .unwrap_or(l.servo_gain)
}

/// The stage's servo, from its targets or the state at its start.
fn stage_servo(stage: &Stage, scene: &Scene, sim: &Simulation) -> Option<StressServo> {
    let l = &scene.loading;
    let measured = || rows(&sim.contact_stress());
    match stage {
        Stage::Compact(c) => {
            let mut s = StressServo::stress(DVec3::from_array(c.stress), stage_gain(stage, l), l.max_strain_rate);
            s.shear = c.shear_stress.map(Control::Stress);
            Some(s)
        }
        Stage::Relax(r) if r.hold == Hold::Stress => {
            let m = measured();
            Some(StressServo::stress(DVec3::new(m[0][0], m[1][1], m[2][2]), stage_gain(stage, l), l.max_strain_rate))
        }
        Stage::Relax(_) => None,
        Stage::Checkpoint(_) | Stage::Cement(_) | Stage::Probe(_) | Stage::Snapshot(_) | Stage::Restore(_) => {
            unreachable!("checkpoint, cement, probe, snapshot and restore stages do not step")
        }
        Stage::Strain(s) => {
            let m = measured();
            let lateral_axes: Vec<usize> = (0..3).filter(|k| *k != s.axis).collect();
            let mean_lateral = lateral_axes.iter().map(|&k| m[k][k]).sum::<f64>() / 2.0;
            let lateral = match s.lateral {
                Lateral::Oedometric => Control::Rate(0.0),
                Lateral::Triaxial => Control::Stress(s.lateral_stress.unwrap_or(mean_lateral)),
            };
            let mut diagonal = [lateral; 3];
            diagonal[s.axis] = Control::Rate(s.rate * s.strain.signum());
            let scale = match lateral {
                Control::Stress(t) => t.abs(),
                Control::Rate(_) => (m[0][0] + m[1][1] + m[2][2]).abs() / 3.0,
            };
            let shear = if scale > 0.0 { Control::Stress(0.0) } else { Control::Rate(0.0) };
            Some(StressServo {
                diagonal,
                shear: [shear; 3],
                gain: stage_gain(stage, l),
                max_strain_rate: l.max_strain_rate,
                scale: if scale > 0.0 { scale } else { engine::servo::ZERO_TARGET_SCALE },
            })
        }
    }
}

fn measured_point(
    state: &RunState,
    stage_number: usize,
    stage: &Stage,
    m: &StateMeasures,
    eq: bool,
    conv: bool,
) -> CurvePoint {
    let sim = &state.sim;
    let crushed = state.crush_events.iter().filter(|e| e.generation == 0).count();
    CurvePoint {
        crushed_grains: crushed,
        crushed_fraction: crushed as f64 / state.initial_grains.max(1) as f64,
        fragments: sim.particles.state.iter().filter(|s| s.generation > 0).count(),
        stage: stage_number,
        kind: stage.kind().into(),
        target_pressure: stage.target_pressure(),
        pressure: m.pressure,
        porosity: m.porosity,
        coordination: m.coordination,
        mechanical_coordination: m.mechanical_coordination,
        stress: m.stress,
        deviatoric_ratio: if m.pressure != 0.0 { m.deviatoric_stress / m.pressure } else { 0.0 },
        unbalanced_force_ratio: m.unbalanced_force_ratio.is_finite().then_some(m.unbalanced_force_ratio),
        kinetic_energy: m.kinetic_energy,
        elastic_energy: m.elastic_energy,
        contacts: m.contacts,
        bonds: m.bonds,
        broken_bonds: m.broken_bonds,
        cracked_bonds: m.cracked_bonds,
        particles: sim.particles.len(),
        steps: sim.step_count,
        time: sim.time,
        equilibrated: eq,
        converged: conv,
        servo_gain_held: state.progress.as_ref().and_then(|p| p.lowest_held_gain),
    }
}

/// The servo converges to a tenth of the tolerance band.
const CONVERGENCE_OF_BAND: f64 = 0.1;

/// Run one stage (not a checkpoint stage, which `drive` handles); returns its curve point.
/// A compact stage's own `friction` holds while it runs (also when it resumes from a
/// checkpoint); every other stage, and everything after the stage, has the material's.
fn run_stage(
    ctx: &Context,
    state: &mut RunState,
    stage: &Stage,
    observer: &mut dyn Observer,
) -> Result<CurvePoint, RunError> {
    let material = ctx.scene.material.friction;
    state.sim.law.friction = match stage {
        Stage::Compact(Compact { friction: Some(mu), .. }) => *mu,
        _ => material,
    };
    let point = run_stage_to_equilibrium(ctx, state, stage, observer);
    state.sim.law.friction = material;
    point
}

/// [`run_stage`]'s steps: the stage's loading until its equilibrium (or the diagnosis of a
/// stage that does not get there).
fn run_stage_to_equilibrium(
    ctx: &Context,
    state: &mut RunState,
    stage: &Stage,
    observer: &mut dyn Observer,
) -> Result<CurvePoint, RunError> {
    let scene = ctx.scene;
    let number = state.stage + 1;
    if state.progress.is_none() {
        let sim = &state.sim;
        state.progress = Some(StageProgress {
            start_step: sim.step_count,
            servo: stage_servo(stage, scene, sim),
            axis_length: match stage {
                Stage::Strain(s) => Some(sim.cell.lengths()[s.axis]),
                _ => None,
            },
            last_crush_step: None,
            swings: TargetSwings::default(),
            lowest_held_gain: None,
            cell_volume: matches!(stage, Stage::Strain(_)).then(|| sim.cell.volume()),
            path: Vec::new(),
            inertial_number: match stage {
                Stage::Strain(s) => inertial_number(sim, scene.material.density, s.rate),
                _ => None,
            },
        });
        if let Stage::Strain(s) = stage {
            let inertial = state.progress.as_ref().and_then(|p| p.inertial_number);
            if let Some(i) = inertial.filter(|i| *i > QUASI_STATIC_INERTIAL_NUMBER) {
                observer.note(&format!(
                    "stage {number} (strain): inertial number I = ε̇ d √(ρ/p) = {i:.2e} at its start, above the quasi-static {QUASI_STATIC_INERTIAL_NUMBER:e} (GDR MiDi 2004): the grains' inertia shapes this test; stage[{number}].rate ≤ {:.2e} /s keeps it quasi-static",
                    s.rate * QUASI_STATIC_INERTIAL_NUMBER / i
                ));
            }
        }
    }
    let l = &scene.loading;
    let equilibrium = match stage {
        Stage::Compact(c) => c.equilibrium,
        Stage::Relax(r) => r.equilibrium,
        _ => Default::default(),
    };
    let ufr_limit = equilibrium.unbalanced_force.unwrap_or(l.unbalanced_force);
    let band = equilibrium.pressure_tolerance.unwrap_or(l.pressure_tolerance);
    let max_steps = equilibrium.max_steps.unwrap_or(l.max_steps_per_stage);
    if let Stage::Relax(r) = stage {
        // the same test as the diagnosis of a gas: no load-bearing contact network
        let m = state.sim.measures();
        if m.coordination < 1.0 {
            let held = match r.hold {
                Hold::Stress => "there is no stress to hold, and ",
                Hold::Strain => "",
            };
            return Err(RunError::StageCannotFinish {
                stage: number,
                kind: "relax",
                message: format!(
                    "the pack is a gas at the stage's start (coordination {:.2}, pressure {:.3e} Pa: the stage before left it unloaded), so {held}a pack without a contact network never comes to rest (its grains fly free, the unbalanced-force ratio is undefined): compact it to a target first",
                    m.coordination, m.pressure
                ),
            });
        }
    }
    if let Stage::Strain(s) = stage {
        let progress = state.progress.as_ref().expect("set above");
        let done = state.sim.step_count - progress.start_step;
        // at its start, or resumed: the steps still needed at the current time step
        let strained = progress.axial_strain(&state.sim, s.axis);
        let needed = strain_steps(s, strained, state.sim.dt);
        if done as f64 + needed > max_steps as f64 {
            return Err(strain_not_reached(number, s, strained, done, max_steps, state.sim.dt));
        }
    }
    let frame_interval = scene.output.frame_interval;
    loop {
        let sim = &mut state.sim;
        for k in 0..l.check_interval {
            // the steps that are measured keep their pair forces (frames, and the last step
            // of the interval, which the servo and the equilibrium check read)
            let frame = (sim.step_count + 1) % frame_interval == 0;
            if frame || k + 1 == l.check_interval {
                sim.step_recorded();
            } else {
                sim.step();
            }
            if frame {
                let m = sim.measures();
                observer.frame(sim, &m);
            }
        }
        sim.check_cell_width().map_err(|e| RunError::PackTooSmall(format!("at step {}: {e}", sim.step_count)))?;
        sim.check_dynamics().map_err(RunError::Unstable)?;
        sim.check_fines().map_err(RunError::Crushing)?;
        let sim = &mut state.sim;
        let progress = state.progress.as_mut().expect("set above");
        let stress = rows(&sim.contact_stress());
        let pressure = (stress[0][0] + stress[1][1] + stress[2][2]) / 3.0;
        observer.progress(number, pressure, sim.step_count);
        let crossed = match stage.target_pressure().filter(|t| *t != 0.0) {
            Some(target) => progress.swings.record((pressure - target) / target.abs(), band),
            None => false,
        };
        // the servo's gain held to what the pack's stiffness allows, judged again every
        // STIFFNESS_CHECKS checks and whenever the stress crossed its target (the gain stays in
        // the stage's progress, so a restart goes on with it)
        let check_seconds = l.check_interval as f64 * sim.dt;
        let checks_in_stage = (sim.step_count - progress.start_step) / l.check_interval.max(1);
        if let Some(servo) = progress.servo.as_mut().filter(|s| s.smallest_scale().is_some()) {
            if crossed || checks_in_stage % STIFFNESS_CHECKS == 1 {
                let stiffness = engine::probe::uniform_strain_bulk_modulus(sim);
                let as_set = StressServo { gain: stage_gain(stage, l), ..*servo };
                servo.gain = as_set.limited_by_stiffness(check_seconds, stiffness).gain;
                if servo.gain < as_set.gain {
                    progress.lowest_held_gain =
                        Some(progress.lowest_held_gain.map_or(servo.gain, |g| g.min(servo.gain)));
                }
            }
        }
        let progress = &*progress;
        let mut sample = None;
        let in_stage = sim.step_count - progress.start_step.max(progress.last_crush_step.unwrap_or(0));
        let (done, error) = match (stage, &progress.servo) {
            (Stage::Strain(s), Some(servo)) => {
                sim.strain_rate = servo.velocity_gradient(&stress);
                let strained = progress.axial_strain(sim, s.axis);
                let done = strained.abs() >= s.strain.abs();
                let next_sample = progress.path.len() as f64 * s.strain.abs() / STRAIN_PATH_POINTS as f64;
                sample = (!done && strained.abs() >= next_sample).then(|| path_point(sim, progress, s.axis));
                (done, 0.0)
            }
            (_, servo) => {
                let error = match servo {
                    Some(servo) => {
                        sim.strain_rate = servo.velocity_gradient(&stress);
                        servo.max_relative_error(&stress)
                    }
                    None => 0.0,
                };
                let ok = error <= CONVERGENCE_OF_BAND * band && {
                    let m = sim.measures();
                    m.unbalanced_force_ratio < ufr_limit
                };
                (ok, error)
            }
        };
        // crushing is checked at equilibrium states (a stage's end, and again after every
        // re-equilibration), where the quasi-static forces are meant, not in the transients
        if done {
            if crush_check(state, ctx, observer)? {
                continue;
            }
            if let Stage::Strain(s) = stage {
                let progress = state.progress.as_mut().expect("set above");
                let end = path_point(&state.sim, progress, s.axis);
                let mut points = std::mem::take(&mut progress.path);
                points.push(end);
                state.strain_paths.push(StrainPath {
                    stage: number,
                    axis: ["x", "y", "z"][s.axis].into(),
                    lateral: match s.lateral {
                        Lateral::Oedometric => "oedometric",
                        Lateral::Triaxial => "triaxial",
                    }
                    .into(),
                    inertial_number: progress.inertial_number,
                    points,
                });
            }
            return Ok(finish_stage(state, stage, number, ufr_limit, true, observer));
        }
        if in_stage >= max_steps {
            if let Stage::Strain(s) = stage {
                let strained = progress.axial_strain(sim, s.axis);
                return Err(strain_not_reached(number, s, strained, in_stage, max_steps, sim.dt));
            }
            let m = sim.measures();
            if !matches!(stage, Stage::Strain(_)) && error <= band && m.unbalanced_force_ratio < ufr_limit {
                if crush_check(state, ctx, observer)? {
                    continue;
                }
                return Ok(finish_stage(state, stage, number, ufr_limit, false, observer));
            }
            let limits = EquilibriumLimits {
                band,
                unbalanced_force: ufr_limit,
                safety: scene.time.safety,
                servo_gain: stage_gain(stage, l),
                effective_gain: progress.servo.as_ref().map_or(stage_gain(stage, l), |s| s.gain),
                stage_sets: equilibrium,
            };
            let pack = PackAtStop {
                stress_error: error,
                bulk_stiffness: engine::probe::uniform_strain_bulk_modulus(sim),
                bonds_broken_in_stage: sim.bonds.broken.iter().filter(|e| e.step > progress.start_step).count(),
            };
            return Err(not_equilibrated(number, stage, max_steps, &m, &limits, &pack, &progress.swings));
        }
        if let Some(point) = sample {
            state.progress.as_mut().expect("set above").path.push(point);
        }
        if let Some(every) = ctx.options.checkpoint_every {
            if state.sim.step_count >= state.last_checkpoint_step + every {
                ctx.save(state, CHECKPOINT_FILE)?;
            }
        }
        if ctx.options.interrupted() {
            // mid-stage, at a servo check: the place `checkpoint_every` saves (a restart from
            // it is bit-identical)
            ctx.save(state, CHECKPOINT_FILE)?;
            return Err(ctx.interruption(state));
        }
    }
}

/// Steps a strain stage still needs to go from `strained` to its `strain` at time step `dt`:
/// the servo strains the axis at a constant rate of its current length, `L = L0 e^{±rate t}`.
fn strain_steps(s: &crate::stage::Strain, strained: f64, dt: f64) -> f64 {
    let time = ((1.0 + s.strain) / (1.0 + strained)).ln().abs() / s.rate;
    time / dt
}

/// A strain stage whose strain does not fit its step budget: what it needs, and what to change.
fn strain_not_reached(
    number: usize,
    s: &crate::stage::Strain,
    strained: f64,
    steps: u64,
    max_steps: u64,
    dt: f64,
) -> RunError {
    let total = steps as f64 + strain_steps(s, strained, dt);
    let progress = if steps == 0 {
        "at its start".to_string()
    } else {
        format!("after {steps} steps, its axis strained by {strained:.4e},")
    };
    RunError::StageCannotFinish {
        stage: number,
        kind: "strain",
        message: format!(
            "{progress} the strain {} at rate {} /s needs ≈ {total:.3e} steps of the time step {dt:.3e} s, more than loading.max_steps_per_stage = {max_steps}: raise it to at least {:.0}, or raise stage[{number}].rate (fewer steps, a less quasi-static test) or lower |stage[{number}].strain|",
            s.strain,
            s.rate,
            (1.02 * total / 1000.0).ceil() * 1000.0
        ),
    }
}

/// A strain stage's state now, as a point of its path (the last step must have been
/// recorded: a servo check's).
fn path_point(sim: &Simulation, progress: &StageProgress, axis: usize) -> StrainPathPoint {
    let m = sim.measures();
    let normal = [m.stress[0][0], m.stress[1][1], m.stress[2][2]];
    let lateral = (normal.iter().sum::<f64>() - normal[axis]) / 2.0;
    StrainPathPoint {
        step: sim.step_count,
        axial_strain: progress.axial_strain(sim, axis),
        volumetric_strain: progress.cell_volume.map(|v0| (sim.cell.volume() - v0) / v0),
        stress: normal,
        pressure: m.pressure,
        deviatoric_stress: normal[axis] - lateral,
        porosity: m.porosity,
        coordination: m.coordination,
        bonds: m.bonds,
        broken_bonds: m.broken_bonds,
    }
}

/// Grain crushing at an equilibrium state: the grains whose contacts broke them are replaced by
/// their fragments, and the time step follows the smallest fragment. Returns whether any broke
/// (then the stage re-equilibrates and is checked again: cascades resolve at equilibrium).
fn crush_check(state: &mut RunState, ctx: &Context, observer: &mut dyn Observer) -> Result<bool, RunError> {
    let Some(model) = &ctx.crushing else { return Ok(false) };
    let scene = ctx.scene;
    let sim = &mut state.sim;
    let timer = std::time::Instant::now();
    let crushed = engine::crushing::crush(sim, model, scene.material.density).map_err(RunError::Unstable);
    state.crushing_seconds += timer.elapsed().as_secs_f64();
    let sim = &mut state.sim;
    let (events, before, after) = crushed?;
    if events.is_empty() {
        return Ok(false);
    }
    if state.crush_events.is_empty() {
        observer.note(&format!(
            "step {}: the first grain(s) crushed ({}); the curve counts them from now on",
            sim.step_count,
            events.len()
        ));
    }
    state.crush_energy.push(CrushEnergy { step: sim.step_count, grains: events.len(), before, after });
    state.crush_events.extend(events);
    sim.check_fines().map_err(RunError::Crushing)?;
    if let Some(p) = state.progress.as_mut() {
        p.last_crush_step = Some(sim.step_count);
    }
    let r_min = sim.particles.radius.iter().copied().fold(f64::INFINITY, f64::min);
    let dt = contact_time_step(scene, r_min)?;
    if dt < sim.dt {
        observer.note(&format!(
            "time step lowered from {:.3e} s to {dt:.3e} s for the smallest fragment (radius {r_min:.3e} m)",
            sim.dt
        ));
        sim.dt = dt;
    }
    Ok(true)
}

/// What a stage's equilibrium was judged against, for the diagnosis of one that never got there.
struct EquilibriumLimits {
    /// relative stress tolerance
    band: f64,
    /// unbalanced-force ratio limit
    unbalanced_force: f64,
    /// the scene's time-step safety factor (`time.safety`)
    safety: f64,
    /// the stage's servo gain, 1/s
    servo_gain: f64,
    /// the gain the servo ran at in the last check: the stage's, or lower where the pack's
    /// stiffness held it ([`StressServo::limited_by_stiffness`]), 1/s
    effective_gain: f64,
    /// the settings the stage sets itself (the others are `[loading]`'s)
    stage_sets: crate::stage::Equilibrium,
}

impl EquilibriumLimits {
    /// The key that sets the stage's `setting` (`servo_gain`, `max_steps`, `unbalanced_force`):
    /// the stage's own where it sets one, else `[loading]`'s.
    fn key(&self, number: usize, setting: &str) -> String {
        let s = &self.stage_sets;
        let own = match setting {
            "servo_gain" => s.servo_gain.is_some(),
            "max_steps" => s.max_steps.is_some(),
            "unbalanced_force" => s.unbalanced_force.is_some(),
            _ => unreachable!("not an equilibrium setting: {setting}"),
        };
        match (own, setting) {
            (true, _) => format!("stage[{number}].{setting}"),
            (false, "max_steps") => "loading.max_steps_per_stage".into(),
            (false, _) => format!("loading.{setting}"),
        }
    }
}

/// The pack as a stage that never settled left it, for the diagnosis.
struct PackAtStop {
    /// the largest relative error of the servoed stress components
    stress_error: f64,
    /// bulk stiffness by the uniform-strain sum, Pa ([`engine::probe::uniform_strain_bulk_modulus`])
    bulk_stiffness: f64,
    /// bonds that broke in this stage
    bonds_broken_in_stage: usize,
}

/// `g` rounded down to one significant digit, as a user would write it (0.3, not
/// 0.30000000000000004); None for a gain that is not finite and positive.
fn one_digit_below(g: f64) -> Option<f64> {
    (g.is_finite() && g > 0.0).then(|| {
        // the leading digit over a power of ten, so that 0.3 prints as 0.3
        let k = g.log10().floor() as i32;
        let digit = (g / 10f64.powi(k)).floor().clamp(1.0, 9.0);
        if k < 0 {
            digit / 10f64.powi(-k)
        } else {
            digit * 10f64.powi(k)
        }
    })
}

/// Servo checks between two judgements of the servo's gain against the pack's stiffness
/// (besides every check at which the stress crossed its target): each costs a pass over the
/// pairs (`engine::probe::uniform_strain_bulk_modulus`), and judged every check they cost 3–12%
/// of a 1000-grain compaction (measured once).
const STIFFNESS_CHECKS: u64 = 10;

/// Above this multiple of its limit, an unbalanced-force ratio at the end of a stage means the
/// pack never came to rest (rather than settling slowly).
const NEVER_AT_REST: f64 = 10.0;

/// The largest `time.safety` at which damped compactions were measured to settle (README,
/// "time step": bisected on a 300-grain compaction, 0.25 settles and 0.28 does not).
const MEASURED_STABLE_SAFETY: f64 = 0.25;

fn not_equilibrated(
    number: usize,
    stage: &Stage,
    steps: u64,
    m: &StateMeasures,
    limits: &EquilibriumLimits,
    pack: &PackAtStop,
    swings: &TargetSwings,
) -> RunError {
    let error = pack.stress_error;
    let target = match (stage.target_pressure(), stage) {
        (Some(p), _) => format!("{p:e} Pa"),
        (None, Stage::Relax(r)) if r.hold == Hold::Strain => "the cell held fixed".into(),
        (None, Stage::Relax(_)) => "the stress it started at".into(),
        (None, _) => stage.kind().to_string(),
    };
    let default_safety = TimeSpec::default().safety;
    let restless = m.unbalanced_force_ratio >= NEVER_AT_REST * limits.unbalanced_force;
    // the servo ran below the stage's gain: the pack's stiffness held it (`limited_by_stiffness`)
    let held = limits.effective_gain < limits.servo_gain;
    let held_at = || {
        format!(
            "{:.2e}/s, held there by the pack's bulk stiffness (now {:.2e} Pa by the uniform-strain sum): at most half the stress error corrected per servo check",
            limits.effective_gain, pack.bulk_stiffness
        )
    };
    let advice = if swings.overshooting() {
        let key = limits.key(number, "servo_gain");
        let gain = one_digit_below(limits.effective_gain / 5.0).unwrap_or(limits.effective_gain / 5.0);
        let cause = if held {
            format!(
                "even at {} — the pack's own motion carries it past the target (grains losing and regaining contact at a target this low)",
                held_at()
            )
        } else {
            "— its gain is too high for how the pack responds at a target this low".to_string()
        };
        format!(
            "the servo overshoots: the stress crossed its target {} times in this stage, swinging between {:.0}% below and {:.0}% above it {cause}; lower the gain for this stage (stage[{number}].servo_gain; {key} is {}), e.g. to {gain}",
            swings.crossings,
            -100.0 * swings.lowest,
            100.0 * swings.highest,
            limits.servo_gain,
        )
    } else if m.coordination < 1.0 && limits.servo_gain < 0.1 * Loading::default().servo_gain {
        let key = limits.key(number, "servo_gain");
        format!(
            "the pack is still a gas (coordination {:.2}): at {key} = {} the servo compacts the cell at only {} per second for a stress error of 100% (default gain {}) — raise it",
            m.coordination,
            limits.servo_gain,
            limits.servo_gain,
            Loading::default().servo_gain
        )
    } else if m.coordination < 1.0 {
        format!(
            "the pack is a gas at this pressure (no load-bearing contact network: coordination {:.2}); a target this low may be a unit slip (pressures are Pa: 100 MPa is 100e6 or \"100 MPa\"), or start from a denser pack",
            m.coordination
        )
    } else if restless && limits.safety > default_safety {
        format!(
            "the pack never came to rest (unbalanced-force ratio {:.2}, limit {:.2}) with a time step larger than the default: time.safety = {} (default {default_safety}; damped compactions were measured to settle only up to ≈ {MEASURED_STABLE_SAFETY}) — the step may be past this pack's stable range: lower time.safety",
            m.unbalanced_force_ratio, limits.unbalanced_force, limits.safety
        )
    } else if error > limits.band && held {
        format!(
            "the stress is {:.2}% from its target (band {:.2}%), the servo at {} (a higher {} would not be used); raise {}",
            100.0 * error,
            100.0 * limits.band,
            held_at(),
            limits.key(number, "servo_gain"),
            limits.key(number, "max_steps"),
        )
    } else if error > limits.band {
        format!(
            "the stress is {:.2}% from its target (band {:.2}%); raise {} or {}",
            100.0 * error,
            100.0 * limits.band,
            limits.key(number, "max_steps"),
            limits.key(number, "servo_gain")
        )
    } else {
        let moving = if matches!(stage, Stage::Relax(r) if r.hold == Hold::Strain) {
            "the pack keeps moving in its fixed cell"
        } else {
            "the stress is on target but the pack keeps moving"
        };
        format!(
            "{moving}: raise {} or loosen {}",
            limits.key(number, "max_steps"),
            limits.key(number, "unbalanced_force")
        )
    };
    let advice = match pack.bonds_broken_in_stage {
        0 => advice,
        n => format!("{n} bonds broke in this stage ({} left intact); {advice}", m.bonds),
    };
    RunError::NotEquilibrated {
        stage: number,
        kind: stage.kind().into(),
        target,
        steps,
        pressure: m.pressure,
        ufr: m.unbalanced_force_ratio,
        coordination: m.coordination,
        advice,
    }
}

/// Stop the cell, write the stage-end frame, report the stage; returns its curve point.
fn finish_stage(
    state: &mut RunState,
    stage: &Stage,
    number: usize,
    ufr_limit: f64,
    converged: bool,
    observer: &mut dyn Observer,
) -> CurvePoint {
    if let Some(low) = state.progress.as_ref().and_then(|p| p.lowest_held_gain) {
        observer.note(&format!(
            "stage {number} ({}): the servo ran below its gain where the pack's stiffness required it, down to {low:.2e}/s (at most half the stress error corrected per servo check; see README, \"Low targets and unloading\")",
            stage.kind()
        ));
    }
    let sim = &mut state.sim;
    sim.strain_rate = VelocityGradient::ZERO;
    let m = sim.measures();
    let equilibrated = m.unbalanced_force_ratio < ufr_limit;
    // the equilibrated state gets a frame of its own (unless the last step was a frame step)
    observer.stage_end_frame(sim, &m);
    let report = StageReport {
        stage: number,
        kind: stage.kind().into(),
        target_pressure: stage.target_pressure(),
        steps: sim.step_count,
        time: sim.time,
        measures: m,
        equilibrated,
    };
    observer.stage(sim, &report);
    measured_point(state, number, stage, &m, equilibrated, converged)
}

/// An unbalanced-force ratio for a message: undefined without contact forces.
fn ratio_text(ufr: f64) -> String {
    if ufr.is_finite() {
        format!("{ufr:.3e}")
    } else {
        "undefined (no contact forces)".into()
    }
}

/// Read a checkpoint file (for `--restart`).
pub fn read_checkpoint(path: &Path) -> Result<Checkpoint, checkpoint::CheckpointError> {
    checkpoint::read(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pack at stress error `error` whose stiffness the diagnosis does not know (the advice
    /// without it).
    fn unknown_pack(error: f64) -> PackAtStop {
        PackAtStop { stress_error: error, bulk_stiffness: f64::NAN, bonds_broken_in_stage: 0 }
    }

    fn advice_for(ufr: f64, coordination: f64, safety: f64, error: f64) -> String {
        advice_with_swings(ufr, coordination, safety, error, &TargetSwings::default())
    }

    fn advice_with_swings(ufr: f64, coordination: f64, safety: f64, error: f64, swings: &TargetSwings) -> String {
        let m = StateMeasures { unbalanced_force_ratio: ufr, coordination, pressure: 1e7, ..Default::default() };
        let limits = EquilibriumLimits {
            band: 0.01,
            unbalanced_force: 0.01,
            safety,
            servo_gain: 500.0,
            effective_gain: 500.0,
            stage_sets: Default::default(),
        };
        not_equilibrated(4, &Stage::hydrostatic(1e7), 2_000_000, &m, &limits, &unknown_pack(error), swings).to_string()
    }

    /// The advice names the key that sets each setting in this stage: the stage's own where it
    /// sets one, else `[loading]`'s.
    #[test]
    fn the_advice_names_the_stages_own_keys_where_it_sets_them() {
        let m = StateMeasures { unbalanced_force_ratio: 0.02, coordination: 5.0, pressure: 1e7, ..Default::default() };
        let advice = |stage_sets: crate::stage::Equilibrium, error: f64| {
            let limits = EquilibriumLimits {
                band: 0.01,
                unbalanced_force: 0.01,
                safety: 0.15,
                servo_gain: 500.0,
                effective_gain: 500.0,
                stage_sets,
            };
            not_equilibrated(
                4,
                &Stage::hydrostatic(1e7),
                2_000_000,
                &m,
                &limits,
                &unknown_pack(error),
                &TargetSwings::default(),
            )
            .to_string()
        };
        let own = crate::stage::Equilibrium {
            unbalanced_force: Some(0.01),
            max_steps: Some(1000),
            servo_gain: Some(100.0),
            ..Default::default()
        };
        let moving = advice(Default::default(), 0.0);
        assert!(moving.contains("raise loading.max_steps_per_stage or loosen loading.unbalanced_force"), "{moving}");
        let moving = advice(own, 0.0);
        assert!(moving.contains("raise stage[4].max_steps or loosen stage[4].unbalanced_force"), "{moving}");
        let off = advice(Default::default(), 0.05);
        assert!(off.contains("raise loading.max_steps_per_stage or loading.servo_gain"), "{off}");
        let off = advice(own, 0.05);
        assert!(off.contains("raise stage[4].max_steps or stage[4].servo_gain"), "{off}");
    }

    fn swings_of(errors: &[f64]) -> TargetSwings {
        let mut s = TargetSwings::default();
        errors.iter().for_each(|e| {
            s.record(*e, 0.01);
        });
        s
    }

    /// A crossing is a move from outside the band on one side to outside it on the other:
    /// the approach to the target and the wiggles inside the band are none, and the swing's
    /// extremes are taken from the first crossing on (not the stage's start, far from target).
    #[test]
    fn target_swings_count_crossings_of_the_band_only() {
        // from a loose pack: up to the target, a little past it inside the band, settled
        let settling = swings_of(&[-1.0, -0.6, -0.2, -0.03, 0.005, -0.004, 0.002, 0.0]);
        assert_eq!((settling.crossings, settling.checks), (0, 8));
        assert!(!settling.overshooting());
        // unloading from 600 times the target, then swinging across it at every check
        let mut errors = vec![600.0, 40.0];
        errors.extend((0..50).map(|k| if k % 2 == 0 { -1.1 } else { 2.3 }));
        let chattering = swings_of(&errors);
        assert_eq!(chattering.crossings, 50);
        assert_eq!((chattering.lowest, chattering.highest), (-1.1, 2.3));
        assert!(chattering.overshooting());
        // a few overshoots early in a long stage that then settles slowly: not the servo
        let mut errors: Vec<f64> = [-1.0, 0.5, -0.3, 0.2, -0.1, 0.05].into();
        errors.extend(std::iter::repeat_n(0.02, 1000));
        let early = swings_of(&errors);
        assert_eq!(early.crossings, 5);
        assert!(!early.overshooting());
        // non-finite errors (no contacts) are skipped
        assert_eq!(swings_of(&[f64::NAN, f64::INFINITY]).checks, 0);
        // `record` says at which checks the stress crossed (what re-judges the servo's gain)
        let mut s = TargetSwings::default();
        let crossed: Vec<bool> = [-1.0, 0.005, 0.5, -0.5, -0.2, 0.3].map(|e| s.record(e, 0.01)).into();
        assert_eq!(crossed, [false, false, true, true, false, true]);
    }

    /// A servo that keeps crossing its target is told to lower its gain, naming the stage's
    /// key and a value, whatever the last state looks like (even a momentary gas).
    #[test]
    fn an_overshooting_servo_is_told_to_lower_its_gain() {
        let chattering = swings_of(&(0..40).map(|k| if k % 2 == 0 { -1.0 } else { 1.5 }).collect::<Vec<_>>());
        for coordination in [0.1, 5.2] {
            let advice = advice_with_swings(0.5, coordination, 0.15, 0.8, &chattering);
            assert!(advice.contains("servo overshoots") && advice.contains("39 times"), "{advice}");
            assert!(advice.contains("stage[4].servo_gain") && advice.contains("e.g. to 100"), "{advice}");
            assert!(!advice.contains("gas") && !advice.contains("raise"), "{advice}");
        }
        // a stiff pack and a low target: a cemented pack (K ≈ 5.7 GPa by the uniform-strain
        // sum) unloaded to 45 Pa at gain 10, a check every 20 steps of 1e-8 s: the loop gain
        // 3·10·2e-7·5.7e9/45 = 760 held the servo to 0.5·45/(3·5.7e9·2e-7) = 6.58e-3/s; if it
        // overshoots even so, the advice is a fifth of the gain it ran at, 1.3e-3: 0.001 at one digit
        let m = StateMeasures {
            unbalanced_force_ratio: 0.5,
            coordination: 3.4,
            pressure: 2e5,
            bonds: 27,
            ..Default::default()
        };
        let check_seconds = 20.0 * 1e-8;
        let held =
            engine::servo::StressServo::hydrostatic(45.0, 10.0, 2000.0).limited_by_stiffness(check_seconds, 5.7e9);
        assert!((held.gain - 0.5 * 45.0 / (3.0 * 5.7e9 * check_seconds)).abs() < 1e-15, "{}", held.gain);
        let mut limits = EquilibriumLimits {
            band: 0.01,
            unbalanced_force: 0.01,
            safety: 0.15,
            servo_gain: 10.0,
            effective_gain: held.gain,
            stage_sets: crate::stage::Equilibrium { servo_gain: Some(10.0), ..Default::default() },
        };
        let stiff = PackAtStop { stress_error: 0.8, bulk_stiffness: 5.7e9, bonds_broken_in_stage: 1068 };
        let advice =
            not_equilibrated(7, &Stage::hydrostatic(45.0), 2_000_000, &m, &limits, &stiff, &chattering).to_string();
        assert!(advice.contains("e.g. to 0.001") && advice.contains("even at 6.58e-3/s"), "{advice}");
        assert!(advice.contains("stage[7].servo_gain is 10"), "{advice}");
        assert!(advice.contains("1068 bonds broke in this stage (27 left intact)"), "{advice}");
        // held and not overshooting, only slow: a higher gain would not be used
        let slow =
            not_equilibrated(7, &Stage::hydrostatic(45.0), 2_000_000, &m, &limits, &stiff, &TargetSwings::default())
                .to_string();
        assert!(slow.contains("would not be used") && slow.ends_with("raise loading.max_steps_per_stage"), "{slow}");
        // not held: a fifth of the stage's gain
        limits.effective_gain = limits.servo_gain;
        let soft = PackAtStop { stress_error: 0.8, bulk_stiffness: 1e6, bonds_broken_in_stage: 0 };
        let advice =
            not_equilibrated(7, &Stage::hydrostatic(45.0), 2_000_000, &m, &limits, &soft, &chattering).to_string();
        assert!(advice.contains("e.g. to 2") && !advice.contains("stiffness") && !advice.contains("broke"), "{advice}");
        // the gain is rounded down to one digit, printed as the user would write it
        let digit = |g: f64| one_digit_below(g).map(|g| g.to_string());
        assert_eq!(
            [0.35, 25.0, 0.0197, 1.0, 7e-4].map(digit).map(Option::unwrap),
            ["0.3", "20", "0.01", "1", "0.0007"]
        );
        assert_eq!((digit(0.0), digit(f64::NAN), digit(f64::INFINITY)), (None, None, None));
        let undefined = advice_with_swings(f64::NAN, 0.0, 0.15, 1.0, &TargetSwings::default());
        assert!(undefined.contains("undefined (no contact forces)") && !undefined.contains("NaN"), "{undefined}");
    }

    /// A stage that never equilibrates is diagnosed by what its last state shows: a pack that
    /// never came to rest with a time step above the default points at `time.safety` (the
    /// tradeoff's 2× setting, 0.3, ended at a ratio of 0.9999 and was told to raise the servo
    /// gain); at the default step the servo and the step budget; no network, a unit slip.
    #[test]
    fn a_stage_that_never_settles_is_diagnosed_by_its_last_state() {
        let restless_large_step = advice_for(0.9999, 6.5, 0.3, 0.031);
        assert!(restless_large_step.contains("lower time.safety"), "{restless_large_step}");
        assert!(restless_large_step.contains("time.safety = 0.3 (default 0.15"), "{restless_large_step}");
        let restless_default_step = advice_for(0.9999, 6.5, 0.15, 0.031);
        assert!(!restless_default_step.contains("time.safety"), "{restless_default_step}");
        assert!(restless_default_step.contains("loading.servo_gain"), "{restless_default_step}");
        // settling, only slowly: not the time step
        let slow = advice_for(0.05, 6.5, 0.3, 0.0);
        assert!(slow.contains("keeps moving") && !slow.contains("time.safety"), "{slow}");
        let gas = advice_for(0.9999, 0.2, 0.3, 0.5);
        assert!(gas.contains("gas") && gas.contains("unit slip"), "{gas}");
        // a gas because the servo barely moves (found by fuzzing: servo_gain = 0.0005 was told
        // its target might be a unit slip)
        let m = StateMeasures { unbalanced_force_ratio: f64::NAN, coordination: 0.0, ..Default::default() };
        let limits = EquilibriumLimits {
            band: 0.01,
            unbalanced_force: 0.01,
            safety: 0.15,
            servo_gain: 5e-4,
            effective_gain: 5e-4,
            stage_sets: Default::default(),
        };
        let slow = not_equilibrated(
            1,
            &Stage::hydrostatic(1e6),
            2_000_000,
            &m,
            &limits,
            &unknown_pack(1.0),
            &TargetSwings::default(),
        )
        .to_string();
        assert!(slow.contains("loading.servo_gain = 0.0005") && slow.contains("raise it"), "{slow}");
        assert!(!slow.contains("unit slip"), "{slow}");
    }
}
