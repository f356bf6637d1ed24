//! A run in progress: the simulation, where the run is in its stages and what it has recorded
//! so far. This is what a checkpoint stores, so a restart goes on bit for bit.

use super::{
    CementRecord, CrushEnergy, CurvePoint, ModuliRecord, StageTimer, StrainPath, StrainPathPoint, TargetSwings,
};
use engine::servo::StressServo;
use engine::Simulation;
use serde::{Deserialize, Serialize};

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
    pub(super) fn axial_strain(&self, sim: &Simulation, axis: usize) -> f64 {
        let l0 = self.axis_length.expect("strain stages record their axis");
        (sim.cell.lengths()[axis] - l0) / l0
    }
}
