//! The stages of a scene, `[[stage]]` tables run in file order, each with a `kind`:
//!
//! | kind | keys | what it does |
//! |---|---|---|
//! | `compact` | `pressure = P` or `stress = [sx, sy, sz]`; `shear_stress = [syz, sxz, sxy]` (default 0); `friction` (default the material's) | servo the whole stress tensor of the cell to the target (loading or unloading) and hold it until equilibrium, with the grain contacts' Coulomb coefficient `friction` during the stage (a low value prepares a dense pack; the material's friction is back at the stage's end) |
//! | `strain` | `axis`, `strain`, `rate`, `lateral = "oedometric" \| "triaxial"`, `lateral_stress` | strain one axis at `rate` (1/s) until its strain has changed by `strain` (negative shortens); the lateral axes held at zero strain (oedometric) or at `lateral_stress` (triaxial; default the current mean lateral stress); shear stress held at zero |
//! | `relax` | `hold = "stress" \| "strain"` | hold the stress at the start of the stage (servo) or the cell fixed until equilibrium |
//! | `checkpoint` | `file` (default `stage_N.ckpt`) | write a checkpoint of the run to `DIR/file` |
//! | `cement` | cement moduli (`bulk_modulus` + `shear_modulus`, …), `volume_fraction`, `strength = { criterion = …, … }`, `strength_source`, `distribution`, `gaps` (`bridged` \| `none`), `fidelity`, `table_resolution`, `after_failure` (`contact` \| `confined`), `crack_friction` | deposit cement on the current contacts and narrow gaps: they become bonds (`engine::cementation`) |
//! | `probe` | `strain` (default 1e-5), `modes` (default `["isotropic", "axial", "shear"]`), `relax` (default true), `unbalanced_force` (default 1e-5), `max_steps`, `fluid_modulus` + `fluid_density` (Gassmann, optional), `label` | measure K, G, Vp, Vs of the current state by small strains of both signs, affine and relaxed, with the uniform-strain sum and the closed-form theory; the state is left as it was (`engine::probe`) |
//! | `snapshot` | `name` (default `"snapshot"`) | remember the current state |
//! | `restore` | `name` (default `"snapshot"`) | go back to a remembered state (e.g. to cement the same precompacted pack with another cement volume) |
//!
//! `compact` and `relax` stages take optional `unbalanced_force`, `pressure_tolerance`,
//! `max_steps` and `servo_gain` overriding the scene's `[loading]` settings. Pressures and stresses are Pa
//! (compression positive) or strings with a unit (`"100 MPa"`).
//!
//! Stages are counted from 1 in error messages, as they appear in the file: `stage[2].pressure`.

use crate::scene::{key_error, range, relative_measure, SceneError};
use crate::units::{value_from_toml, Dimension};
use serde::{Deserialize, Serialize};

/// Optional per-stage overrides of the scene's equilibrium settings.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Equilibrium {
    pub unbalanced_force: Option<f64>,
    pub pressure_tolerance: Option<f64>,
    pub max_steps: Option<u64>,
    /// the servo's gain in this stage, 1/s per unit relative stress error (None: the scene's
    /// `loading.servo_gain`): a low target may need a lower gain than the rest of the run.
    /// Left out of the scene's canonical form when unset, so that a scene without it keeps
    /// the identity it had before the key existed (checkpoints made then still restart).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub servo_gain: Option<f64>,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Compact {
    /// diagonal stress targets, Pa, compression positive
    pub stress: [f64; 3],
    /// off-diagonal targets (yz, xz, xy), Pa
    pub shear_stress: [f64; 3],
    pub equilibrium: Equilibrium,
    /// Coulomb friction coefficient of the grain contacts during this stage only (default: the
    /// material's): a low value prepares a dense pack, e.g. the paper's random pack of porosity
    /// ≈ 36% and coordination ≈ 9 (Dvorkin & Yin 1995, after eqn 2), which glass friction
    /// (0.5) does not reach under hydrostatic loading. The material's friction is back when the
    /// stage ends: contacts keep their shear springs (capped at this stage's μ F_n).
    #[serde(default)]
    pub friction: Option<f64>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Lateral {
    /// lateral strain held at zero
    Oedometric,
    /// lateral stress held
    Triaxial,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Strain {
    /// 0, 1, 2 for x, y, z
    pub axis: usize,
    /// engineering strain increment of the axis over the stage (negative: shortening)
    pub strain: f64,
    /// strain rate magnitude, 1/s
    pub rate: f64,
    pub lateral: Lateral,
    /// triaxial lateral stress, Pa (None: the mean lateral stress at the start of the stage)
    pub lateral_stress: Option<f64>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Hold {
    Stress,
    Strain,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Relax {
    pub hold: Hold,
    pub equilibrium: Equilibrium,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CheckpointStage {
    /// file name inside the output directory (None: `stage_N.ckpt`)
    pub file: Option<String>,
}

/// A strain probe of the current state (see `engine::probe`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProbeStage {
    /// label in outputs (default "probe N")
    pub label: String,
    /// strain magnitude of each increment
    pub strain: f64,
    pub isotropic: bool,
    pub axial: bool,
    pub shear: bool,
    /// also the relaxed moduli
    pub relax: bool,
    /// the relaxations' equilibrium: unbalanced-force ratio limit
    pub unbalanced_force: f64,
    /// steps per relaxation (None: the scene's `loading.max_steps_per_stage`)
    pub max_steps: Option<u64>,
    /// Gassmann saturation: pore-fluid bulk modulus (Pa) and density (kg/m³)
    pub fluid: Option<(f64, f64)>,
}

/// Remember (`snapshot`) or go back to (`restore`) a state by name.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NamedState {
    pub name: String,
}

/// Cement deposited at this moment (see `engine::cementation`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CementStage {
    /// label in outputs (default "cement")
    pub name: String,
    /// shear modulus, Pa
    pub shear_modulus: f64,
    pub poisson: f64,
    /// fraction of the current pore volume, (0, 1]
    pub volume_fraction: f64,
    pub distribution: engine::cementation::Distribution,
    /// which near-contacts become bonds: `"bridged"` (default: the gaps a pendular bridge of
    /// the bond's volume spans) or `"none"` (the touching contacts only)
    #[serde(default)]
    pub gaps: engine::cementation::GapBonds,
    pub fidelity: contact_laws::fidelity::Fidelity,
    /// grid-size multiplier of the table (fidelity "table"), 1..=8
    pub table_resolution: usize,
    pub strength: contact_laws::yield_check::YieldCriterion,
    /// where the strength values come from (recorded in the outputs)
    pub strength_source: String,
    /// what a bond becomes when its cement yields: `"contact"` (default: a Hertz–Mindlin
    /// contact) or `"confined"` (cracked cement that stays, compression and friction only;
    /// `engine::bonds::AfterFailure`)
    #[serde(default)]
    pub after_failure: AfterFailureChoice,
    /// Coulomb coefficient of cracked cement (`after_failure = "confined"`); default the
    /// material's `friction`
    #[serde(default)]
    pub crack_friction: Option<f64>,
}

/// The scene's word for [`engine::bonds::AfterFailure`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AfterFailureChoice {
    #[default]
    Contact,
    Confined,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Stage {
    Compact(Compact),
    Strain(Strain),
    Relax(Relax),
    Checkpoint(CheckpointStage),
    Cement(CementStage),
    Probe(ProbeStage),
    Snapshot(NamedState),
    Restore(NamedState),
}

/// Every kind, as written in scene files.
pub const KINDS: [&str; 8] = ["compact", "strain", "relax", "checkpoint", "cement", "probe", "snapshot", "restore"];

impl Stage {
    /// A hydrostatic compact stage at `pressure` (Pa) with the scene's equilibrium settings.
    pub fn hydrostatic(pressure: f64) -> Self {
        Stage::Compact(Compact {
            stress: [pressure; 3],
            shear_stress: [0.0; 3],
            equilibrium: Equilibrium::default(),
            friction: None,
        })
    }

    pub fn kind(&self) -> &'static str {
        match self {
            Stage::Compact(_) => "compact",
            Stage::Strain(_) => "strain",
            Stage::Relax(_) => "relax",
            Stage::Checkpoint(_) => "checkpoint",
            Stage::Cement(_) => "cement",
            Stage::Probe(_) => "probe",
            Stage::Snapshot(_) => "snapshot",
            Stage::Restore(_) => "restore",
        }
    }

    /// The mean target stress of a stress-controlled stage, Pa.
    pub fn target_pressure(&self) -> Option<f64> {
        match self {
            Stage::Compact(c) => Some(c.stress.iter().sum::<f64>() / 3.0),
            _ => None,
        }
    }
}

/// Reads one stage table, remembering which keys were used.
struct Fields<'a> {
    index: usize,
    table: &'a toml::Table,
    used: Vec<&'static str>,
}

impl<'a> Fields<'a> {
    fn key(&self, k: &str) -> String {
        format!("stage[{}].{k}", self.index)
    }

    fn get(&mut self, k: &'static str) -> Option<&'a toml::Value> {
        self.used.push(k);
        self.table.get(k)
    }

    fn quantity(&mut self, k: &'static str, dim: Dimension) -> Result<Option<f64>, SceneError> {
        match self.get(k) {
            None => Ok(None),
            Some(v) => {
                let x = value_from_toml(v, dim).map_err(|e| key_error(&self.key(k), e))?;
                if !x.is_finite() {
                    return Err(range(&self.key(k), x, "finite"));
                }
                Ok(Some(x))
            }
        }
    }

    fn positive(&mut self, k: &'static str, dim: Dimension) -> Result<Option<f64>, SceneError> {
        let v = self.quantity(k, dim)?;
        if let Some(x) = v {
            if x <= 0.0 {
                return Err(range(&self.key(k), x, &format!("finite, > 0 {}", dim.si_unit())));
            }
        }
        Ok(v)
    }

    /// A relative tolerance or ratio: dimensionless, 0 < v < 1 ([`relative_measure`]).
    fn below_one(&mut self, k: &'static str) -> Result<Option<f64>, SceneError> {
        let v = self.quantity(k, Dimension::Dimensionless)?;
        if let Some(x) = v {
            relative_measure(&self.key(k), x)?;
        }
        Ok(v)
    }

    /// A Coulomb friction coefficient: dimensionless, finite, ≥ 0.
    fn friction(&mut self, k: &'static str) -> Result<Option<f64>, SceneError> {
        let v = self.quantity(k, Dimension::Dimensionless)?;
        if let Some(mu) = v {
            if mu < 0.0 {
                return Err(range(&self.key(k), mu, "finite, ≥ 0 (a Coulomb coefficient)"));
            }
        }
        Ok(v)
    }

    fn triple(&mut self, k: &'static str, dim: Dimension) -> Result<Option<[f64; 3]>, SceneError> {
        let Some(v) = self.get(k) else { return Ok(None) };
        let key = self.key(k);
        let a = v.as_array().filter(|a| a.len() == 3).ok_or_else(|| {
            key_error(&key, format!("expected a list of three values [x, y, z] in {}", dim.si_unit()))
        })?;
        let mut out = [0.0; 3];
        for (o, x) in out.iter_mut().zip(a) {
            *o = value_from_toml(x, dim).map_err(|e| key_error(&key, e))?;
            if !o.is_finite() {
                return Err(range(&key, *o, "finite"));
            }
        }
        Ok(Some(out))
    }

    fn count(&mut self, k: &'static str) -> Result<Option<u64>, SceneError> {
        match self.get(k) {
            None => Ok(None),
            Some(toml::Value::Integer(i)) if *i >= 1 => Ok(Some(*i as u64)),
            Some(v) => Err(range(&self.key(k), v, "an integer ≥ 1")),
        }
    }

    fn word(&mut self, k: &'static str, valid: &[&str]) -> Result<Option<String>, SceneError> {
        match self.get(k) {
            None => Ok(None),
            Some(toml::Value::String(s)) if valid.is_empty() || valid.contains(&s.as_str()) => Ok(Some(s.clone())),
            Some(v) => Err(range(&self.key(k), v, &format!("one of {}", quoted(valid)))),
        }
    }

    fn equilibrium(&mut self) -> Result<Equilibrium, SceneError> {
        Ok(Equilibrium {
            unbalanced_force: self.below_one("unbalanced_force")?,
            pressure_tolerance: self.below_one("pressure_tolerance")?,
            max_steps: self.count("max_steps")?,
            servo_gain: self.positive("servo_gain", Dimension::Dimensionless)?,
        })
    }

    /// A required key reported missing while the table holds a misspelling of it: the
    /// misspelt key is the error to show (it explains the missing one). Any other error as is.
    fn misspelt_instead_of_missing(&self, kind: &str, e: SceneError) -> SceneError {
        let SceneError::Key { key, message } = &e else { return e };
        let Some(missing) = key.strip_prefix(&format!("stage[{}].", self.index)) else { return e };
        if !message.starts_with("missing") {
            return e;
        }
        let unread = self.table.keys().filter(|k| *k != "kind" && !self.used.contains(&k.as_str()));
        for k in unread {
            if closest(k, &[missing]).is_some() {
                return key_error(
                    &self.key(k),
                    format!("unknown key for kind = \"{kind}\" (did you mean {missing}? {key} is {message})"),
                );
            }
        }
        e
    }

    /// Every key of the table must have been read.
    fn finish(self, kind: &str) -> Result<(), SceneError> {
        for k in self.table.keys() {
            if k != "kind" && !self.used.contains(&k.as_str()) {
                let mut valid: Vec<&str> = self.used.clone();
                valid.sort_unstable();
                valid.dedup();
                let hint = match closest(k, &valid) {
                    Some(v) => format!(" (did you mean {v}?)"),
                    None => String::new(),
                };
                return Err(key_error(
                    &self.key(k),
                    format!("unknown key for kind = \"{kind}\"{hint}; valid keys: {}", valid.join(", ")),
                ));
            }
        }
        Ok(())
    }
}

/// The valid key a misspelt one most likely meant: within two edits, the nearest.
fn closest<'v>(key: &str, valid: &[&'v str]) -> Option<&'v str> {
    valid.iter().map(|v| (strsim::damerau_levenshtein(key, v), *v)).filter(|(d, _)| *d <= 2).min().map(|(_, v)| v)
}

fn quoted(v: &[&str]) -> String {
    v.iter().map(|s| format!("\"{s}\"")).collect::<Vec<_>>().join(", ")
}

fn parse_stage(index: usize, table: &toml::Table) -> Result<Stage, SceneError> {
    let mut f = Fields { index, table, used: Vec::new() };
    let kind = match table.get("kind") {
        None => return Err(key_error(&f.key("kind"), format!("missing; valid kinds: {}", quoted(&KINDS)))),
        Some(toml::Value::String(s)) if KINDS.contains(&s.as_str()) => s.clone(),
        Some(v) => {
            return Err(key_error(&f.key("kind"), format!("{v} is not a stage kind; valid kinds: {}", quoted(&KINDS))))
        }
    };
    let stage = match parse_kind(&kind, &mut f) {
        Ok(stage) => stage,
        Err(e) => return Err(f.misspelt_instead_of_missing(&kind, e)),
    };
    f.finish(&kind)?;
    Ok(stage)
}

/// The stage of a known kind from its table's keys.
fn parse_kind(kind: &str, f: &mut Fields) -> Result<Stage, SceneError> {
    Ok(match kind {
        "compact" => {
            let pressure = f.positive("pressure", Dimension::Pressure)?;
            let stress = f.triple("stress", Dimension::Pressure)?;
            let stress = match (pressure, stress) {
                (Some(p), None) => [p; 3],
                (None, Some(s)) => {
                    if let Some(x) = s.iter().find(|x| **x <= 0.0) {
                        return Err(range(&f.key("stress"), x, "each component finite, > 0 Pa (compression positive)"));
                    }
                    s
                }
                (Some(_), Some(_)) => {
                    return Err(key_error(&f.key("pressure"), "give pressure or stress, not both"));
                }
                (None, None) => {
                    return Err(key_error(
                        &f.key("pressure"),
                        "missing: kind = \"compact\" needs pressure = P or stress = [sx, sy, sz] (Pa)",
                    ))
                }
            };
            let shear_stress = f.triple("shear_stress", Dimension::Pressure)?.unwrap_or([0.0; 3]);
            let friction = f.friction("friction")?;
            Stage::Compact(Compact { stress, shear_stress, equilibrium: f.equilibrium()?, friction })
        }
        "strain" => {
            let axis = match f.word("axis", &["x", "y", "z"])? {
                Some(a) => ["x", "y", "z"].iter().position(|x| *x == a).unwrap(),
                None => return Err(key_error(&f.key("axis"), "missing: \"x\", \"y\" or \"z\"")),
            };
            let strain = f.quantity("strain", Dimension::Dimensionless)?.ok_or_else(|| {
                key_error(&f.key("strain"), "missing: the strain increment of the axis (negative shortens)")
            })?;
            if strain == 0.0 || strain.abs() >= 0.5 {
                return Err(range(&f.key("strain"), strain, "0 < |strain| < 0.5"));
            }
            let rate = f
                .positive("rate", Dimension::Rate)?
                .ok_or_else(|| key_error(&f.key("rate"), "missing: the strain rate magnitude, 1/s"))?;
            let lateral = match f.word("lateral", &["oedometric", "triaxial"])?.as_deref() {
                Some("triaxial") => Lateral::Triaxial,
                _ => Lateral::Oedometric,
            };
            let lateral_stress = f.positive("lateral_stress", Dimension::Pressure)?;
            if lateral_stress.is_some() && lateral == Lateral::Oedometric {
                return Err(key_error(&f.key("lateral_stress"), "only with lateral = \"triaxial\""));
            }
            Stage::Strain(Strain { axis, strain, rate, lateral, lateral_stress })
        }
        "relax" => {
            let hold = match f.word("hold", &["stress", "strain"])?.as_deref() {
                Some("strain") => Hold::Strain,
                _ => Hold::Stress,
            };
            Stage::Relax(Relax { hold, equilibrium: f.equilibrium()? })
        }
        "checkpoint" => {
            let file = f.word("file", &[])?;
            if let Some(name) = &file {
                if name.is_empty() || name.contains('/') || name.contains('\\') || name == "checkpoint.ckpt" {
                    return Err(range(
                        &f.key("file"),
                        format!("\"{name}\""),
                        "a plain file name inside the output directory, not checkpoint.ckpt",
                    ));
                }
            }
            Stage::Checkpoint(CheckpointStage { file })
        }
        "cement" => Stage::Cement(parse_cement(f)?),
        "probe" => Stage::Probe(parse_probe(f)?),
        "snapshot" | "restore" => {
            let name = f.word("name", &[])?.unwrap_or_else(|| "snapshot".into());
            if name.is_empty() {
                return Err(range(&f.key("name"), "\"\"", "a non-empty name"));
            }
            if kind == "snapshot" {
                Stage::Snapshot(NamedState { name })
            } else {
                Stage::Restore(NamedState { name })
            }
        }
        _ => unreachable!("checked above"),
    })
}

fn parse_probe(f: &mut Fields) -> Result<ProbeStage, SceneError> {
    let label = f.word("label", &[])?.unwrap_or_else(|| format!("probe {}", f.index));
    let strain = f.positive("strain", Dimension::Dimensionless)?.unwrap_or(1e-5);
    if strain >= 1e-2 {
        return Err(range(
            &f.key("strain"),
            strain,
            "0 < strain < 0.01 (a probe is a small increment; 1e-5 is typical)",
        ));
    }
    let valid = ["isotropic", "axial", "shear"];
    let modes: Vec<String> = match f.get("modes") {
        None => valid.iter().map(|s| s.to_string()).collect(),
        Some(toml::Value::Array(a)) if !a.is_empty() => {
            let mut out = Vec::new();
            for v in a {
                match v.as_str() {
                    Some(m) if valid.contains(&m) => out.push(m.to_string()),
                    _ => return Err(range(&f.key("modes"), v, &format!("a list of {}", quoted(&valid)))),
                }
            }
            out
        }
        Some(v) => return Err(range(&f.key("modes"), v, &format!("a non-empty list of {}", quoted(&valid)))),
    };
    let has = |m: &str| modes.iter().any(|x| x == m);
    let (isotropic, axial, shear) = (has("isotropic"), has("axial"), has("shear"));
    if !isotropic && !axial {
        return Err(key_error(&f.key("modes"), "the bulk modulus needs \"isotropic\" or \"axial\""));
    }
    if !shear && !axial {
        return Err(key_error(&f.key("modes"), "the shear modulus needs \"shear\" or \"axial\""));
    }
    let relax = match f.get("relax") {
        None => true,
        Some(toml::Value::Boolean(b)) => *b,
        Some(v) => return Err(range(&f.key("relax"), v, "true or false")),
    };
    let unbalanced_force = f.below_one("unbalanced_force")?.unwrap_or(1e-5);
    let max_steps = f.count("max_steps")?;
    let fluid =
        match (f.positive("fluid_modulus", Dimension::Pressure)?, f.positive("fluid_density", Dimension::Density)?) {
            (Some(k), Some(rho)) => Some((k, rho)),
            (None, None) => None,
            (Some(_), None) => {
                return Err(key_error(
                    &f.key("fluid_density"),
                    "missing: Gassmann needs the fluid's density too (kg/m³)",
                ))
            }
            (None, Some(_)) => {
                return Err(key_error(
                    &f.key("fluid_modulus"),
                    "missing: Gassmann needs the fluid's bulk modulus too (Pa)",
                ))
            }
        };
    Ok(ProbeStage { label, strain, isotropic, axial, shear, relax, unbalanced_force, max_steps, fluid })
}

fn parse_cement(f: &mut Fields) -> Result<CementStage, SceneError> {
    use contact_laws::fidelity::Fidelity;
    use contact_laws::yield_check::YieldCriterion;
    let name = f.word("name", &[])?.unwrap_or_else(|| "cement".into());
    let (k, g, e, nu) = (
        f.positive("bulk_modulus", Dimension::Pressure)?,
        f.positive("shear_modulus", Dimension::Pressure)?,
        f.positive("young_modulus", Dimension::Pressure)?,
        f.quantity("poisson", Dimension::Dimensionless)?,
    );
    let (shear_modulus, poisson) =
        match (k, g, e, nu) {
            (Some(k), Some(g), None, None) => (g, (3.0 * k - 2.0 * g) / (2.0 * (3.0 * k + g))),
            (None, Some(g), None, Some(nu)) => (g, nu),
            (None, None, Some(e), Some(nu)) => (e / (2.0 * (1.0 + nu)), nu),
            _ => return Err(key_error(
                &f.key("bulk_modulus"),
                "give the cement's bulk_modulus + shear_modulus, shear_modulus + poisson, or young_modulus + poisson",
            )),
        };
    if !(poisson > -1.0 && poisson < 0.5) {
        return Err(range(&f.key("poisson"), poisson, "−1 < ν < 0.5 (check the cement's moduli)"));
    }
    let volume_fraction = f.quantity("volume_fraction", Dimension::Dimensionless)?.ok_or_else(|| {
        key_error(&f.key("volume_fraction"), "missing: the cement volume as a fraction of the pore volume")
    })?;
    if !(volume_fraction > 0.0 && volume_fraction <= 1.0) {
        return Err(range(&f.key("volume_fraction"), volume_fraction, "0 < fraction ≤ 1 (of the current pore volume)"));
    }
    let distribution = match f.word("distribution", &["equal_volume", "equal_ratio"])?.as_deref() {
        Some("equal_ratio") => engine::cementation::Distribution::EqualRatio,
        _ => engine::cementation::Distribution::EqualVolume,
    };
    let gaps = match f.word("gaps", &engine::cementation::GapBonds::ALL.map(|g| g.name()))? {
        Some(w) => w.parse().expect("checked"),
        None => engine::cementation::GapBonds::default(),
    };
    let fidelity = match f.word("fidelity", &["exact", "table", "fit", "punch"])? {
        Some(w) => w.parse::<Fidelity>().expect("checked"),
        None => Fidelity::Table,
    };
    let table_resolution = f.count("table_resolution")?.unwrap_or(1);
    if table_resolution > 8 {
        return Err(range(&f.key("table_resolution"), table_resolution, "1 ≤ resolution ≤ 8"));
    }
    let strength_key = f.key("strength");
    let table = match f.get("strength") {
        Some(toml::Value::Table(t)) => t,
        Some(other) => return Err(key_error(&strength_key, format!("expected a table {{ criterion = \"…\", … }}, got {other}"))),
        None => {
            return Err(key_error(
                &strength_key,
                "missing: the cement's yield criterion, e.g. { criterion = \"strength_triple\", tensile_strength = \"60 MPa\", compressive_strength = \"100 MPa\", shear_strength = \"35 MPa\" }",
            ))
        }
    };
    let criteria = ["mohr_coulomb", "strength_triple", "parallel_bond", "bpm_rotational"];
    let mut s = Fields { index: f.index, table, used: Vec::new() };
    let sub = |k: &str| format!("{strength_key}.{k}");
    let criterion = match s.get("criterion") {
        Some(toml::Value::String(c)) if criteria.contains(&c.as_str()) => c.clone(),
        other => {
            return Err(key_error(
                &sub("criterion"),
                format!("{}; valid: {}", other.map(|v| v.to_string()).unwrap_or("missing".into()), quoted(&criteria)),
            ))
        }
    };
    let mut need = |k: &'static str, dim: Dimension| -> Result<f64, SceneError> {
        let v = s.quantity(k, dim).map_err(|e| match e {
            SceneError::Key { message, .. } => key_error(&sub(k), message),
            SceneError::Range { value, range: r, .. } => range(&sub(k), value, &r),
            other => other,
        })?;
        match v {
            Some(x) if x > 0.0 => Ok(x),
            Some(x) => Err(range(&sub(k), x, "finite, > 0")),
            None => {
                let misspelt = s.table.keys().find(|t| !s.used.contains(&t.as_str()) && closest(t, &[k]).is_some());
                Err(match misspelt {
                    Some(t) => key_error(
                        &sub(t),
                        format!("unknown key for criterion = \"{criterion}\" (did you mean {k}? it is missing)"),
                    ),
                    None => key_error(&sub(k), format!("missing: criterion = \"{criterion}\" needs it")),
                })
            }
        }
    };
    let strength = match criterion.as_str() {
        "mohr_coulomb" => YieldCriterion::MohrCoulomb {
            cohesion: need("cohesion", Dimension::Pressure)?,
            friction_angle: need("friction_angle", Dimension::Angle)?,
            tensile_strength: need("tensile_strength", Dimension::Pressure)?,
        },
        "strength_triple" => YieldCriterion::StrengthTriple {
            tensile_strength: need("tensile_strength", Dimension::Pressure)?,
            compressive_strength: need("compressive_strength", Dimension::Pressure)?,
            shear_strength: need("shear_strength", Dimension::Pressure)?,
        },
        "parallel_bond" => YieldCriterion::ParallelBond {
            tensile_strength: need("tensile_strength", Dimension::Pressure)?,
            shear_strength: need("shear_strength", Dimension::Pressure)?,
        },
        _ => YieldCriterion::BpmRotational {
            critical_tension: need("critical_tension", Dimension::Dimensionless)?,
            critical_shear: need("critical_shear", Dimension::Dimensionless)?,
            critical_twist: need("critical_twist", Dimension::Dimensionless)?,
            critical_bending: need("critical_bending", Dimension::Dimensionless)?,
        },
    };
    if let YieldCriterion::MohrCoulomb { friction_angle, .. } = strength {
        if friction_angle >= std::f64::consts::FRAC_PI_2 {
            return Err(range(&sub("friction_angle"), friction_angle, "0 < φ < π/2 rad (or \"30 deg\")"));
        }
    }
    for k in s.table.keys() {
        if !s.used.contains(&k.as_str()) {
            let hint = match closest(k, &s.used) {
                Some(v) => format!(" (did you mean {v}?)"),
                None => String::new(),
            };
            return Err(key_error(&sub(k), format!("unknown key for criterion = \"{criterion}\"{hint}")));
        }
    }
    let strength_source = f.word("strength_source", &[])?.unwrap_or_default();
    let after_failure = match f.word("after_failure", &["contact", "confined"])?.as_deref() {
        Some("confined") => AfterFailureChoice::Confined,
        _ => AfterFailureChoice::Contact,
    };
    let crack_friction = f.friction("crack_friction")?;
    if crack_friction.is_some() && after_failure != AfterFailureChoice::Confined {
        return Err(key_error(
            &f.key("crack_friction"),
            "only with after_failure = \"confined\" (a failed bond is otherwise a Hertz–Mindlin contact with the material's friction)",
        ));
    }
    Ok(CementStage {
        name,
        shear_modulus,
        poisson,
        volume_fraction,
        distribution,
        gaps,
        fidelity,
        table_resolution: table_resolution as usize,
        strength,
        strength_source,
        after_failure,
        crack_friction,
    })
}

/// The `[[stage]]` tables, in order.
pub(crate) fn parse_stages(tables: &[toml::Table]) -> Result<Vec<Stage>, SceneError> {
    tables.iter().enumerate().map(|(i, t)| parse_stage(i + 1, t)).collect()
}

/// A stage that needs a stressed pack cannot come before the first `compact` stage of a
/// random loose pack (which carries no stress).
pub(crate) fn check_order(stages: &[Stage], starts_from_file: bool) -> Result<(), SceneError> {
    let mut confined = starts_from_file;
    // the stage (from 1) whose cement the pack carries now, if any
    let mut cemented_by: Option<usize> = None;
    // each snapshot's name and the cementation it remembers
    let mut snapshots: Vec<(&str, Option<usize>)> = Vec::new();
    for (i, s) in stages.iter().enumerate() {
        match s {
            Stage::Snapshot(n) => snapshots.push((&n.name, cemented_by)),
            Stage::Restore(n) => match snapshots.iter().rev().find(|(name, _)| *name == n.name) {
                Some((_, cemented)) => cemented_by = *cemented,
                None => {
                    let names: Vec<&str> = snapshots.iter().map(|(name, _)| *name).collect();
                    let names = if names.is_empty() { "none".to_string() } else { quoted(&names) };
                    return Err(key_error(
                        &format!("stage[{}].name", i + 1),
                        format!("no earlier snapshot stage named \"{}\" (snapshots so far: {names})", n.name),
                    ));
                }
            },
            Stage::Cement(_) => {
                if let Some(first) = cemented_by {
                    return Err(key_error(
                        &format!("stage[{}].kind", i + 1),
                        format!(
                            "the pack is cemented already (by stage {first}): a cement stage cements an uncemented pack's contacts — to compare cement contents on one pack, put a snapshot stage before stage {first} and a restore stage before this one (as scenarios/moduli-vs-cement.toml does)"
                        ),
                    ));
                }
                cemented_by = Some(i + 1);
            }
            _ => {}
        }
        let needs = match s {
            Stage::Relax(r) => r.hold == Hold::Stress,
            Stage::Strain(s) => s.lateral == Lateral::Triaxial && s.lateral_stress.is_none(),
            Stage::Cement(_) | Stage::Probe(_) => true,
            _ => false,
        };
        if needs && !confined {
            return Err(key_error(
                &format!("stage[{}].kind", i + 1),
                match s {
                    Stage::Cement(_) => "a cement stage needs a compacted pack (its contacts become bonds): put a compact stage before it".into(),
                    Stage::Probe(_) => "a probe stage needs a compacted pack (a loose pack has no moduli): put a compact stage before it".into(),
                    _ => format!(
                        "a \"{}\" stage that holds the current stress cannot run before the pack carries any: put a compact stage before it",
                        s.kind()
                    ),
                },
            ));
        }
        confined |= matches!(s, Stage::Compact(_) | Stage::Strain(_));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Vec<Stage>, SceneError> {
        #[derive(serde::Deserialize)]
        struct T {
            stage: Vec<toml::Table>,
        }
        let t: T = toml::from_str(text).unwrap();
        let s = parse_stages(&t.stage)?;
        check_order(&s, false)?;
        Ok(s)
    }

    fn err(text: &str) -> String {
        parse(text).unwrap_err().to_string()
    }

    #[test]
    fn every_kind_parses_with_units() {
        let s = parse(
            r#"
[[stage]]
kind = "compact"
pressure = "20 MPa"
[[stage]]
kind = "compact"
stress = [1e6, 2e6, "3 MPa"]
shear_stress = [0, 0, 1e4]
max_steps = 1000
[[stage]]
kind = "strain"
axis = "z"
strain = -0.01
rate = 0.5
lateral = "triaxial"
[[stage]]
kind = "relax"
hold = "strain"
[[stage]]
kind = "checkpoint"
file = "after.ckpt"
"#,
        )
        .unwrap();
        assert_eq!(s[0], Stage::hydrostatic(20e6));
        match &s[1] {
            Stage::Compact(c) => {
                assert_eq!(c.stress, [1e6, 2e6, 3e6]);
                assert_eq!(c.shear_stress[2], 1e4);
                assert_eq!(c.equilibrium.max_steps, Some(1000));
            }
            other => panic!("{other:?}"),
        }
        assert!(matches!(s[2], Stage::Strain(Strain { axis: 2, lateral: Lateral::Triaxial, .. })));
        assert!(matches!(s[3], Stage::Relax(Relax { hold: Hold::Strain, .. })));
        assert_eq!(s[4], Stage::Checkpoint(CheckpointStage { file: Some("after.ckpt".into()) }));
    }

    #[test]
    fn stage_errors_name_the_stage_and_key() {
        let one = "[[stage]]\nkind = \"compact\"\npressure = 1e6\n";
        let e = err(&format!("{one}[[stage]]\nkind = \"compac\"\n"));
        assert!(e.contains("stage[2].kind") && e.contains("\"compact\", "), "{e}");
        let e = err(&format!("{one}[[stage]]\nkind = \"compact\"\n"));
        assert!(e.contains("stage[2].pressure") && e.contains("missing"), "{e}");
        let e = err(&format!("{one}[[stage]]\nkind = \"compact\"\npressure = -1e6\n"));
        assert!(e.contains("stage[2].pressure") && e.contains("> 0"), "{e}");
        let e = err(&format!("{one}[[stage]]\nkind = \"compact\"\npresure = 1e6\npressure = 1e6\n"));
        assert!(e.contains("stage[2].presure") && e.contains("valid keys"), "{e}");
        let e = err(&format!("{one}[[stage]]\nkind = \"compact\"\npressure = \"1 MPascal\"\n"));
        assert!(e.contains("stage[2].pressure"), "{e}");
        let e = err(&format!("{one}[[stage]]\nkind = \"compact\"\npressure = 2e6\nfriction = -0.1\n"));
        assert!(e.contains("stage[2].friction") && e.contains("≥ 0"), "{e}");
        let s = parse(&format!("{one}friction = 0.05\n")).unwrap();
        assert!(matches!(s[0], Stage::Compact(Compact { friction: Some(mu), .. }) if mu == 0.05));
        let e = err("[[stage]]\nkind = \"relax\"\n");
        assert!(e.contains("stage[1].kind") && e.contains("compact stage before"), "{e}");
        let e = err("[[stage]]\npressure = 1e6\n");
        assert!(e.contains("stage[1].kind") && e.contains("missing"), "{e}");
    }

    #[test]
    fn a_misspelt_key_is_named_with_the_key_it_meant() {
        let one = "[[stage]]\nkind = \"compact\"\npressure = 1e6\n";
        // a misspelt required key: the misspelling is the error, not the missing key
        let e = err(&format!("{one}[[stage]]\nkind = \"compact\"\npresure = 1e6\n"));
        assert!(e.contains("stage[2].presure") && e.contains("did you mean pressure?"), "{e}");
        // a misspelt optional key: the hint names the valid key
        let e = err(&format!("{one}[[stage]]\nkind = \"compact\"\npressure = 1e6\nfricton = 0.1\n"));
        assert!(e.contains("stage[2].fricton") && e.contains("did you mean friction?"), "{e}");
        // no valid key within two edits: no hint
        let e = err(&format!("{one}[[stage]]\nkind = \"compact\"\npressure = 1e6\ncolour = 1\n"));
        assert!(e.contains("stage[2].colour") && !e.contains("did you mean"), "{e}");
        // a missing key and an unrelated unknown one: the missing key is the error
        let e = err(&format!("{one}[[stage]]\nkind = \"compact\"\ncolour = 1\n"));
        assert!(e.contains("stage[2].pressure") && e.contains("missing"), "{e}");
        // inside a cement stage's strength table
        let cement = |strength: &str| {
            format!("{one}[[stage]]\nkind = \"cement\"\nbulk_modulus = 6.8e9\nshear_modulus = 2e9\nvolume_fraction = 0.1\nstrength = {{ criterion = \"parallel_bond\", {strength} }}\n")
        };
        let e = err(&cement("tensile_strength = 6e7, shear_strenght = 3.5e7"));
        assert!(e.contains("stage[2].strength.shear_strenght") && e.contains("did you mean shear_strength?"), "{e}");
        let e = err(&cement("tensile_strength = 6e7, shear_strength = 3.5e7, tensile_strenth = 1"));
        assert!(e.contains("stage[2].strength.tensile_strenth") && e.contains("did you mean tensile_strength?"), "{e}");
        let e = err(&cement("tensile_strength = 6e7"));
        assert!(e.contains("stage[2].strength.shear_strength") && e.contains("missing"), "{e}");
        assert!(parse(&cement("tensile_strength = 6e7, shear_strength = 3.5e7")).is_ok());
    }

    /// A cement stage cements an uncemented pack (found by fuzzing: a duplicated cement stage
    /// ran to it and stopped with "grains 8 and 16 are bonded already"): a second one on a
    /// cemented pack is refused before the run, unless a restore of a snapshot taken before
    /// the first cementation comes between them — the moduli-vs-cement pattern, which stays valid.
    #[test]
    fn a_cement_stage_on_a_cemented_pack_is_refused_before_the_run() {
        let compact = "[[stage]]\nkind = \"compact\"\npressure = 1e6\n";
        let cement = "[[stage]]\nkind = \"cement\"\nbulk_modulus = 6.8e9\nshear_modulus = 2e9\nvolume_fraction = 0.1\nstrength = { criterion = \"parallel_bond\", tensile_strength = 6e7, shear_strength = 3.5e7 }\n";
        let snapshot = |name: &str| format!("[[stage]]\nkind = \"snapshot\"\nname = \"{name}\"\n");
        let restore = |name: &str| format!("[[stage]]\nkind = \"restore\"\nname = \"{name}\"\n");
        let e = err(&format!("{compact}{cement}{compact}{cement}"));
        assert!(e.contains("stage[4].kind") && e.contains("cemented already (by stage 2)"), "{e}");
        // restored to the uncemented pack in between: valid (moduli-vs-cement)
        let s = parse(&format!("{compact}{}{cement}{}{cement}", snapshot("bare"), restore("bare")));
        assert_eq!(s.unwrap().len(), 5);
        // restored to a snapshot taken after the cementation: still cemented
        let e = err(&format!("{compact}{cement}{}{}{cement}", snapshot("set"), restore("set")));
        assert!(e.contains("stage[5].kind") && e.contains("by stage 2"), "{e}");
        // a snapshot name reused: the restore goes back to the latest one of that name
        let e = err(&format!("{compact}{}{cement}{}{}{cement}", snapshot("s"), snapshot("s"), restore("s")));
        assert!(e.contains("stage[6].kind") && e.contains("by stage 3"), "{e}");
        let e = err(&format!("{compact}{}", restore("gone")));
        assert!(e.contains("no earlier snapshot stage named \"gone\" (snapshots so far: none)"), "{e}");
    }

    #[test]
    fn unloading_is_a_valid_order() {
        let s = parse("[[stage]]\nkind = \"compact\"\npressure = 2e6\n[[stage]]\nkind = \"compact\"\npressure = 1e6\n");
        assert_eq!(s.unwrap().len(), 2);
    }
}
