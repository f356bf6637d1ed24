//! Elastic moduli of a pack by strain probes (the scenes' `probe` stage), and the
//! uniform-strain prediction summed over the pack's own contact and bond network.
//!
//! **Conventions.** Stresses are compression positive, as [`Simulation::contact_stress`];
//! strains extension positive; shear strains engineering (`γ`, the tilt entry of the
//! displacement gradient). The stiffness `C` (Voigt order xx, yy, zz, yz, xz, xy; Pa) is in the
//! mechanics sign, `Δσ_mech = C Δε`, so a probe of strain `ε` in mode `j` gives the column
//! `C_·j = −Δσ/ε` of the stress measured here.
//!
//! **A probe** starts from a copy of the state at rest without viscous damping
//! ([`Simulation::quiet_copy`]: velocities zero, histories kept) and, for each mode and for
//! both signs of the strain:
//! * *affine* — the cell and every grain follow the strain, the grains otherwise fixed, over a
//!   few force calls that advance the shear springs, bond increments and sliding
//!   ([`Simulation::strain_affinely`]); the stress change is the unrelaxed response;
//! * *uniform strain* — the same response from the linearised contact and bond laws summed
//!   over the network ([`uniform_strain_stress_change`]): a check of the engine, which must
//!   agree with the affine response to the increment's nonlinearity;
//! * *relaxed* — from the affine state, damping back on, the cell held fixed, the grains move
//!   to equilibrium (unbalanced-force ratio below the probe's limit): the quasi-static moduli
//!   a wave measures at low frequency.
//!
//! The moduli are central differences of the two signs (which cancels the first-order
//! nonlinearity and any residual drift of the base state): `K = tr(C·(1,1,1,0,0,0))/9` from
//! the isotropic mode, `G` the Voigt isotropic average
//! `((C11+C22+C33) − (C12+C13+C23) + 3(C44+C55+C66))/15` of the axial and shear modes.
//! Velocities: `Vp = √((K + 4G/3)/ρ)`, `Vs = √(G/ρ)` with the dry bulk density
//! `ρ = Σ m / V` of the pack.

use crate::bonds::NO_BOND;
use crate::cell::VelocityGradient;
use crate::Simulation;
use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};
use std::ops::ControlFlow;

/// A probing strain mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StrainMode {
    /// `ε_xx = ε_yy = ε_zz = ε`
    Isotropic,
    /// `ε_kk = ε` on axis k (0, 1, 2 for x, y, z), the others held
    Axial(usize),
    /// simple shear through the triclinic cell, plane k in Voigt order (0: yz, 1: xz, 2: xy)
    Shear(usize),
}

impl StrainMode {
    /// Every mode: isotropic, three axial, three simple shears.
    pub const ALL: [StrainMode; 7] = [
        StrainMode::Isotropic,
        StrainMode::Axial(0),
        StrainMode::Axial(1),
        StrainMode::Axial(2),
        StrainMode::Shear(0),
        StrainMode::Shear(1),
        StrainMode::Shear(2),
    ];

    /// The displacement gradient of strain `strain`, as a [`VelocityGradient`] whose entries
    /// are strains (apply it for unit time).
    pub fn gradient(self, strain: f64) -> VelocityGradient {
        let mut g = VelocityGradient::ZERO;
        match self {
            StrainMode::Isotropic => g.diagonal = DVec3::splat(strain),
            StrainMode::Axial(k) => g.diagonal[k] = strain,
            StrainMode::Shear(k) => g.shear[k] = strain,
        }
        g
    }

    pub fn name(self) -> String {
        match self {
            StrainMode::Isotropic => "isotropic".into(),
            StrainMode::Axial(k) => format!("axial_{}", ["x", "y", "z"][k]),
            StrainMode::Shear(k) => format!("shear_{}", ["yz", "xz", "xy"][k]),
        }
    }
}

/// How a relaxed probe finds equilibrium.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RelaxSettings {
    /// unbalanced-force ratio below which the probed pack is at equilibrium
    pub unbalanced_force: f64,
    /// steps allowed per relaxation
    pub max_steps: u64,
    /// steps between equilibrium checks
    pub check_interval: u64,
}

/// What to probe.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProbeSettings {
    /// strain magnitude of each increment (both signs are applied)
    pub strain: f64,
    pub modes: Vec<StrainMode>,
    /// force calls over which an affine increment is applied
    pub affine_substeps: u32,
    /// `None`: affine and uniform-strain moduli only
    pub relax: Option<RelaxSettings>,
}

impl Default for ProbeSettings {
    fn default() -> Self {
        Self {
            strain: 1e-5,
            modes: StrainMode::ALL.to_vec(),
            affine_substeps: 10,
            relax: Some(RelaxSettings { unbalanced_force: 1e-5, max_steps: 200_000, check_interval: 100 }),
        }
    }
}

/// Bulk and shear moduli, Pa.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Moduli {
    pub bulk: f64,
    pub shear: f64,
}

/// One mode's stress response per unit strain (mechanics sign, Voigt order): central
/// differences of the two signs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModeResponse {
    pub mode: StrainMode,
    pub affine: [f64; 6],
    pub uniform_strain: [f64; 6],
    pub relaxed: Option<[f64; 6]>,
    /// steps of the two relaxations (+ε, −ε)
    pub relax_steps: [u64; 2],
    /// both relaxations reached the unbalanced-force limit
    pub converged: bool,
    /// the relaxed responses of +ε and −ε differ by this (relative, in the largest component):
    /// sliding contacts and nonlinearity
    pub sign_asymmetry: f64,
    /// bonds that broke in the probes of this mode (the pack is restored afterwards)
    pub bonds_broken: usize,
}

/// A probe's result.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProbeResult {
    pub strain: f64,
    pub modes: Vec<ModeResponse>,
    pub affine: Moduli,
    pub uniform_strain: Moduli,
    pub relaxed: Option<Moduli>,
    /// the affine bulk modulus at a quarter of the strain over that at the strain, minus 1: the
    /// increment's nonlinearity
    pub linearity: f64,
    /// dry bulk density Σm/V, kg/m³
    pub density: f64,
    /// the probed (base) state's stress, Pa, compression positive, and its pressure
    pub stress: [[f64; 3]; 3],
    pub pressure: f64,
    /// steps the base took to come to rest at the fixed cell
    pub base_relax_steps: u64,
    /// it reached the unbalanced-force limit (false: max_steps ran out first)
    pub base_converged: bool,
    /// bonds that broke while the base came to rest (none in a stable, equilibrated state)
    pub bonds_broken_at_rest: usize,
}

/// `Vp, Vs` (m/s) of moduli `m` at density `rho`.
pub fn velocities(m: Moduli, rho: f64) -> (f64, f64) {
    (((m.bulk + 4.0 / 3.0 * m.shear) / rho).sqrt(), (m.shear / rho).sqrt())
}

/// Voigt vector of the symmetric part of `s`: xx, yy, zz, yz, xz, xy.
fn voigt(s: &DMat3) -> [f64; 6] {
    let e = |i: usize, j: usize| s.col(j)[i];
    [e(0, 0), e(1, 1), e(2, 2), 0.5 * (e(1, 2) + e(2, 1)), 0.5 * (e(0, 2) + e(2, 0)), 0.5 * (e(0, 1) + e(1, 0))]
}

/// Column of `C` (mechanics sign) from the stress changes of `+ε` and `−ε`.
fn column(plus: &DMat3, minus: &DMat3, strain: f64) -> [f64; 6] {
    let (p, m) = (voigt(plus), voigt(minus));
    std::array::from_fn(|k| -(p[k] - m[k]) / (2.0 * strain))
}

/// `K` and `G` from the columns of the probed modes (see the module doc).
pub fn moduli_from_columns(columns: &[(StrainMode, [f64; 6])]) -> Moduli {
    let find = |m: StrainMode| columns.iter().find(|c| c.0 == m).map(|c| c.1);
    let axial: Vec<[f64; 6]> = (0..3).filter_map(|k| find(StrainMode::Axial(k))).collect();
    let shear: Vec<f64> = (0..3).filter_map(|k| find(StrainMode::Shear(k)).map(|c| c[3 + k])).collect();
    let (mut diag, mut off) = (None, None);
    if axial.len() == 3 {
        let a: f64 = (0..3).map(|i| axial[i][i]).sum();
        let b: f64 = [(0, 1), (0, 2), (1, 2)].iter().map(|&(i, j)| 0.5 * (axial[j][i] + axial[i][j])).sum();
        diag = Some(a);
        off = Some(b);
    }
    let bulk = match (find(StrainMode::Isotropic), diag, off) {
        (Some(c), _, _) => (c[0] + c[1] + c[2]) / 9.0,
        (None, Some(a), Some(b)) => (a + 2.0 * b) / 9.0,
        _ => f64::NAN,
    };
    let s = (shear.len() == 3).then(|| shear.iter().sum::<f64>());
    let shear = match (diag, off, s) {
        (Some(a), Some(b), Some(s)) => (a - b + 3.0 * s) / 15.0,
        (None, None, Some(s)) => s / 3.0,
        (Some(a), Some(b), None) => (a - b) / 6.0,
        _ => f64::NAN,
    };
    Moduli { bulk, shear }
}

/// The stress change (compression positive, Pa) of the affine displacement gradient
/// `gradient` predicted by linearising every contact and bond of `base` (a state at rest, as
/// [`Simulation::quiet_copy`] gives) about its current state — the uniform-strain
/// (Digby/Walton-type) sum over the pack's own network, with the engine's stiffnesses:
///
/// `Δσ = (1/V) Σ_c (Δf_c ⊗ d_c + f_c ⊗ Δd_c) − σ tr(e)`, `Δd = e d`, `Δr = n·Δd`,
/// `Δn = (Δd − n Δr)/r`, `Δf = ΔF_n n + F_n Δn + Δf_t`, with
/// * Hertz–Mindlin, sticking: `ΔF_n = −2E*a Δr`, `Δf_t = −k_t Δξ − ξ Δk_t`, `k_t = 8G*a`,
///   `Δk_t = −k_t Δr/(2δ)`, `Δξ = (Δd − nΔr) − n(ξ·Δn)` (the history kept in the tangent plane);
/// * Hertz–Mindlin at the Coulomb cap and loaded further (`Δ(k_t|ξ|) > μΔF_n`): the force
///   stays on the cone, `Δf_t = μΔF_n t̂ − k_t (I − t̂t̂) Δξ`, `t̂ = f_t/|f_t|`;
/// * bonds: `ΔF_n = −k_n Δr`, `Δf_t = −k_s (Δd − nΔr) − n(f_t·Δn)` (their stiffnesses, the
///   tangential force turned with the pair); twisting and bending take no part (no grain spins
///   under an affine strain).
///
/// The prestress terms (`F_n Δn`, `f ⊗ Δd`, `σ tr e`, `ξ Δk_t`) are of order δ/R of the
/// stiffness terms; they are kept so that the sum is the exact linearisation of what the
/// engine computes.
pub fn uniform_strain_stress_change(base: &Simulation, gradient: &VelocityGradient) -> DMat3 {
    let p = &base.particles;
    let nl = &base.neighbors;
    let records = base.pair_records();
    let law = base.law;
    let mut sum = DMat3::ZERO;
    let outer = |a: DVec3, b: DVec3| DMat3::from_cols(a * b.x, a * b.y, a * b.z);
    for (k, o) in records[..nl.pairs()].iter().enumerate() {
        if !o.touching() {
            continue;
        }
        let (i, j) = (nl.owner[k] as usize, nl.partner[k] as usize);
        let d = base.cell.minimum_image(p.position[i] - p.position[j]);
        let r = d.length();
        let n = d / r;
        let dd = gradient.apply(d);
        let dr = n.dot(dd);
        let dn = (dd - n * dr) / r;
        let f = o.force_on_i;
        let f_n = f.dot(n);
        let f_t = f - f_n * n;
        let b = nl.bond.get(k).copied().unwrap_or(NO_BOND);
        let df = if b != NO_BOND {
            let s = base.bonds.stiffness_of(b as usize);
            let d_fn = -s.normal * dr;
            let d_t = dd - n * dr;
            // cracked cement at its Coulomb cap and loading further slides, as a Hertz contact
            let cap = match base.bonds.cements[base.bonds.geometry[b as usize].cement as usize].after_failure {
                crate::bonds::AfterFailure::Confined { friction } if base.bonds.is_cracked(b as usize) => {
                    Some(friction)
                }
                _ => None,
            };
            let sliding = cap.filter(|mu| {
                let spring = base.bonds.state.get(b as usize).shear_force.length();
                let elastic = f_n; // at rest: no damping
                spring >= mu * elastic * (1.0 - 1e-9)
                    && spring > 0.0
                    && -s.shear * f_t.dot(d_t) / f_t.length().max(f64::MIN_POSITIVE) > mu * d_fn
            });
            let d_ft = match sliding {
                Some(mu) => {
                    let t = f_t / f_t.length();
                    mu * d_fn * t - s.shear * (d_t - t * t.dot(d_t)) - n * f_t.dot(dn)
                }
                None => -s.shear * d_t - n * f_t.dot(dn),
            };
            d_fn * n + f_n * dn + d_ft
        } else {
            let (ri, rj) = (p.radius[i], p.radius[j]);
            let delta = ri + rj - r;
            let a = (ri * rj / (ri + rj) * delta).sqrt();
            let kn = 2.0 * law.e_eff * a;
            let kt = crate::contact::mindlin::stiffness(law.g_eff, a);
            let xi = nl.history[k];
            let d_fn = -kn * dr;
            let d_xi = (dd - n * dr) - n * xi.dot(dn);
            let d_kt = -kt * dr / (2.0 * delta);
            let cap = law.friction * f_n.abs();
            let at_cap = kt * xi.length() >= cap * (1.0 - 1e-9) && xi.length() > 0.0;
            let loading = at_cap && {
                let xi_hat = xi / xi.length();
                d_kt * xi.length() + kt * xi_hat.dot(d_xi) > law.friction * d_fn
            };
            let d_ft = if loading {
                let t = f_t / f_t.length();
                law.friction * d_fn * t - kt * (d_xi - t * t.dot(d_xi))
            } else {
                -kt * d_xi - d_kt * xi
            };
            d_fn * n + f_n * dn + d_ft
        };
        sum += outer(df, d) + outer(f, dd);
    }
    let v = base.cell.volume();
    let stress = base.contact_stress();
    let trace = gradient.diagonal.x + gradient.diagonal.y + gradient.diagonal.z;
    sum * (1.0 / v) - stress * trace
}

/// The pack's bulk stiffness `K = −Δp/ε_v`, Pa, by the uniform-strain sum
/// ([`uniform_strain_stress_change`]) for an isotropic compression of 1e-6, about the pair
/// forces of the last recorded step: cheap (one pass over the pairs, no copy of the state)
/// and an upper bound of the relaxed bulk modulus, affine motion being the stiffest — what
/// a servo's gain must be judged against. 0 for a pack without contacts or bonds.
pub fn uniform_strain_bulk_modulus(sim: &Simulation) -> f64 {
    const STRAIN: f64 = -1e-6;
    let ds = uniform_strain_stress_change(sim, &StrainMode::Isotropic.gradient(STRAIN));
    -(ds.col(0).x + ds.col(1).y + ds.col(2).z) / (9.0 * STRAIN)
}

/// The dry bulk density of the pack, Σm/V, kg/m³.
pub fn bulk_density(sim: &Simulation) -> f64 {
    sim.particles.mass.iter().sum::<f64>() / sim.cell.volume()
}

/// Relax `sim` at a fixed cell until its unbalanced-force ratio is below the limit; returns
/// the steps taken and whether it got there.
fn relax(
    sim: &mut Simulation,
    settings: &RelaxSettings,
    go_on: &mut dyn FnMut() -> ControlFlow<()>,
) -> Result<(u64, bool), ProbeError> {
    let start = sim.step_count;
    let every = settings.check_interval.max(1);
    loop {
        if go_on().is_break() {
            return Err(ProbeError::Stopped);
        }
        for k in 0..every {
            if k + 1 == every {
                sim.step_recorded();
            } else {
                sim.step();
            }
        }
        sim.check_finite()?;
        let m = sim.measures();
        let steps = sim.step_count - start;
        if m.unbalanced_force_ratio < settings.unbalanced_force {
            return Ok((steps, true));
        }
        if steps >= settings.max_steps {
            return Ok((steps, false));
        }
    }
}

/// Why a probe gave no result.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProbeError {
    /// bad settings, or the probed pack went unstable (the diagnosis)
    #[error("{0}")]
    Failed(String),
    /// the caller's `progress` asked to stop
    #[error("stopped by the caller")]
    Stopped,
}

impl From<String> for ProbeError {
    fn from(e: String) -> Self {
        ProbeError::Failed(e)
    }
}

/// Probe `state` (left untouched): see the module doc. `progress(done, total)` is called
/// after each of the `total` increments and at every equilibrium check of a relaxation
/// (`done` the increments finished); returning `ControlFlow::Break` stops the probe
/// ([`ProbeError::Stopped`]).
pub fn probe(
    state: &Simulation,
    settings: &ProbeSettings,
    progress: &mut dyn FnMut(usize, usize) -> ControlFlow<()>,
) -> Result<ProbeResult, ProbeError> {
    if !(settings.strain.is_finite() && settings.strain > 0.0 && settings.strain < 0.01) {
        return Err(format!("probe strain {} outside 0 < ε < 0.01", settings.strain).into());
    }
    // the base: the state at rest; with relaxation, first relaxed at the fixed cell to the
    // probe's equilibrium limit (a stage's equilibrium is usually looser than a probe needs)
    let mut base = state.quiet_copy();
    let bonds_before = base.bonds.broken.len();
    let mut base_relax_steps = 0;
    let mut base_converged = true;
    let mut bonds_broken_at_rest = 0;
    let total = settings.modes.len() * 2;
    if let Some(r) = &settings.relax {
        base.restore_damping(state);
        let (n, ok) = relax(&mut base, r, &mut || progress(0, total))?;
        base_converged = ok;
        bonds_broken_at_rest = base.bonds.broken.len() - bonds_before;
        base_relax_steps = n;
        base = base.quiet_copy();
    }
    let stress0 = base.contact_stress();
    let bonds0 = base.bonds.broken.len();
    let mut done = 0;
    let mut modes = Vec::new();
    for &mode in &settings.modes {
        let mut affine = [DMat3::ZERO; 2];
        let mut uniform = [DMat3::ZERO; 2];
        let mut relaxed = [DMat3::ZERO; 2];
        let mut steps = [0u64; 2];
        let mut converged = true;
        let mut broken = 0;
        for (s, sign) in [1.0, -1.0].into_iter().enumerate() {
            let g = mode.gradient(sign * settings.strain);
            uniform[s] = uniform_strain_stress_change(&base, &g);
            let mut strained = base.clone();
            strained.strain_affinely(&g, settings.affine_substeps)?;
            affine[s] = strained.contact_stress() - stress0;
            if let Some(r) = &settings.relax {
                strained.restore_damping(state);
                let (n, ok) = relax(&mut strained, r, &mut || progress(done, total))?;
                steps[s] = n;
                converged &= ok;
                relaxed[s] = strained.contact_stress() - stress0;
            }
            broken += strained.bonds.broken.len() - bonds0;
            done += 1;
            if progress(done, total).is_break() {
                return Err(ProbeError::Stopped);
            }
        }
        let strain = settings.strain;
        let relaxed_column = settings.relax.map(|_| column(&relaxed[0], &relaxed[1], strain));
        let sign_asymmetry = if settings.relax.is_some() {
            let (p, m) = (voigt(&relaxed[0]), voigt(&relaxed[1]));
            let big = p.iter().chain(&m).fold(0.0f64, |a, x| a.max(x.abs()));
            (0..6).map(|k| (p[k] + m[k]).abs()).fold(0.0, f64::max) / big.max(f64::MIN_POSITIVE)
        } else {
            0.0
        };
        modes.push(ModeResponse {
            mode,
            affine: column(&affine[0], &affine[1], strain),
            uniform_strain: column(&uniform[0], &uniform[1], strain),
            relaxed: relaxed_column,
            relax_steps: steps,
            converged,
            sign_asymmetry,
            bonds_broken: broken,
        });
    }
    let pick = |f: &dyn Fn(&ModeResponse) -> Option<[f64; 6]>| -> Option<Moduli> {
        let cols: Option<Vec<(StrainMode, [f64; 6])>> = modes.iter().map(|m| f(m).map(|c| (m.mode, c))).collect();
        cols.map(|c| moduli_from_columns(&c))
    };
    let affine = pick(&|m| Some(m.affine)).expect("always");
    let uniform_strain = pick(&|m| Some(m.uniform_strain)).expect("always");
    let relaxed = pick(&|m| m.relaxed);
    // the increment's nonlinearity: the affine isotropic response at a quarter of the strain
    let quarter = settings.strain / 4.0;
    let iso = |e: f64| -> Result<f64, ProbeError> {
        let mut s = base.clone();
        s.strain_affinely(&StrainMode::Isotropic.gradient(e), settings.affine_substeps)?;
        let d = s.contact_stress() - stress0;
        Ok((d.x_axis.x + d.y_axis.y + d.z_axis.z) / 3.0)
    };
    let k_quarter = -(iso(quarter)? - iso(-quarter)?) / (2.0 * quarter) / 3.0;
    let k_full = -(iso(settings.strain)? - iso(-settings.strain)?) / (2.0 * settings.strain) / 3.0;
    Ok(ProbeResult {
        strain: settings.strain,
        modes,
        affine,
        uniform_strain,
        relaxed,
        linearity: k_quarter / k_full - 1.0,
        density: bulk_density(state),
        stress: crate::measures::mat_to_array(stress0),
        pressure: (stress0.x_axis.x + stress0.y_axis.y + stress0.z_axis.z) / 3.0,
        base_relax_steps,
        base_converged,
        bonds_broken_at_rest,
    })
}
