//! What a run reports (`summary.json`): the loading curve, the strain stages' paths, the
//! cement stages' and probes' records, the timers.

use engine::simulation::StepTimers;
use serde::{Deserialize, Serialize};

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
