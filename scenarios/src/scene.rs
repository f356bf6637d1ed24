//! The scene file: materials, the starting pack, numerical settings and the ordered stages.
//!
//! ```toml
//! [scene]      name, description, seed
//! [material]   grain: bulk_modulus + shear_modulus, or young_modulus + poisson; density, friction, …
//! [pack]       particles, radius_min, radius_max, initial_fraction   — or —   file = "pack.txt"
//! [damping]    local
//! [time]       safety, skin
//! [loading]    servo and equilibrium settings shared by the stages
//! [output]     frame_interval
//! [[stage]]    kind = "compact" | "strain" | "relax" | "checkpoint", in the order they run
//! ```
//!
//! Values with a dimension may carry a unit (`pressure = "100 MPa"`, `radius_min = "0.1 mm"`);
//! bare numbers are SI. Unknown keys and out-of-range values are errors naming the key path
//! (`stage[2].pressure`, stages counted from 1) and the valid range.

use crate::stage::{parse_stages, Stage};
use crate::units::serde_si;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("cannot read scene {0}: {1}")]
    Io(String, std::io::Error),
    #[error("scene {0}: {1}")]
    Parse(String, String),
    #[error("scene key {key} = {value}: valid range is {range}")]
    Range { key: String, value: String, range: String },
    #[error("scene key {key}: {message}")]
    Key { key: String, message: String },
}

/// A relative tolerance or ratio must lie in (0, 1): at 1 or above it accepts anything (a
/// stress off by its whole target, net forces as large as the contact forces).
pub(crate) fn relative_measure(key: &str, value: f64) -> Result<(), SceneError> {
    if value > 0.0 && value < 1.0 {
        Ok(())
    } else {
        Err(range(key, value, "0 < value < 1 (a relative measure)"))
    }
}

pub(crate) fn range(key: &str, value: impl std::fmt::Display, range: &str) -> SceneError {
    SceneError::Range { key: key.into(), value: value.to_string(), range: range.into() }
}

pub(crate) fn key_error(key: &str, message: impl Into<String>) -> SceneError {
    SceneError::Key { key: key.into(), message: message.into() }
}

/// The scene as read (the file's sections), before the stages are interpreted.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    scene: Meta,
    material: Material,
    pack: PackSpec,
    #[serde(default)]
    damping: Damping,
    #[serde(default)]
    time: TimeSpec,
    #[serde(default)]
    loading: Loading,
    #[serde(default)]
    output: Output,
    #[serde(default)]
    crushing: Option<Crushing>,
    #[serde(default)]
    stage: Vec<toml::Table>,
}

/// Grain crushing (`engine::crushing`): Weibull strengths of the grains' surfaces against the
/// tensile stress their contacts put on them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Crushing {
    /// Weibull modulus m (> 0)
    pub weibull_modulus: f64,
    /// characteristic strength σ0 at the reference diameter, Pa
    #[serde(deserialize_with = "serde_si::pressure")]
    pub characteristic_strength: f64,
    /// reference diameter d0, m
    #[serde(deserialize_with = "serde_si::length")]
    pub reference_diameter: f64,
    /// grains smaller than this radius do not break, m
    #[serde(deserialize_with = "serde_si::length")]
    pub min_radius: f64,
    /// seed of the strength draws (default: the scene's seed)
    #[serde(default)]
    pub seed: Option<u64>,
    /// how σ0 was chosen (recorded in summary.json)
    #[serde(default)]
    pub calibration: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    pub scene: Meta,
    pub material: Material,
    pub pack: PackSpec,
    pub damping: Damping,
    pub time: TimeSpec,
    pub loading: Loading,
    pub output: Output,
    /// grain crushing (None: grains never break, and the run pays nothing for it)
    #[serde(default)]
    pub crushing: Option<Crushing>,
    /// the stages, in order
    pub stages: Vec<Stage>,
    /// directory of the scene file (relative pack files are found from it)
    #[serde(skip)]
    pub base_dir: Option<PathBuf>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Meta {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// random seed of the pack (default 1)
    #[serde(default = "one")]
    pub seed: u64,
}

fn one() -> u64 {
    1
}

/// Grain material: give `bulk_modulus` + `shear_modulus`, or `young_modulus` + `poisson`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Pa
    #[serde(default, deserialize_with = "serde_si::pressure_opt")]
    pub bulk_modulus: Option<f64>,
    /// Pa
    #[serde(default, deserialize_with = "serde_si::pressure_opt")]
    pub shear_modulus: Option<f64>,
    /// Pa
    #[serde(default, deserialize_with = "serde_si::pressure_opt")]
    pub young_modulus: Option<f64>,
    pub poisson: Option<f64>,
    /// kg/m³
    #[serde(deserialize_with = "serde_si::density")]
    pub density: f64,
    /// Coulomb friction coefficient, ≥ 0
    pub friction: f64,
    /// coefficient of restitution in (0, 1], default 0.5
    #[serde(default = "half")]
    pub restitution: f64,
    /// rolling-resistance coefficient μ_r ≥ 0 (constant directional torque), default 0 (off)
    #[serde(default)]
    pub rolling_friction: f64,
    /// accept moduli and densities outside the plausible ranges of solid grains (default false)
    #[serde(default)]
    pub allow_implausible: bool,
}

/// Plausible ranges for solid grains: moduli from soft polymers (0.1 GPa) to diamond-like
/// (10 TPa), densities from 100 kg/m³ (foams) to 30 000 kg/m³ (past osmium).
const PLAUSIBLE_MODULUS: (f64, f64) = (1e8, 1e13);
const PLAUSIBLE_DENSITY: (f64, f64) = (100.0, 3e4);

/// Largest `radius_max / radius_min` of a random pack: sand and bead packs span a few times;
/// past a hundred the smallest grain's time step and the largest grain's neighbour cells make
/// a run impractical (and the value is more likely a unit slip).
const MAX_SIZE_RATIO: f64 = 100.0;

/// A value out of its plausible range, with the likely unit slip.
fn implausible(key: &str, value: f64, unit: &str, range: (f64, f64), scale: f64, scaled_unit: &str) -> SceneError {
    let hint = if value * scale >= range.0 && value * scale <= range.1 {
        format!("; did you mean {value}e{} {unit} ({value} {scaled_unit})?", scale.log10().round())
    } else {
        String::new()
    };
    key_error(
        key,
        format!(
            "{value} {unit} is implausible for a grain (plausible {:e}..{:e} {unit}){hint} Set material.allow_implausible = true to run it anyway",
            range.0, range.1
        ),
    )
}

fn half() -> f64 {
    0.5
}

/// The starting pack: a random loose pack (`particles`, radii, fraction) or a pack file in
/// the bench kit's format (`file`, relative to the scene file).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PackSpec {
    /// pack file (`# box …` line, rows `id x y z radius`), instead of a random loose pack
    #[serde(default)]
    pub file: Option<PathBuf>,
    #[serde(default)]
    pub particles: Option<usize>,
    /// m
    #[serde(default, deserialize_with = "length_opt")]
    pub radius_min: Option<f64>,
    /// m
    #[serde(default, deserialize_with = "length_opt")]
    pub radius_max: Option<f64>,
    /// packing fraction of the random loose start, (0, 0.4], default 0.35
    #[serde(default = "loose")]
    pub initial_fraction: f64,
}

fn length_opt<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    serde_si::length(d).map(Some)
}

fn loose() -> f64 {
    0.35
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Damping {
    /// Cundall's local damping coefficient in [0, 1), default 0.7
    #[serde(default = "local_default")]
    pub local: f64,
}

fn local_default() -> f64 {
    0.7
}

impl Default for Damping {
    fn default() -> Self {
        Self { local: local_default() }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    /// time step as a fraction of the Rayleigh time of the smallest grain, (0, 1], default 0.15
    #[serde(default = "safety")]
    pub safety: f64,
    /// neighbour-list skin over the smallest radius, default 0.25
    #[serde(default = "skin")]
    pub skin: f64,
}

fn safety() -> f64 {
    0.15
}

fn skin() -> f64 {
    0.25
}

impl Default for TimeSpec {
    fn default() -> Self {
        Self { safety: safety(), skin: skin() }
    }
}

/// How stages are controlled (shared by all stages; a stage may override the equilibrium
/// settings), and the old shorthand `pressures`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Loading {
    /// shorthand: one `compact` stage per hydrostatic pressure, Pa (exclusive with `[[stage]]`)
    #[serde(default, deserialize_with = "serde_si::pressures", skip_serializing)]
    pub pressures: Option<Vec<f64>>,
    /// servo strain rate per unit relative stress error, 1/s, default 500
    #[serde(default = "gain")]
    pub servo_gain: f64,
    /// largest servo strain rate, 1/s, default 2000
    #[serde(default = "max_rate")]
    pub max_strain_rate: f64,
    /// a stage is at equilibrium when the unbalanced-force ratio is below this, default 0.01
    #[serde(default = "ufr")]
    pub unbalanced_force: f64,
    /// … and every stress-controlled component within this relative tolerance of its target
    /// (off-diagonal: of the mean target), default 0.01; the servo aims at the target itself
    #[serde(default = "tol")]
    pub pressure_tolerance: f64,
    /// steps between servo / equilibrium checks, default 20
    #[serde(default = "interval")]
    pub check_interval: u64,
    /// a stage that has not equilibrated after this many steps stops the run, default 2e6
    #[serde(default = "max_steps")]
    pub max_steps_per_stage: u64,
}

fn gain() -> f64 {
    500.0
}
fn max_rate() -> f64 {
    2000.0
}
fn ufr() -> f64 {
    0.01
}
fn tol() -> f64 {
    0.01
}
fn interval() -> u64 {
    20
}
fn max_steps() -> u64 {
    2_000_000
}

impl Default for Loading {
    fn default() -> Self {
        Loading {
            pressures: None,
            servo_gain: gain(),
            max_strain_rate: max_rate(),
            unbalanced_force: ufr(),
            pressure_tolerance: tol(),
            check_interval: interval(),
            max_steps_per_stage: max_steps(),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Output {
    /// steps between trajectory frames, default 2000 (every stage also ends with a frame)
    #[serde(default = "frames")]
    pub frame_interval: u64,
}

fn frames() -> u64 {
    2000
}

impl Default for Output {
    fn default() -> Self {
        Self { frame_interval: frames() }
    }
}

/// The random loose pack of a scene (`particles`, radii), resolved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RandomPack {
    pub particles: usize,
    pub radius_min: f64,
    pub radius_max: f64,
    pub fraction: f64,
}

impl Scene {
    pub fn from_toml(text: &str, name: &str) -> Result<Self, SceneError> {
        let file: SceneFile = toml::from_str(text).map_err(|e| SceneError::Parse(name.into(), e.to_string()))?;
        let stages = match (&file.loading.pressures, file.stage.is_empty()) {
            (Some(_), false) => {
                return Err(key_error(
                    "loading.pressures",
                    "give either the shorthand loading.pressures or [[stage]] tables, not both",
                ))
            }
            (Some(p), true) => {
                if p.windows(2).any(|w| w[1] <= w[0]) {
                    return Err(range(
                        "loading.pressures",
                        format!("{p:?}"),
                        "strictly increasing (write [[stage]] tables to unload)",
                    ));
                }
                p.iter().map(|&p| Stage::hydrostatic(p)).collect()
            }
            (None, _) => parse_stages(&file.stage)?,
        };
        let s = Scene {
            scene: file.scene,
            material: file.material,
            pack: file.pack,
            damping: file.damping,
            time: file.time,
            loading: Loading { pressures: None, ..file.loading },
            output: file.output,
            crushing: file.crushing,
            stages,
            base_dir: None,
        };
        s.validate()?;
        Ok(s)
    }

    pub fn read(path: &Path) -> Result<Self, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|e| SceneError::Io(path.display().to_string(), e))?;
        let mut s = Self::from_toml(&text, &path.display().to_string())?;
        s.base_dir = path.parent().map(Path::to_path_buf);
        Ok(s)
    }

    /// (Young's modulus, Poisson's ratio, shear modulus) of the grains.
    pub fn elastic(&self) -> Result<(f64, f64, f64), SceneError> {
        let m = &self.material;
        match (m.bulk_modulus, m.shear_modulus, m.young_modulus, m.poisson) {
            (Some(k), Some(g), None, None) => {
                Ok((9.0 * k * g / (3.0 * k + g), (3.0 * k - 2.0 * g) / (2.0 * (3.0 * k + g)), g))
            }
            (None, None, Some(e), Some(nu)) => Ok((e, nu, e / (2.0 * (1.0 + nu)))),
            _ => Err(range(
                "material",
                "incomplete",
                "either bulk_modulus and shear_modulus, or young_modulus and poisson",
            )),
        }
    }

    /// The random pack parameters (`None` when the scene starts from a pack file).
    pub fn random_pack(&self) -> Result<Option<RandomPack>, SceneError> {
        let p = &self.pack;
        if p.file.is_some() {
            return Ok(None);
        }
        let need =
            |k: &str, v: Option<f64>| v.ok_or_else(|| key_error(&format!("pack.{k}"), "missing (or give pack.file)"));
        Ok(Some(RandomPack {
            particles: p.particles.ok_or_else(|| key_error("pack.particles", "missing (or give pack.file)"))?,
            radius_min: need("radius_min", p.radius_min)?,
            radius_max: need("radius_max", p.radius_max)?,
            fraction: p.initial_fraction,
        }))
    }

    /// The pack file, resolved against the scene's directory.
    pub fn pack_file(&self) -> Option<PathBuf> {
        let f = self.pack.file.as_ref()?;
        Some(match &self.base_dir {
            Some(d) if f.is_relative() => d.join(f),
            _ => f.clone(),
        })
    }

    pub fn validate(&self) -> Result<(), SceneError> {
        let (e, nu, _) = self.elastic()?;
        for (k, v) in [
            ("material.bulk_modulus", self.material.bulk_modulus),
            ("material.shear_modulus", self.material.shear_modulus),
            ("material.young_modulus", self.material.young_modulus),
        ] {
            if let Some(v) = v {
                if !(v.is_finite() && v > 0.0) {
                    return Err(range(k, v, "finite, > 0 Pa"));
                }
            }
        }
        if !(e.is_finite() && e > 0.0 && nu > -1.0 && nu < 0.5) {
            return Err(range("material", format!("E = {e}, ν = {nu}"), "E > 0 and −1 < ν < 0.5"));
        }
        let m = &self.material;
        if !(m.density.is_finite() && m.density > 0.0) {
            return Err(range("material.density", m.density, "finite, > 0 kg/m³"));
        }
        if !m.allow_implausible {
            for (k, v) in [
                ("material.bulk_modulus", m.bulk_modulus),
                ("material.shear_modulus", m.shear_modulus),
                ("material.young_modulus", m.young_modulus),
            ] {
                if let Some(v) = v.filter(|v| *v < PLAUSIBLE_MODULUS.0 || *v > PLAUSIBLE_MODULUS.1) {
                    return Err(implausible(k, v, "Pa", PLAUSIBLE_MODULUS, 1e9, "GPa"));
                }
            }
            if m.density < PLAUSIBLE_DENSITY.0 || m.density > PLAUSIBLE_DENSITY.1 {
                return Err(implausible("material.density", m.density, "kg/m³", PLAUSIBLE_DENSITY, 1e3, "g/cm³"));
            }
        }
        if !(m.friction.is_finite() && m.friction >= 0.0) {
            return Err(range("material.friction", m.friction, "finite, ≥ 0"));
        }
        if !(m.rolling_friction.is_finite() && m.rolling_friction >= 0.0) {
            return Err(range("material.rolling_friction", m.rolling_friction, "finite, ≥ 0"));
        }
        if !(m.restitution > 0.0 && m.restitution <= 1.0) {
            return Err(range("material.restitution", m.restitution, "0 < e ≤ 1"));
        }
        let p = &self.pack;
        if p.file.is_some() {
            for (k, given) in [
                ("particles", p.particles.is_some()),
                ("radius_min", p.radius_min.is_some()),
                ("radius_max", p.radius_max.is_some()),
            ] {
                if given {
                    return Err(key_error(&format!("pack.{k}"), "not used with pack.file: give one or the other"));
                }
            }
        } else if let Some(r) = self.random_pack()? {
            if !(2..=10_000_000).contains(&r.particles) {
                return Err(range("pack.particles", r.particles, "2 ≤ particles ≤ 10⁷"));
            }
            if !(r.radius_min.is_finite() && r.radius_min > 0.0) {
                return Err(range("pack.radius_min", r.radius_min, "finite, > 0 m"));
            }
            if !(r.radius_max.is_finite() && r.radius_max >= r.radius_min) {
                return Err(range("pack.radius_max", r.radius_max, "finite, ≥ radius_min"));
            }
            if r.radius_max > MAX_SIZE_RATIO * r.radius_min {
                return Err(range(
                    "pack.radius_max",
                    r.radius_max,
                    &format!(
                        "≤ {MAX_SIZE_RATIO} × radius_min = {:e} m (here {:.0}×: the time step follows the smallest grain and the neighbour cells the largest, so a pack this polydisperse cannot be run; a unit slip? lengths are m: 0.15 mm is 1.5e-4 or \"0.15 mm\")",
                        MAX_SIZE_RATIO * r.radius_min,
                        r.radius_max / r.radius_min
                    ),
                ));
            }
            if !(r.fraction > 0.0 && r.fraction <= 0.4) {
                return Err(range("pack.initial_fraction", r.fraction, "0 < fraction ≤ 0.4"));
            }
        }
        if !(0.0..1.0).contains(&self.damping.local) {
            return Err(range("damping.local", self.damping.local, "0 ≤ α < 1"));
        }
        if !(self.time.safety > 0.0 && self.time.safety <= 1.0) {
            return Err(range("time.safety", self.time.safety, "0 < safety ≤ 1"));
        }
        if !(self.time.skin > 0.0 && self.time.skin <= 2.0) {
            return Err(range("time.skin", self.time.skin, "0 < skin ≤ 2 (× smallest radius)"));
        }
        let l = &self.loading;
        for (k, v) in [("loading.servo_gain", l.servo_gain), ("loading.max_strain_rate", l.max_strain_rate)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(range(k, v, "finite, > 0"));
            }
        }
        for (k, v) in
            [("loading.unbalanced_force", l.unbalanced_force), ("loading.pressure_tolerance", l.pressure_tolerance)]
        {
            relative_measure(k, v)?;
        }
        if l.check_interval == 0 {
            return Err(range("loading.check_interval", 0, "≥ 1"));
        }
        if l.max_steps_per_stage == 0 {
            return Err(range("loading.max_steps_per_stage", 0, "≥ 1"));
        }
        if self.output.frame_interval == 0 {
            return Err(range("output.frame_interval", 0, "≥ 1"));
        }
        if let Some(c) = &self.crushing {
            if !(c.weibull_modulus.is_finite() && c.weibull_modulus > 0.0) {
                return Err(range("crushing.weibull_modulus", c.weibull_modulus, "finite, > 0"));
            }
            for (k, v) in [
                ("crushing.characteristic_strength", c.characteristic_strength),
                ("crushing.reference_diameter", c.reference_diameter),
                ("crushing.min_radius", c.min_radius),
            ] {
                if !(v.is_finite() && v > 0.0) {
                    return Err(range(k, v, "finite, > 0 (SI)"));
                }
            }
        }
        if self.stages.is_empty() {
            return Err(key_error("stage", "no stages: add [[stage]] tables (kind = \"compact\", pressure = …)"));
        }
        crate::stage::check_order(&self.stages, self.pack.file.is_some())?;
        Ok(())
    }

    /// The scene as canonical JSON (SI values, defaults filled in): what identifies it for a
    /// restart, and what `summary.json` records.
    pub fn canonical_json(&self) -> serde_json::Value {
        serde_json::to_value(self).expect("scenes serialise")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SHIPPED: &str = include_str!("../hydrostatic-uncemented.toml");

    #[test]
    fn shipped_scene_parses() {
        let s = Scene::from_toml(SHIPPED, "shipped").unwrap();
        let (e, nu, _) = s.elastic().unwrap();
        assert!((e - 66892666287.663445).abs() < 1e-3);
        assert!((nu - 0.27657760090960776).abs() < 1e-15);
        assert_eq!(s.stages.len(), 7);
    }

    #[test]
    fn unknown_keys_and_bad_values_name_the_key() {
        let bad = SHIPPED.replace("friction = 0.5", "friction = 0.5\nfricton = 0.3");
        let e = Scene::from_toml(&bad, "t").unwrap_err().to_string();
        assert!(e.contains("fricton"), "{e}");
        let bad = SHIPPED.replace("density = 2500.0", "density = -1.0");
        let e = Scene::from_toml(&bad, "t").unwrap_err().to_string();
        assert!(e.contains("material.density") && e.contains("> 0"), "{e}");
    }

    /// A scene keeps its identity (its canonical form, which a restart compares with the
    /// checkpoint's) when a key it does not use is added to the program: a stage without
    /// `servo_gain` has none in its canonical form (a checkpoint from before the key existed
    /// was refused as "made by another scene" at `stages[0].equilibrium.servo_gain`), and one
    /// with it has it.
    #[test]
    fn an_unset_stage_servo_gain_leaves_the_scenes_identity_as_it_was() {
        let plain = Scene::from_toml(SHIPPED, "t").unwrap().canonical_json();
        assert!(!plain.to_string().contains("servo_gain\":null"), "{}", plain["stages"][0]);
        assert!(plain["stages"][0]["equilibrium"].get("servo_gain").is_none(), "{}", plain["stages"][0]);
        let set = SHIPPED.replacen("pressure = 1e6\n", "pressure = 1e6\nservo_gain = 100\n", 1);
        assert_ne!(set, SHIPPED);
        let set = Scene::from_toml(&set, "t").unwrap().canonical_json();
        assert_eq!(set["stages"][0]["equilibrium"]["servo_gain"], 100.0, "{}", set["stages"][0]);
    }

    /// Relative tolerances at 1 or above accept anything (found by fuzzing: a
    /// `pressure_tolerance` of 10000 ended stages at any pressure and ran for minutes): refused
    /// in `[loading]` and in a stage alike, with the range; values just below 1 are accepted.
    #[test]
    fn relative_tolerances_of_one_or_more_are_refused() {
        assert!(SHIPPED.contains("unbalanced_force = 0.01") && SHIPPED.contains("pressure_tolerance = 0.01"));
        for key in ["unbalanced_force", "pressure_tolerance"] {
            for v in ["1.0", "10000.0"] {
                let bad = SHIPPED.replacen(&format!("{key} = 0.01"), &format!("{key} = {v}"), 1);
                let e = Scene::from_toml(&bad, "t").unwrap_err().to_string();
                assert!(e.contains(&format!("loading.{key}")) && e.contains("0 < value < 1"), "{e}");
            }
            let ok = SHIPPED.replacen(&format!("{key} = 0.01"), &format!("{key} = 0.5"), 1);
            assert!(Scene::from_toml(&ok, "t").is_ok(), "{key} = 0.5");
            let staged = format!("{SHIPPED}\n[[stage]]\nkind = \"compact\"\npressure = 1e6\n{key} = 2.0\n");
            let e = Scene::from_toml(&staged, "t").unwrap_err().to_string();
            assert!(e.contains(&format!("].{key}")) && e.contains("0 < value < 1"), "{e}");
        }
    }

    #[test]
    fn a_pack_spanning_more_than_a_hundredfold_in_radius_is_refused_as_a_likely_unit_slip() {
        let radius_max = |v: &str| SHIPPED.replace("radius_max = 1.5e-4", &format!("radius_max = {v}"));
        assert_ne!(radius_max("x"), SHIPPED, "the shipped scene's radius_max line changed");
        // 0.15 m where 0.15 mm was meant: 1500 × radius_min
        let e = Scene::from_toml(&radius_max("0.15"), "t").unwrap_err().to_string();
        assert!(e.contains("pack.radius_max") && e.contains("1500×") && e.contains("unit slip"), "{e}");
        // a hundredfold is accepted, and a tenfold of course
        assert!(Scene::from_toml(&radius_max("1.0e-2"), "t").is_ok());
        assert!(Scene::from_toml(&radius_max("1.0e-3"), "t").is_ok());
    }

    #[test]
    fn the_pressures_shorthand_gives_compact_stages_and_excludes_stage_tables() {
        let short =
            SHIPPED.split("[[stage]]").next().unwrap().replace("[loading]", "[loading]\npressures = [1e6, \"2 MPa\"]");
        let s = Scene::from_toml(&short, "t").unwrap();
        assert_eq!(s.stages, vec![Stage::hydrostatic(1e6), Stage::hydrostatic(2e6)]);
        let both = SHIPPED.replace("[loading]", "[loading]\npressures = [1e6]");
        let e = Scene::from_toml(&both, "t").unwrap_err().to_string();
        assert!(e.contains("loading.pressures"), "{e}");
        let down = short.replace("[1e6, \"2 MPa\"]", "[2e6, 1e6]");
        assert!(Scene::from_toml(&down, "t").unwrap_err().to_string().contains("increasing"));
    }

    #[test]
    fn unit_suffixes_are_read_as_si_and_reported() {
        let t = SHIPPED
            .replace("bulk_modulus = 49.9e9", "bulk_modulus = \"49.9 GPa\"")
            .replace("radius_min = 1.0e-4", "radius_min = \"0.1 mm\"");
        crate::units::take_notes();
        let s = Scene::from_toml(&t, "t").unwrap();
        assert_eq!(s.material.bulk_modulus, Some(49.9e9));
        assert_eq!(s.pack.radius_min, Some(1e-4));
        let notes = crate::units::take_notes();
        assert!(notes.iter().any(|n| n.contains("49.9 GPa")), "{notes:?}");
        let bad = SHIPPED.replace("bulk_modulus = 49.9e9", "bulk_modulus = \"49.9 furlongs\"");
        let e = Scene::from_toml(&bad, "t").unwrap_err().to_string();
        assert!(e.contains("bulk_modulus"), "{e}");
    }
}
