//! Cementation: cement deposited at the contacts (and across the narrow gaps) of a pack turns
//! them into bonds whose properties come from the contact laws.
//!
//! **Where the cement goes.** A volume `V = f · V_pore` (a fraction `f` of the current pore
//! volume) is shared among the bonds by a distribution rule — `equal_volume` (every bond the
//! same volume; the contact-cement scheme of Dvorkin, Nur & Yin 1994, Mech. Mater. 18, 351,
//! which on identical spheres in point contact gives their `α = b/R = 2[(φ0−φ)/(3C(1−φ0))]^¼`
//! exactly) or `equal_ratio` (every bond the same `b/R_eq`, the ratio solved so that the volumes
//! add up to `V`). A bond's cement fills the gap between the two grains out to the cement
//! radius `b` — the pendular ring of the contact-law geometry, with the equivalent radius
//! `R_eq = 2R1R2/(R1+R2)` of unequal grains:
//!
//! * point contact `V(b) = π b⁴ / (2 R_eq)` (gap `2h = r²/R_eq`);
//! * separated grains, minimum half-gap `h0`: `V(b) = 2π h0 b² + π b⁴/(2 R_eq)`;
//! * precompacted (direct contact of Hertz radius `a = √(R* δ)`): `V(b) = 4π ∫_a^b r h_H(r) dr`
//!   with the Hertz gap `h_H` of the paper's eqn 5 (Gauss–Legendre, 48 nodes),
//!
//! and `b` solves `V(b) = V_bond` (bisection to 1e-12 relative): the deposited volumes add up
//! to the requested one exactly, up to that tolerance (the report shows both).
//!
//! **Which pairs** ([`GapBonds`]). Every contact (overlap > 0) and — by default
//! (`Bridged`) — every near-contact whose surface gap `g`
//! a liquid bridge of the bond's volume spans before it cures: `g ≤ V_bond^{1/3}`, the rupture
//! distance of a pendular bridge of zero contact angle (Lian, Thornton & Adams 1993, J. Colloid
//! Interface Sci. 161, 138), and no wider than the contact laws' thin-layer range `h0 ≤ 0.1
//! R_eq`. With equal volumes the bridge distance and the number of bonds depend on each other:
//! iterated to a fixed point. With `GapBonds::None` only the contacts are cemented (the
//! contact-cement scheme's own assumption: cement at the grain contacts). Contacts whose
//! Hertz radius is below 1% of `b` (the tables' range) are cemented as point contacts; gaps
//! below 1e-6 R_eq likewise.
//!
//! **Properties.** Each bond's stiffnesses and tractions per unit load come from the contact
//! laws at the chosen fidelity (exact, table, fit, punch), evaluated once at formation; the
//! bond law is [`crate::contact::bond`]. The time step is lowered to
//! [`BONDED_STEP_FRACTION`] of the bonded network's critical step
//! ([`bonded_network_critical_step`]) when that is below it.

use crate::bonds::{BondGeometry, Cement, NewBond};
use crate::contact::bond::BondStiffness;
use crate::contact::{damping, hertz};
use crate::neighbor::NeighborList;
use crate::pair_state::CarriedHistory;
use crate::simulation::Simulation;
use contact_laws::fidelity::BondModel;
use contact_laws::geometry::{hertz_gap, Geometry};
use contact_laws::kernel::Mode;
use contact_laws::properties::{equivalent_radius, BondGeometry as LawGeometry};
use contact_laws::yield_check::{cement_points, YieldCriterion};
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// How the cement volume is shared among the bonds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Distribution {
    EqualVolume,
    EqualRatio,
}

/// Which near-contacts (grains apart) the cement bonds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GapBonds {
    /// every gap a pendular bridge of the bond's volume spans (Lian, Thornton & Adams 1993)
    #[default]
    Bridged,
    /// none: only the touching contacts are cemented
    None,
}

impl GapBonds {
    pub const ALL: [GapBonds; 2] = [GapBonds::Bridged, GapBonds::None];

    /// The name in scene files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            GapBonds::Bridged => "bridged",
            GapBonds::None => "none",
        }
    }
}

impl std::str::FromStr for GapBonds {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        GapBonds::ALL
            .into_iter()
            .find(|g| g.name() == s)
            .ok_or_else(|| format!("unknown gap rule {s:?}: valid are \"bridged\", \"none\""))
    }
}

/// A cementation: the cement and how much of it.
pub struct CementSpec<'m> {
    pub name: String,
    pub criterion: YieldCriterion,
    /// fraction of the current pore volume, (0, 1]
    pub volume_fraction: f64,
    pub distribution: Distribution,
    /// which near-contacts become bonds
    pub gaps: GapBonds,
    /// bond properties at the chosen fidelity (holds the grain and cement moduli)
    pub model: &'m BondModel<'m>,
    /// restitution coefficient of the bonds' viscous damping, (0, 1]
    pub restitution: f64,
    /// what a bond becomes when its cement yields
    pub after_failure: crate::bonds::AfterFailure,
    /// not used for bonds any more (their step is [`BONDED_STEP_FRACTION`] of the network's
    /// critical step); kept for callers that set it
    pub time_step_safety: f64,
}

/// What a cementation did.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CementReport {
    pub bonds_formed: usize,
    /// bonds on contacts with a direct (Hertz) contact
    pub precompacted_bonds: usize,
    /// bonds on contacts treated as point contacts (Hertz radius below 1% of b)
    pub point_contact_bonds: usize,
    /// bonds across a gap
    pub gap_bonds: usize,
    /// contacts at the moment of cementation
    pub contacts: usize,
    /// mean a/R_eq over the bonds with a direct contact
    pub mean_contact_radius_ratio: f64,
    /// mean b/R_eq
    pub mean_cement_radius_ratio: f64,
    /// mean h0/R_eq over the gap bonds
    pub mean_gap_ratio: f64,
    /// largest surface gap a bridge spans, m
    pub bridge_distance: f64,
    /// m³
    pub pore_volume: f64,
    pub cement_volume_requested: f64,
    pub cement_volume_deposited: f64,
    /// porosity of the grains alone, and with the cement filling its share of the pores
    pub porosity: f64,
    pub porosity_with_cement: f64,
    pub formation_seconds: f64,
    pub time_step_before: f64,
    pub time_step_after: f64,
    /// the smallest one-pair estimate `2√(m*/k)` over the new bonds, s (for comparison)
    #[serde(default)]
    pub pair_critical_step: f64,
    /// the bonded network's critical step ([`bonded_network_critical_step`]), s
    #[serde(default)]
    pub network_critical_step: f64,
    pub warnings: Vec<String>,
}

#[derive(Debug, thiserror::Error)]
pub enum CementError {
    #[error("cementation: {0}")]
    Invalid(String),
    #[error("cementation: the bond between grains {ids:?} ({geometry}) could not be evaluated: {reason}")]
    Bond { ids: [u64; 2], geometry: String, reason: String },
}

/// A candidate pair: indices, surface gap (negative: overlap), equivalent radius.
#[derive(Clone, Copy, Debug)]
struct Candidate {
    i: usize,
    j: usize,
    gap: f64,
    r_eq: f64,
}

/// Volume of a bond's cement out to `b` (m³).
pub fn ring_volume(geometry: Geometry, r_eq: f64, b: f64) -> f64 {
    match geometry {
        Geometry::PointContact => PI * b.powi(4) / (2.0 * r_eq),
        Geometry::Separated { half_gap } => 2.0 * PI * half_gap * b * b + PI * b.powi(4) / (2.0 * r_eq),
        Geometry::Precompacted { contact_radius: a } => {
            if b <= a {
                return 0.0;
            }
            let rule = gauss_legendre_48();
            let (mid, half) = (0.5 * (a + b), 0.5 * (b - a));
            4.0 * PI
                * half
                * rule
                    .iter()
                    .map(|(x, w)| {
                        let r = mid + half * x;
                        w * r * hertz_gap(r_eq, a, r)
                    })
                    .sum::<f64>()
        }
    }
}

fn gauss_legendre_48() -> &'static [(f64, f64)] {
    static RULE: std::sync::OnceLock<Vec<(f64, f64)>> = std::sync::OnceLock::new();
    RULE.get_or_init(|| {
        let r = contact_laws::quadrature::gauss_legendre(48);
        r.nodes.into_iter().zip(r.weights).collect()
    })
}

/// `dV/db = 2π b · (gap at b)`, m².
fn ring_volume_slope(geometry: Geometry, r_eq: f64, b: f64) -> f64 {
    2.0 * PI * b * 2.0 * geometry.cement_half_thickness(r_eq, b)
}

/// The cement radius `b` whose ring holds `volume` (safeguarded Newton on `V(b) = volume`,
/// `dV/db = 2πb·2h(b)`, inside a bisection bracket; to 1e-12 relative), `None` beyond `0.9 R_eq`.
pub fn cement_radius_for(geometry: Geometry, r_eq: f64, volume: f64) -> Option<f64> {
    let (mut lo, mut hi) = (geometry.contact_radius(), 0.9 * r_eq);
    if ring_volume(geometry, r_eq, hi) < volume {
        return None;
    }
    // the point-contact ring as a first guess
    let mut b = (2.0 * r_eq * volume / PI).powf(0.25).clamp(lo, hi);
    for _ in 0..100 {
        let f = ring_volume(geometry, r_eq, b) - volume;
        if f < 0.0 {
            lo = b;
        } else {
            hi = b;
        }
        let slope = ring_volume_slope(geometry, r_eq, b);
        let newton = b - f / slope;
        let next = if slope > 0.0 && newton > lo && newton < hi { newton } else { 0.5 * (lo + hi) };
        if (next - b).abs() <= 1e-12 * b || hi - lo <= 1e-12 * hi {
            return Some(next);
        }
        b = next;
    }
    Some(b)
}

/// The law's geometry of a pair whose gap is `gap` (negative: overlap) with cement radius
/// `b`: precompacted with the Hertz radius, or point contact, or separated.
fn law_geometry(c: &Candidate, r_star: f64, b: Option<f64>) -> Geometry {
    if c.gap < 0.0 {
        let a = (r_star * -c.gap).sqrt();
        match b {
            Some(b) if a >= contact_laws::table::A_OVER_B_RANGE.0 * b => Geometry::Precompacted { contact_radius: a },
            None => Geometry::Precompacted { contact_radius: a },
            _ => Geometry::PointContact,
        }
    } else if c.gap / 2.0 < contact_laws::table::GAP_OVER_R_RANGE.0 * c.r_eq {
        Geometry::PointContact
    } else {
        Geometry::Separated { half_gap: c.gap / 2.0 }
    }
}

fn describe(g: &Geometry, r_eq: f64, b: f64) -> String {
    match g {
        Geometry::PointContact => format!("point contact, b/R = {:.4}", b / r_eq),
        Geometry::Precompacted { contact_radius } => {
            format!("precompacted, a/R = {:.4}, b/R = {:.4}", contact_radius / r_eq, b / r_eq)
        }
        Geometry::Separated { half_gap } => format!("separated, h0/R = {:.3e}, b/R = {:.4}", half_gap / r_eq, b / r_eq),
    }
}

/// Fraction of [`bonded_network_critical_step`] the time step is kept below. The bound is an
/// upper bound of the highest undamped frequency (Gershgorin), shortened by the damping
/// ([`damped_step_factor`]); 0.7 leaves a margin (the damped estimate came out 12% above the
/// measured limit), without the scene's Rayleigh safety factor (0.15) on top. Measured: a
/// 300-grain glass/epoxy pack at 20 MPa with the per-pair rule used before
/// (`0.15 × 2√(m*/k)`, 1.36e-8 s) was unstable at rest — round-off grew to breaking bonds in
/// ~1000 steps — and stable at 1.22e-8 s; this rule gives 0.99e-8 s.
pub const BONDED_STEP_FRACTION: f64 = 0.7;

/// The critical time step `2/√λ_max` of velocity Verlet for the bonded network of `sim`, with
/// `λ_max` bounded by Gershgorin's theorem on the mass-normalised stiffness matrix of the
/// bonds' springs: a bond couples the translations of its grains (normal spring, vector
/// `(1/√m_i, −1/√m_j)`), translations and rotations (shear spring acting at the contact point,
/// `(1/√m_i, −1/√m_j, c_i/√I_i, c_j/√I_j)`, `c = R − δ/2` the lever arms), and rotations
/// (twisting and bending, `(1/√I_i, −1/√I_j)`); each spring `k w wᵀ` adds `k |w_r| Σ|w|` to the
/// row sum of every degree of freedom `r` it moves, and a row takes the largest of a bond's
/// springs. `λ_max ≤ max_r Σ_bonds`. The shear–rotation coupling and the number of bonds at a
/// grain make this several times smaller than one pair's `2√(m*/k)`. s (∞ without bonds).
pub fn bonded_network_critical_step(sim: &Simulation) -> f64 {
    let p = &sim.particles;
    let index: std::collections::HashMap<u64, usize> = p.id.iter().enumerate().map(|(i, id)| (*id, i)).collect();
    let n = p.len();
    let (mut translation, mut rotation) = (vec![0.0f64; n], vec![0.0f64; n]);
    let b = &sim.bonds;
    for k in 0..b.len() {
        if !b.alive[k] {
            continue;
        }
        let (Some(&i), Some(&j)) = (index.get(&b.key[k].lo), index.get(&b.key[k].hi)) else { continue };
        let s = b.stiffness_of(k);
        let d = sim.cell.minimum_image(p.position[i] - p.position[j]).length();
        let delta = p.radius[i] + p.radius[j] - d;
        let (ci, cj) = ((p.radius[i] - 0.5 * delta).max(0.0), (p.radius[j] - 0.5 * delta).max(0.0));
        let (ti, tj) = (p.inv_mass[i].sqrt(), p.inv_mass[j].sqrt());
        let (ri, rj) = (p.inv_inertia[i].sqrt(), p.inv_inertia[j].sqrt());
        let shear_sum = ti + tj + ci * ri + cj * rj;
        let rot_sum = ri + rj;
        translation[i] += (s.normal * ti * (ti + tj)).max(s.shear * ti * shear_sum);
        translation[j] += (s.normal * tj * (ti + tj)).max(s.shear * tj * shear_sum);
        let turn = s.twisting.max(s.bending);
        rotation[i] += (s.shear * ci * ri * shear_sum).max(turn * ri * rot_sum);
        rotation[j] += (s.shear * cj * rj * shear_sum).max(turn * rj * rot_sum);
    }
    let lambda = translation.iter().chain(&rotation).cloned().fold(0.0f64, f64::max);
    if lambda > 0.0 {
        2.0 / lambda.sqrt()
    } else {
        f64::INFINITY
    }
}

/// How damping shortens the critical step of velocity Verlet: viscous damping of ratio ζ
/// (from the restitution e: `ζ = −ln e/√(π² + ln² e)`) evaluated with the half-step velocity
/// moves the limit from `ωdt < 2` to `ωdt < 2(√(1+ζ²) − ζ)`; Cundall's local damping α makes
/// the restoring force up to `(1+α)` times the elastic one while a grain moves away from
/// equilibrium, so frequencies up to `√(1+α)` higher. Factor `(√(1+ζ²) − ζ)/√(1+α)` (0.62 for
/// e = 0.5, α = 0.7). Measured on the 300-grain pack of [`BONDED_STEP_FRACTION`]: the damped
/// network estimate 1.42e-8 s against a bisected limit between 1.22e-8 and 1.29e-8 s.
pub fn damped_step_factor(restitution: f64, local_damping: f64) -> f64 {
    let l = restitution.clamp(1e-12, 1.0).ln();
    let zeta = -l / (std::f64::consts::PI.powi(2) + l * l).sqrt();
    ((1.0 + zeta * zeta).sqrt() - zeta) / (1.0 + local_damping.max(0.0)).sqrt()
}

/// The smallest critical time step of a bond between grains `i` and `j` alone: `2√(m*/k)` for
/// the normal and shear springs, `2√(I*/k)` for twisting and bending, s (a pair's estimate:
/// the network's is [`bonded_network_critical_step`]).
pub fn critical_time_step(sim: &Simulation, i: usize, j: usize, k: &BondStiffness) -> f64 {
    let p = &sim.particles;
    let (mi, mj) = (p.mass[i], p.mass[j]);
    let m_eff = mi * mj / (mi + mj);
    let (ii, ij) = (1.0 / p.inv_inertia[i], 1.0 / p.inv_inertia[j]);
    let i_eff = ii * ij / (ii + ij);
    (2.0 * (m_eff / k.normal).sqrt())
        .min(2.0 * (m_eff / k.shear).sqrt())
        .min(2.0 * (i_eff / k.twisting).sqrt())
        .min(2.0 * (i_eff / k.bending).sqrt())
}

/// The bond between grains `i` and `j` (indices) of `sim` with the contact-law `geometry`
/// and its `props`: stiffnesses (the contact stiffness of each mode), viscous damping from
/// `restitution`, the direct contact's Hertz–Mindlin force now as preload (from `history`,
/// the pack's id-keyed shear histories), the yield points, and the cement volume.
#[allow(clippy::too_many_arguments)]
pub fn form_bond(
    sim: &Simulation,
    history: &CarriedHistory,
    i: usize,
    j: usize,
    geometry: &LawGeometry,
    props: &contact_laws::properties::BondProperties,
    restitution: f64,
    cement: u16,
) -> NewBond {
    let p = &sim.particles;
    let law = sim.law;
    let d = sim.cell.minimum_image(p.position[i] - p.position[j]);
    let gap = d.length() - p.radius[i] - p.radius[j];
    let r_eq = equivalent_radius(p.radius[i], p.radius[j]);
    let r_star = p.radius[i] * p.radius[j] / (p.radius[i] + p.radius[j]);
    let k = BondStiffness {
        normal: props.mode(Mode::Normal).contact_stiffness,
        shear: props.mode(Mode::Shear).contact_stiffness,
        twisting: props.mode(Mode::Torsion).contact_stiffness,
        bending: props.mode(Mode::Bending).contact_stiffness,
    };
    let m_eff = p.mass[i] * p.mass[j] / (p.mass[i] + p.mass[j]);
    let beta = damping::beta(restitution);
    let (preload, preload_shear, energy) = if gap < 0.0 {
        let delta = -gap;
        let a = (r_star * delta).sqrt();
        let xi = history.get(p.id[i], p.id[j]);
        let kt = 8.0 * law.g_eff * a;
        (
            hertz::force(law.e_eff, r_star, delta),
            -kt * xi,
            hertz::energy(law.e_eff, r_star, delta) + 0.5 * kt * xi.length_squared(),
        )
    } else {
        (0.0, DVec3::ZERO, 0.0)
    };
    NewBond {
        ids: [p.id[i], p.id[j]],
        stiffness: k,
        damping: [-2.0 * beta * (k.normal * m_eff).sqrt(), -2.0 * beta * (k.shear * m_eff).sqrt()],
        preload,
        preload_shear,
        separation: d,
        points: cement_points(props, geometry.geometry.contact_radius() > 0.0),
        geometry: BondGeometry {
            contact_radius: geometry.geometry.contact_radius(),
            cement_radius: geometry.cement_radius,
            gap: if let Geometry::Separated { half_gap } = geometry.geometry { half_gap } else { 0.0 },
            equivalent_radius: r_eq,
            cement_volume: ring_volume(geometry.geometry, r_eq, geometry.cement_radius),
            formed_energy: energy,
            formed_step: sim.step_count,
            cement,
            inner_load_fraction: props.normal.inner_load_fraction,
            contact_edge_traction: props.normal.tractions.contact_edge_outer,
        },
    }
}

/// Deposit cement on `sim`'s pack and form its bonds.
pub fn cement(sim: &mut Simulation, spec: &CementSpec) -> Result<CementReport, CementError> {
    let started = std::time::Instant::now();
    if !(spec.volume_fraction > 0.0 && spec.volume_fraction <= 1.0) {
        return Err(CementError::Invalid(format!("volume fraction {} outside (0, 1]", spec.volume_fraction)));
    }
    let p = &sim.particles;
    let solid: f64 = p.radius.iter().map(|r| 4.0 / 3.0 * PI * r.powi(3)).sum();
    let cell_volume = sim.cell.volume();
    let pore = cell_volume - solid;
    let total = spec.volume_fraction * pore;
    let r_max = p.radius.iter().cloned().fold(0.0, f64::max);
    // candidates within the widest gap any bridge could span (the bridge distance with the
    // contacts alone, capped by the thin-layer range)
    let nl = &sim.neighbors;
    let contacts = (0..nl.pairs())
        .filter(|&k| {
            let (i, j) = (nl.owner[k] as usize, nl.partner[k] as usize);
            sim.cell.minimum_image(p.position[i] - p.position[j]).length() < p.radius[i] + p.radius[j]
        })
        .count();
    if contacts == 0 {
        return Err(CementError::Invalid(
            "the pack has no contacts: cement a compacted pack (put a compact stage before the cement stage)".into(),
        ));
    }
    let widest = (total / contacts as f64).cbrt().min(0.2 * 2.0 * r_max);
    let mut wide = NeighborList::new(widest);
    wide.build(&sim.cell, &p.position, &p.radius, &p.id, &CarriedHistory::default(), &[]);
    let all: Vec<Candidate> = (0..wide.pairs())
        .map(|k| {
            let (i, j) = (wide.owner[k] as usize, wide.partner[k] as usize);
            let d = sim.cell.minimum_image(p.position[i] - p.position[j]);
            Candidate {
                i,
                j,
                gap: d.length() - p.radius[i] - p.radius[j],
                r_eq: equivalent_radius(p.radius[i], p.radius[j]),
            }
        })
        .collect();
    // the bonds: contacts, and gaps a bridge of the bond's volume spans (fixed point)
    let bridged = spec.gaps == GapBonds::Bridged;
    let spans =
        |c: &Candidate, volume: f64| c.gap < 0.0 || (bridged && c.gap <= volume.cbrt() && c.gap / 2.0 <= 0.1 * c.r_eq);
    let mut count = contacts;
    let mut chosen: Vec<Candidate> = Vec::new();
    for _ in 0..50 {
        let volume = total / count as f64;
        chosen = all.iter().copied().filter(|c| spans(c, volume)).collect();
        if chosen.len() == count {
            break;
        }
        count = chosen.len();
    }
    let count = chosen.len();
    let r_star = |c: &Candidate| p.radius[c.i] * p.radius[c.j] / (p.radius[c.i] + p.radius[c.j]);
    // the cement radius of each bond
    let radii: Vec<Option<f64>> = match spec.distribution {
        Distribution::EqualVolume => {
            let v = total / count as f64;
            chosen.par_iter().map(|c| cement_radius_for(law_geometry(c, r_star(c), None), c.r_eq, v)).collect()
        }
        Distribution::EqualRatio => {
            let volume_at = |alpha: f64| -> f64 {
                chosen
                    .iter()
                    .map(|c| {
                        let g = law_geometry(c, r_star(c), None);
                        ring_volume(g, c.r_eq, (alpha * c.r_eq).max(g.contact_radius()))
                    })
                    .sum()
            };
            let (mut lo, mut hi) = (0.0, 0.9);
            if volume_at(hi) < total {
                return Err(CementError::Invalid(format!(
                    "{:.0}% of the pore volume does not fit in rings of b/R ≤ 0.9 at the {count} bonds",
                    100.0 * spec.volume_fraction
                )));
            }
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if volume_at(mid) < total {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            chosen.iter().map(|c| Some(hi * c.r_eq)).collect()
        }
    };
    let mut laws = Vec::with_capacity(count);
    for (c, b) in chosen.iter().zip(&radii) {
        let b = b.ok_or_else(|| {
            CementError::Invalid(format!(
                "{:.0}% of the pore volume gives {:.3e} m³ per bond, more than a ring of b/R = 0.9 holds between grains {} and {}: too much cement for the contact-cement model",
                100.0 * spec.volume_fraction,
                total / count as f64,
                p.id[c.i],
                p.id[c.j]
            ))
        })?;
        let g = law_geometry(c, r_star(c), Some(b));
        let g = if let Geometry::Precompacted { contact_radius } = g {
            if contact_radius >= contact_laws::table::A_OVER_B_RANGE.1 * b {
                return Err(CementError::Invalid(format!(
                    "grains {} and {}: the cement ring (b = {b:.3e} m) barely extends past the direct contact (a = {contact_radius:.3e} m); add cement",
                    p.id[c.i], p.id[c.j]
                )));
            }
            g
        } else {
            g
        };
        laws.push((LawGeometry { radius_1: p.radius[c.i], radius_2: p.radius[c.j], cement_radius: b, geometry: g }, c));
    }
    // properties at the scene's fidelity, once per bond (in parallel, collected in order)
    let evaluated: Vec<Result<(contact_laws::properties::BondProperties, Vec<String>), CementError>> = laws
        .par_iter()
        .map(|(g, c)| {
            let mut warnings = Vec::new();
            spec.model.bond(g, &mut warnings).map(|props| (props, warnings)).map_err(|e| CementError::Bond {
                ids: [p.id[c.i], p.id[c.j]],
                geometry: describe(&g.geometry, c.r_eq, g.cement_radius),
                reason: e.to_string(),
            })
        })
        .collect();
    let history = sim.pair_history();
    let cement_index = sim.bonds.cements.len() as u16;
    let mut report = CementReport {
        contacts,
        pore_volume: pore,
        cement_volume_requested: total,
        porosity: 1.0 - solid / cell_volume,
        time_step_before: sim.dt,
        bridge_distance: chosen.iter().map(|c| c.gap.max(0.0)).fold(0.0, f64::max),
        ..Default::default()
    };
    let mut critical = f64::INFINITY;
    let mut bonds = Vec::with_capacity(count);
    let (mut sum_a, mut sum_b, mut sum_h) = (0.0, 0.0, 0.0);
    for ((g, c), result) in laws.iter().zip(evaluated) {
        let (props, warnings) = result?;
        for w in warnings {
            if !report.warnings.contains(&w) {
                report.warnings.push(w);
            }
        }
        let bond = form_bond(sim, &history, c.i, c.j, g, &props, spec.restitution, cement_index);
        critical = critical.min(critical_time_step(sim, c.i, c.j, &bond.stiffness));
        report.pair_critical_step = critical;
        report.cement_volume_deposited += bond.geometry.cement_volume;
        sum_b += g.cement_radius / c.r_eq;
        match g.geometry {
            Geometry::Precompacted { contact_radius } => {
                report.precompacted_bonds += 1;
                sum_a += contact_radius / c.r_eq;
            }
            Geometry::PointContact if c.gap < 0.0 => report.point_contact_bonds += 1,
            Geometry::PointContact => report.gap_bonds += 1,
            Geometry::Separated { half_gap } => {
                report.gap_bonds += 1;
                sum_h += half_gap / c.r_eq;
            }
        }
        bonds.push(bond);
    }
    report.bonds_formed = bonds.len();
    report.mean_contact_radius_ratio =
        if report.precompacted_bonds > 0 { sum_a / report.precompacted_bonds as f64 } else { 0.0 };
    report.mean_cement_radius_ratio = sum_b / bonds.len().max(1) as f64;
    let separated = bonds.iter().filter(|b| b.geometry.gap > 0.0).count();
    report.mean_gap_ratio = if separated > 0 { sum_h / separated as f64 } else { 0.0 };
    report.porosity_with_cement = report.porosity - report.cement_volume_deposited / cell_volume;
    sim.bonds.cements.push(Cement {
        name: spec.name.clone(),
        criterion: spec.criterion,
        after_failure: spec.after_failure,
    });
    sim.add_bonds(bonds).map_err(CementError::Invalid)?;
    report.network_critical_step =
        bonded_network_critical_step(sim) * damped_step_factor(spec.restitution, sim.options.local_damping);
    let limit = BONDED_STEP_FRACTION * report.network_critical_step;
    if sim.dt > limit {
        sim.dt = limit;
    }
    report.time_step_after = sim.dt;
    report.formation_seconds = started.elapsed().as_secs_f64();
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On identical spheres in point contact, equal volumes reproduce the contact-cement
    /// scheme of Dvorkin, Nur & Yin (1994): α = b/R = 2[(φ0 − φ)/(3C(1 − φ0))]^¼.
    #[test]
    fn equal_volumes_on_point_contacts_give_the_contact_cement_alpha() {
        let (r, phi0, c) = (1e-4f64, 0.36, 9.0);
        for cement_fraction in [0.01, 0.1, 0.3] {
            let phi = phi0 * (1.0 - cement_fraction);
            // cement volume per contact: (φ0 − φ) of the pore... per grain volume, shared by 2 grains
            let grain = 4.0 / 3.0 * PI * r.powi(3);
            let per_contact = (phi0 - phi) / (1.0 - phi0) * grain * 2.0 / c;
            let b = cement_radius_for(Geometry::PointContact, r, per_contact).unwrap();
            let alpha = 2.0 * ((phi0 - phi) / (3.0 * c * (1.0 - phi0))).powf(0.25);
            assert!((b / r / alpha - 1.0).abs() < 1e-9, "{} vs {alpha}", b / r);
        }
    }

    /// The precompacted ring's volume converges to the point-contact one as a → 0 and grows
    /// with b; the separated one adds the slab 2πh0b².
    #[test]
    fn ring_volumes_have_their_limits() {
        let (r, b) = (1e-4, 0.4e-4);
        let point = ring_volume(Geometry::PointContact, r, b);
        let tiny = ring_volume(Geometry::Precompacted { contact_radius: 1e-9 }, r, b);
        assert!((tiny / point - 1.0).abs() < 1e-6, "{tiny} vs {point}");
        // the Hertz gap is below the parabolic one (the grains are pressed together)
        let pressed = ring_volume(Geometry::Precompacted { contact_radius: 0.1e-4 }, r, b);
        assert!(pressed < point);
        let h0 = 1e-7;
        let sep = ring_volume(Geometry::Separated { half_gap: h0 }, r, b);
        assert!((sep - point - 2.0 * PI * h0 * b * b).abs() < 1e-12 * sep);
        let v = ring_volume(Geometry::Precompacted { contact_radius: 0.1e-4 }, r, b);
        let back = cement_radius_for(Geometry::Precompacted { contact_radius: 0.1e-4 }, r, v).unwrap();
        assert!((back / b - 1.0).abs() < 1e-10);
    }
}
