//! Collocation (Nyström) solution of the contact integral equations.
//!
//! Every mode is one second-kind / first-kind Fredholm equation on `0 ≤ x ≤ 1` (`x = r/b`):
//!
//! `∫₀¹ Ĝ(x, σ) F(σ) dσ + λ(x) F(x) = g(x)`
//!
//! * `F = f/G`: traction over the grain shear modulus (incremental traction for precompacted
//!   grains, eqn 11);
//! * `Ĝ`: the mode's ring kernel ([`crate::kernel`]);
//! * `λ(x) = h(r) G / (M b)`: the cement's foundation compliance, `h` the cement half-thickness
//!   ([`crate::geometry`]), `M = Mc = 2Gc(1−νc)/(1−2νc)` for normal and bending (eqn 8),
//!   `M = Gc` for shear and torsion (eqns 16, B4); `λ = 0` on the bonded direct contact
//!   `x ≤ a/b`, where the equation is of the first kind;
//! * `g(x)`: the rigid motion of the grain per unit of its amplitude — `g = 1` for a unit
//!   approach `δ' = b` (normal, eqn 12 with the corrected constant) or a unit tangential
//!   displacement `τ = b` (eqn 18); `g = x` for a unit rotation `γ = 1` (torsion, eqn B8;
//!   bending).
//!
//! Discretisation: the graded panels of [`crate::mesh`], `order` Gauss–Legendre nodes each;
//! unknowns are `F` at the nodes, collocated at the nodes (Nyström). Panel integrals use the
//! plain Gauss rule when the target is at least one panel length away (error ≈ ρ^{−2·order},
//! ρ ≥ 5.8 for the Bernstein ellipse), **product integration** otherwise: the kernel is split
//! as `A + B ln|x − σ|` and the logarithm is integrated exactly by a Gauss–log rule on the
//! intervals between the target and the panel ends; panels touching the origin, where `A` and
//! `B` are themselves singular, are integrated by Gauss rules on sub-intervals graded toward
//! the target. The dense system is solved by LU with partial pivoting (faer).

use crate::error::{ContactError, Parameter};
use crate::kernel::{Kernel, LineKernel, Mode, RingKernel};
use crate::mesh::{graded_panels, panels_wanted, FeatureLengths, Panel, DEFAULT_ORDER};
use crate::params::CementedContact;
use crate::quadrature::{barycentric_weights, gauss_legendre, gauss_log, lagrange_basis, Rule};
use faer::prelude::*;
use faer::Mat;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Resolution of a solve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SolverOptions {
    /// Total collocation nodes (rounded to a multiple of `order`), or `None` (the default) for
    /// automatic resolution: [`SolverOptions::DEFAULT_NODES`], raised where the grading toward
    /// the feature lengths needs more panels (extreme stiffness contrasts). See
    /// `contact-laws/README.md` for the convergence study behind it.
    pub nodes: Option<usize>,
    /// Gauss–Legendre nodes per panel. Default [`DEFAULT_ORDER`].
    pub order: usize,
    /// Node count of automatic resolution before it is raised for deep grading. Default
    /// [`SolverOptions::DEFAULT_NODES`].
    #[serde(default = "default_base_nodes")]
    pub base_nodes: usize,
}

fn default_base_nodes() -> usize {
    SolverOptions::DEFAULT_NODES
}

impl SolverOptions {
    /// Default node count: stiffness to ≤ 1e-6 and peak stress to ≤ 1e-3 relative on the
    /// convergence study's cases, including the parameter extremes.
    pub const DEFAULT_NODES: usize = 192;
    /// Panels added beyond the grading's needs in automatic resolution.
    pub const AUTO_EXTRA_PANELS: usize = 8;
    /// Smallest accepted node count.
    pub const MIN_NODES: usize = 16;
    /// Largest accepted node count (dense LU: memory ∝ nodes², time ∝ nodes³).
    pub const MAX_NODES: usize = 4000;

    pub fn with_nodes(nodes: usize) -> Self {
        Self { nodes: Some(nodes), ..Self::default() }
    }

    pub fn validate(&self) -> Result<(), ContactError> {
        let nodes = self.nodes.unwrap_or(self.base_nodes);
        if !(Self::MIN_NODES..=Self::MAX_NODES).contains(&nodes) {
            return Err(ContactError::invalid(
                Parameter::Nodes,
                nodes as f64,
                format!("{} ≤ nodes ≤ {}", Self::MIN_NODES, Self::MAX_NODES),
            ));
        }
        if !(2..=20).contains(&self.order) {
            return Err(ContactError::invalid(Parameter::Nodes, self.order as f64, "2 ≤ order ≤ 20".into()));
        }
        Ok(())
    }
}

impl Default for SolverOptions {
    fn default() -> Self {
        Self { nodes: None, order: DEFAULT_ORDER, base_nodes: Self::DEFAULT_NODES }
    }
}

/// Where the traction peaks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PeakLocation {
    /// `r = 0`.
    Center,
    /// `r = a`, the edge of the direct grain contact (either side).
    ContactEdge,
    /// `r = b`, the edge of the cement layer.
    CementEdge,
    /// Strictly inside a segment.
    Interior,
}

impl PeakLocation {
    pub fn name(&self) -> &'static str {
        match self {
            PeakLocation::Center => "center",
            PeakLocation::ContactEdge => "contact_edge",
            PeakLocation::CementEdge => "cement_edge",
            PeakLocation::Interior => "interior",
        }
    }
}

/// Traction profile along the radius, normalised (see [`ModeSolution::reference_stress_per_unit_load`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Profile {
    /// `r / b`, ascending, including 0, `a/b` (twice: direct side then cement side) and 1.
    pub r: Vec<f64>,
    /// traction / reference traction.
    pub stress: Vec<f64>,
}

/// The peak of the normalised traction magnitude.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Peak {
    pub location: PeakLocation,
    /// `r_max / b`.
    pub r_over_b: f64,
    /// peak traction / reference traction.
    pub peak_to_mean: f64,
}

/// Result of one mode's solve.
#[derive(Clone, Debug)]
pub struct ModeSolution {
    pub mode: Mode,
    /// Stiffness per grain: force over each grain centre's displacement (N/m) for normal and
    /// shear (the paper's ΔP/δ', Q/τ), moment over each grain's rotation (N·m/rad) for
    /// torsion and bending.
    pub stiffness: f64,
    /// Stiffness of the two-grain contact (two grains in series): `stiffness / 2`.
    pub contact_stiffness: f64,
    pub profile: Profile,
    pub peak: Peak,
    /// Collocation nodes used.
    pub nodes: usize,
    disc: Discretization,
    /// dimensionless traction F = f/G at the nodes for the unit rigid motion
    density: Vec<f64>,
    /// reference traction in units of G for the unit motion (profile divisor)
    reference: f64,
}

impl ModeSolution {
    /// Reference traction per unit load, Pa per N (normal, shear: `1/(πb²)`, the mean traction)
    /// or Pa per N·m (torsion: `2/(πb³)`, the rim stress `M b/J` of a linear distribution,
    /// `J = πb⁴/2`; bending: `4/(πb³)`, the outer-fibre stress `M b/I`, `I = πb⁴/4`).
    /// Profile and peak values are traction divided by reference × load.
    pub fn reference_stress_per_unit_load(mode: Mode, cement_radius: f64) -> f64 {
        let b = cement_radius;
        match mode {
            Mode::Normal | Mode::Shear => 1.0 / (PI * b * b),
            Mode::Torsion => 2.0 / (PI * b * b * b),
            Mode::Bending => 4.0 / (PI * b * b * b),
        }
    }

    /// Normalised traction (traction / reference traction) at `x = r/b`, `0 ≤ x ≤ 1`.
    /// On the cement side of the contact edge use `x` slightly above `a/b`, or
    /// [`ModeSolution::stress_at_contact_edge`].
    pub fn stress_at(&self, x: f64) -> f64 {
        self.density_at(x, Side::Auto) / self.reference
    }

    /// Normalised traction at the direct-contact edge `r = a`, from the direct-contact side and
    /// from the cement side.
    pub fn stress_at_contact_edge(&self) -> (f64, f64) {
        let a = self.disc.contact;
        (self.density_at(a, Side::Below) / self.reference, self.density_at(a, Side::Above) / self.reference)
    }

    /// The panel polynomial through the nodal values. (Nyström's interpolant
    /// `(g − ∫ĜF)/λ` divides the quadrature error by `λ`, which is tiny for stiff cement.)
    /// Normalised traction at the candidate points `[centre, a⁻, a⁺, b]`; without a direct
    /// contact both contact-edge entries are the centre value.
    pub fn stress_at_candidates(&self) -> [f64; 4] {
        let centre = self.stress_at(0.0);
        let (inner, outer) = if self.disc.contact > 0.0 { self.stress_at_contact_edge() } else { (centre, centre) };
        [centre, inner, outer, self.stress_at(1.0)]
    }

    /// The fraction of the mode's resultant (force for normal and shear, moment for torsion and
    /// bending) carried inside `r < x b` — with `x = a/b`, by the direct contact: the panel
    /// quadrature of `∫ F x dx` (or `∫ F x² dx`) over the nodes below `x` (the mesh breaks at
    /// a/b, so the split is exact).
    pub fn load_fraction_inside(&self, x: f64) -> f64 {
        let power = if self.mode.is_rotational() { 2 } else { 1 };
        let (mut inside, mut total) = (0.0, 0.0);
        for ((xk, wk), fk) in self.disc.x.iter().zip(&self.disc.w).zip(&self.density) {
            let m = wk * fk * xk.powi(power);
            total += m;
            if *xk < x {
                inside += m;
            }
        }
        inside / total
    }

    /// The largest normalised traction magnitude away from the edges (more than
    /// [`PEAK_SNAP`] from 0, a/b and 1), and where (r/b) — the interior candidate, whether or
    /// not it is the overall peak (so that it varies smoothly with the geometry). When the
    /// overall peak is interior, it is that peak.
    pub fn interior_peak(&self) -> (f64, f64) {
        if self.peak.location == PeakLocation::Interior {
            return (self.peak.r_over_b, self.peak.peak_to_mean);
        }
        let a = self.disc.contact;
        let away = |x: f64| [0.0, a, 1.0].iter().all(|e| (x - e).abs() > PEAK_SNAP);
        self.profile
            .r
            .iter()
            .zip(&self.profile.stress)
            .filter(|(x, _)| away(**x))
            .map(|(x, v)| (*x, v.abs()))
            .fold((0.0, 0.0), |best, p| if p.1 > best.1 { p } else { best })
    }

    fn density_at(&self, x: f64, side: Side) -> f64 {
        self.disc.interpolate(&self.density, x, side)
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Side {
    Auto,
    Below,
    Above,
}

/// Spheres (the paper's main text) or plane-strain cylinders (Appendix A).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Bodies {
    Spheres,
    Cylinders,
}

/// `λ(x) = h(bx) G/(M b)` on the cement, 0 on the direct contact.
#[derive(Clone, Copy, Debug)]
struct ComplianceScale {
    contact: CementedContact,
    mode: Mode,
    bodies: Bodies,
}

impl ComplianceScale {
    fn at(&self, x: f64) -> f64 {
        let c = &self.contact;
        let b = c.cement_radius;
        let r = x * b;
        if r <= c.geometry.contact_radius() {
            return 0.0;
        }
        let m =
            if self.mode.uses_constrained_modulus() { c.cement.constrained_modulus() } else { c.cement.shear_modulus };
        let h = match self.bodies {
            Bodies::Spheres => c.geometry.cement_half_thickness(c.grain_radius, r),
            Bodies::Cylinders => c.geometry.cement_half_thickness_cylinders(c.grain_radius, r),
        };
        h * c.grain.shear_modulus / (m * b)
    }
}

impl ComplianceScale {
    /// Feature lengths at the graded ends: where the foundation compliance `λ` balances the
    /// half-space's local compliance (≈ the distance itself, in units of `b`/G). Stiff cement
    /// (`λ(1) ≪ 1`) has a boundary layer of width ≈ `λ(1)` at the cement edge; soft cement on
    /// point contacts locks the grains over `x ≲ x*` with `λ(x*) = x*`; on precompacted grains
    /// the cement next to the contact edge (`λ ∝ (x − a)^{3/2}`) is stiff over `ℓ*` with
    /// `λ(a + ℓ*) = ℓ*`. Where no such balance exists the end gets the coarsest grading.
    fn feature_lengths(&self, contact: f64) -> FeatureLengths {
        let coarse = 1.0;
        let cement_edge = self.at(1.0).min(coarse);
        // first crossing of λ(x0 + ℓ) = ℓ for ℓ in (0, span], scanning geometrically outward
        let crossing = |x0: f64, span: f64| -> f64 {
            let f = |l: f64| self.at(x0 + l) - l;
            let l_small = span * CROSSING_SCAN_START;
            if f(l_small) >= 0.0 {
                // compliance dominates right away: smooth second-kind behaviour at this scale
                return self.at(x0 + l_small).max(l_small).min(coarse);
            }
            let mut l = l_small;
            while l < span {
                let next = (l * 2.0).min(span);
                if f(next) >= 0.0 {
                    // bisect in [l, next]
                    let (mut lo, mut hi) = (l, next);
                    for _ in 0..60 {
                        let mid = 0.5 * (lo + hi);
                        if f(mid) >= 0.0 {
                            hi = mid;
                        } else {
                            lo = mid;
                        }
                    }
                    return hi;
                }
                l = next;
            }
            coarse
        };
        let centre = if contact > 0.0 { coarse } else { crossing(0.0, 1.0) };
        let contact_edge = if contact > 0.0 { crossing(contact, 1.0 - contact) } else { coarse };
        FeatureLengths { centre, contact_edge, cement_edge }
    }
}

/// Product integration needs the interval it spans (panel plus target) to stay this far from
/// the origin, relative to its length, where the split `A + B ln|x−σ|` is itself singular.
const PRODUCT_SPLIT_CLEARANCE: f64 = 0.25;

/// Smallest length (relative to the span) at which the feature-length scan starts.
const CROSSING_SCAN_START: f64 = 1e-14;

fn rhs(mode: Mode, x: f64) -> f64 {
    if mode.is_rotational() {
        x
    } else {
        1.0
    }
}

/// Nodes, weights and the quadrature machinery on a panel mesh.
#[derive(Clone, Debug)]
pub(crate) struct Discretization {
    panels: Vec<Panel>,
    order: usize,
    /// reference Gauss–Legendre nodes on [−1, 1] and their barycentric weights
    reference: Rule,
    bary: Vec<f64>,
    /// nodes and (panel-scaled) weights, panel by panel
    pub(crate) x: Vec<f64>,
    pub(crate) w: Vec<f64>,
    /// rules for near-field integrals: Gauss–Legendre on [0, 1] and Gauss–log on [0, 1]
    near_gl: Rule,
    near_log: Rule,
    /// Gauss–Legendre on [0, 1] for the graded sub-intervals of origin panels
    graded_gl: Rule,
    contact: f64,
}

/// Gauss nodes of the near-field rules (product integration exact to polynomial degree 23).
const NEAR_ORDER: usize = 12;
/// Gauss nodes per graded sub-interval near the origin.
const GRADED_ORDER: usize = 10;
/// Graded sub-intervals toward a singular point: ratio and number of levels
/// (innermost sub-interval ≈ 0.5·0.2¹⁴ ≈ 8e-11 of the piece).
const GRADED_RATIO: f64 = 0.2;
const GRADED_LEVELS: usize = 14;

impl Discretization {
    pub(crate) fn new(contact: f64, features: FeatureLengths, nodes: usize, order: usize) -> Self {
        let panels = graded_panels(contact, features, (nodes as f64 / order as f64).round().max(1.0) as usize);
        let reference = gauss_legendre(order);
        let bary = barycentric_weights(&reference.nodes);
        let mut x = Vec::with_capacity(panels.len() * order);
        let mut w = Vec::with_capacity(panels.len() * order);
        for p in &panels {
            let half = 0.5 * p.len();
            let mid = 0.5 * (p.lo + p.hi);
            for (t, wt) in reference.nodes.iter().zip(&reference.weights) {
                x.push(mid + half * t);
                w.push(half * wt);
            }
        }
        let to_unit = |r: Rule| Rule {
            nodes: r.nodes.iter().map(|t| 0.5 * (t + 1.0)).collect(),
            weights: r.weights.iter().map(|w| 0.5 * w).collect(),
        };
        Self {
            panels,
            order,
            reference,
            bary,
            x,
            w,
            near_gl: to_unit(gauss_legendre(NEAR_ORDER)),
            near_log: gauss_log(NEAR_ORDER),
            graded_gl: to_unit(gauss_legendre(GRADED_ORDER)),
            contact,
        }
    }

    pub(crate) fn len(&self) -> usize {
        self.x.len()
    }

    /// Lagrange basis of panel `p` at `sigma` into `out`.
    fn basis(&self, p: &Panel, sigma: f64, out: &mut [f64]) {
        let t = (2.0 * sigma - p.lo - p.hi) / p.len();
        lagrange_basis(&self.reference.nodes, &self.bary, t, out);
    }

    /// Quadrature weights `W_j` with `∫₀¹ Ĝ(x, σ) F(σ) dσ ≈ Σ_j W_j F_j`, added into `out`.
    pub(crate) fn row<K: Kernel>(&self, kernel: &K, x: f64, out: &mut [f64]) {
        let n = self.order;
        let mut ell = vec![0.0; n];
        for (pi, p) in self.panels.iter().enumerate() {
            let j0 = pi * n;
            let len = p.len();
            // far: the log singularity at σ = x and the origin singularity at σ = −x are both
            // at least one panel length away (d ≥ len implies lo + x ≥ len)
            let near = p.distance(x) < len;
            let dst = &mut out[j0..j0 + n];
            if !near {
                for ((d, w), s) in dst.iter_mut().zip(&self.w[j0..j0 + n]).zip(&self.x[j0..j0 + n]) {
                    *d += w * kernel.value(x, *s);
                }
                continue;
            }
            let span_lo = p.lo.min(x);
            let span_hi = p.hi.max(x);
            if p.lo == 0.0 || span_lo < PRODUCT_SPLIT_CLEARANCE * (span_hi - span_lo) {
                self.graded_near(kernel, p, x, &mut ell, dst);
            } else {
                self.product_near(kernel, p, x, &mut ell, dst);
            }
        }
    }

    /// Product integration on a panel near (or containing) the target `x`.
    ///
    /// With oriented integrals `I(e) = ∫_x^e (A + B ln|σ − x|) ℓ_j dσ`, the panel integral is
    /// `I(hi) − I(lo)` wherever `x` lies (outside the panel the basis polynomials are simply
    /// extended, and `A`, `B` are smooth there too). Each `I(e)` over the interval of length
    /// `ℓ = |e − x|` is `ℓ ∫₀¹ [(A + B ln ℓ) − B (−ln t)] ℓ_j dt`: Gauss–Legendre for the first
    /// part, the Gauss–log rule for the second.
    fn product_near(&self, kernel: &impl Kernel, p: &Panel, x: f64, ell: &mut [f64], dst: &mut [f64]) {
        let n = self.order;
        for (e, sign) in [(p.hi, 1.0), (p.lo, -1.0)] {
            let l = (e - x).abs();
            if l == 0.0 {
                continue;
            }
            let dir = (e - x).signum();
            // oriented integral from x to e = dir × (integral over the interval)
            let orient = sign * dir * l;
            let ln_l = l.ln();
            for (t, wt) in self.near_gl.nodes.iter().zip(&self.near_gl.weights) {
                let s = x + dir * l * t;
                let (a, b) = kernel.split(x, s);
                self.basis(p, s, ell);
                let c = orient * wt * (a + b * ln_l);
                for j in 0..n {
                    dst[j] += c * ell[j];
                }
            }
            for (t, wt) in self.near_log.nodes.iter().zip(&self.near_log.weights) {
                let s = x + dir * l * t;
                let b = kernel.log_coefficient(x, s);
                self.basis(p, s, ell);
                let c = -orient * wt * b;
                for j in 0..n {
                    dst[j] += c * ell[j];
                }
            }
        }
    }

    /// Gauss rules on sub-intervals graded geometrically toward the point `c` of the panel
    /// nearest to `x` (used where the product split itself is singular: near the origin).
    /// Grading stops once the sub-intervals are smaller than the target's distance to `c`.
    fn graded_near(&self, kernel: &impl Kernel, p: &Panel, x: f64, ell: &mut [f64], dst: &mut [f64]) {
        let n = self.order;
        let c = x.clamp(p.lo, p.hi);
        let d = (x - c).abs();
        for (u, w, toward_lo) in [(p.lo, c, false), (c, p.hi, true)] {
            let l = w - u;
            if l <= 0.0 {
                continue;
            }
            let levels = if d > 0.0 {
                ((d / l).ln() / GRADED_RATIO.ln()).ceil().clamp(0.0, GRADED_LEVELS as f64) as usize + 1
            } else {
                GRADED_LEVELS
            };
            // pieces [c ± l·ρ^{k+1}, c ± l·ρ^k] measured from the graded end
            let mut outer = 1.0;
            for k in 0..=levels {
                let inner = if k == levels { 0.0 } else { outer * GRADED_RATIO };
                let (a, b) = if toward_lo { (u + l * inner, u + l * outer) } else { (w - l * outer, w - l * inner) };
                outer = inner;
                let pl = b - a;
                if pl <= 0.0 {
                    continue;
                }
                for (t, wt) in self.graded_gl.nodes.iter().zip(&self.graded_gl.weights) {
                    let s = a + pl * t;
                    if s == x || s <= 0.0 {
                        continue;
                    }
                    let g = kernel.value(x, s);
                    self.basis(p, s, ell);
                    let cw = wt * pl * g;
                    for j in 0..n {
                        dst[j] += cw * ell[j];
                    }
                }
            }
        }
    }

    /// Value at `x` of the piecewise polynomial through the nodal values `f`. At a panel
    /// boundary, `side` picks the panel below or above.
    fn interpolate(&self, f: &[f64], x: f64, side: Side) -> f64 {
        let n = self.order;
        let pi = match side {
            Side::Below => self.panels.iter().position(|p| x > p.lo && x <= p.hi),
            Side::Above => self.panels.iter().position(|p| x >= p.lo && x < p.hi),
            Side::Auto => self.panels.iter().position(|p| x >= p.lo && x <= p.hi),
        }
        .unwrap_or(if x <= 0.5 { 0 } else { self.panels.len() - 1 });
        let p = self.panels[pi];
        let mut ell = vec![0.0; n];
        self.basis(&p, x, &mut ell);
        ell.iter().zip(&f[pi * n..pi * n + n]).map(|(l, v)| l * v).sum()
    }
}

/// Solve one mode of a cemented contact between two identical spheres.
pub fn solve(contact: &CementedContact, mode: Mode, options: &SolverOptions) -> Result<ModeSolution, ContactError> {
    contact.validate()?;
    options.validate()?;
    let b = contact.cement_radius;
    let kernel = RingKernel::new(mode, contact.grain.poisson);
    let compliance = ComplianceScale { contact: *contact, mode, bodies: Bodies::Spheres };
    let (disc, density) = discretise_and_solve(&kernel, &compliance, options)?;
    // resultant per unit rigid motion, in units of G b (force) or G b³ (moment)
    let g = contact.grain.shear_modulus;
    let arm = |x: f64| if mode.is_rotational() { x * x } else { x };
    let integral: f64 = disc.x.iter().zip(&disc.w).zip(&density).map(|((x, w), f)| w * f * arm(*x)).sum();
    let (stiffness, reference) = match mode {
        // P = 2πGb²∫Fσ for δ' = b  → k = 2πGb∫Fσ; mean traction / G = P/(πb²G) = 2∫Fσ
        Mode::Normal | Mode::Shear => (2.0 * PI * g * b * integral, 2.0 * integral),
        // M = 2πGb³∫Fσ² for γ = 1; reference 2M/(πb³)/G = 4∫Fσ²
        Mode::Torsion => (2.0 * PI * g * b.powi(3) * integral, 4.0 * integral),
        // M = πGb³∫Fσ²; reference 4M/(πb³)/G = 4∫Fσ²
        Mode::Bending => (PI * g * b.powi(3) * integral, 4.0 * integral),
    };
    finish(mode, stiffness, reference, disc, density)
}

/// Solve the normal (eqn A11) or shear (eqn A17) mode of two identical cylinders in plane
/// strain (paper Appendix A): `grain_radius` is the cylinder radius, `cement_radius` the
/// half-width `b` of the cemented strip, the contact radius the half-width `a` of the direct
/// contact. Stiffness is per unit length (N/m per m = Pa), against the datum of
/// [`LineKernel`]; the profile is normalised by the mean traction `P/(2b)`.
pub fn solve_cylinders(
    contact: &CementedContact,
    mode: Mode,
    options: &SolverOptions,
) -> Result<ModeSolution, ContactError> {
    contact.validate()?;
    options.validate()?;
    if mode.is_rotational() {
        return Err(ContactError::UnsupportedMode(format!(
            "{} is not defined for plane-strain cylinders",
            mode.name()
        )));
    }
    let b = contact.cement_radius;
    let kernel = LineKernel::new(contact.grain.poisson, b / contact.grain_radius);
    let compliance = ComplianceScale { contact: *contact, mode, bodies: Bodies::Cylinders };
    let (disc, density) = discretise_and_solve(&kernel, &compliance, options)?;
    // P = 2Gb∫₀¹F for δ' = b → k = 2G∫F; mean traction / G = P/(2bG) = ∫F
    let integral: f64 = disc.w.iter().zip(&density).map(|(w, f)| w * f).sum();
    let stiffness = 2.0 * contact.grain.shear_modulus * integral;
    finish(mode, stiffness, integral, disc, density)
}

/// Mesh, assemble the Nyström system and solve it by LU.
fn discretise_and_solve<K: Kernel>(
    kernel: &K,
    compliance: &ComplianceScale,
    options: &SolverOptions,
) -> Result<(Discretization, Vec<f64>), ContactError> {
    let mode = compliance.mode;
    let a_over_b = compliance.contact.geometry.contact_radius() / compliance.contact.cement_radius;
    let features = compliance.feature_lengths(a_over_b);
    let nodes = options.nodes.unwrap_or_else(|| {
        let auto = options.order * (panels_wanted(a_over_b, features) + SolverOptions::AUTO_EXTRA_PANELS);
        auto.clamp(options.base_nodes, SolverOptions::MAX_NODES)
    });
    let disc = Discretization::new(a_over_b, features, nodes, options.order);
    let n = disc.len();
    let mut matrix = Mat::<f64>::zeros(n, n);
    let mut row = vec![0.0; n];
    for i in 0..n {
        row.iter_mut().for_each(|v| *v = 0.0);
        disc.row(kernel, disc.x[i], &mut row);
        for (j, v) in row.iter().enumerate() {
            matrix[(i, j)] = *v;
        }
        matrix[(i, i)] += compliance.at(disc.x[i]);
    }
    let rhs_vec = Mat::<f64>::from_fn(n, 1, |i, _| rhs(mode, disc.x[i]));
    let sol = matrix.partial_piv_lu().solve(&rhs_vec);
    let density: Vec<f64> = (0..n).map(|i| sol[(i, 0)]).collect();
    if density.iter().any(|v| !v.is_finite()) {
        return Err(ContactError::NotFinite(format!("{} mode, {} nodes", mode.name(), n)));
    }
    Ok((disc, density))
}

fn finish(
    mode: Mode,
    stiffness: f64,
    reference: f64,
    disc: Discretization,
    density: Vec<f64>,
) -> Result<ModeSolution, ContactError> {
    if !(stiffness.is_finite() && stiffness > 0.0) {
        return Err(ContactError::NotFinite(format!("{} stiffness = {stiffness}", mode.name())));
    }
    let mut solution = ModeSolution {
        mode,
        stiffness,
        contact_stiffness: 0.5 * stiffness,
        profile: Profile { r: vec![], stress: vec![] },
        peak: Peak { location: PeakLocation::Interior, r_over_b: 0.0, peak_to_mean: 0.0 },
        nodes: disc.len(),
        disc,
        density,
        reference,
    };
    solution.profile = build_profile(&solution);
    solution.peak = find_peak(&solution);
    Ok(solution)
}

fn build_profile(s: &ModeSolution) -> Profile {
    let a = s.disc.contact;
    let mut r = vec![0.0];
    let mut stress = vec![s.density_at(0.0, Side::Above) / s.reference];
    let mut pushed_edge = a == 0.0;
    for (i, &x) in s.disc.x.iter().enumerate() {
        if !pushed_edge && x > a {
            let (below, above) = s.stress_at_contact_edge();
            r.extend([a, a]);
            stress.extend([below, above]);
            pushed_edge = true;
        }
        r.push(x);
        stress.push(s.density[i] / s.reference);
    }
    r.push(1.0);
    stress.push(s.density_at(1.0, Side::Below) / s.reference);
    Profile { r, stress }
}

/// Samples per panel when refining an interior maximum.
const PEAK_SAMPLES: usize = 64;

/// An edge (centre, contact edge, cement edge) whose traction is within this relative margin
/// of the maximum counts as the peak location: next to the contact edge the traction has a
/// cusp, and its discrete maximum can sit a few ulps of `r` inside the panel next to it.
pub const PEAK_TIE: f64 = 1e-4;

/// A maximum closer than this (in r/b) to an edge is reported at that edge.
pub const PEAK_SNAP: f64 = 1e-4;

fn find_peak(s: &ModeSolution) -> Peak {
    let a = s.disc.contact;
    let prof = &s.profile;
    let classify = |x: f64| {
        if x == 0.0 {
            PeakLocation::Center
        } else if x == 1.0 {
            PeakLocation::CementEdge
        } else if a > 0.0 && x == a {
            PeakLocation::ContactEdge
        } else {
            PeakLocation::Interior
        }
    };
    // largest value over nodes and edges, then refine it on the panel polynomials
    let (mut best_x, mut best_v) = (0.0, f64::MIN);
    for (x, v) in prof.r.iter().zip(&prof.stress) {
        if v.abs() > best_v {
            best_v = v.abs();
            best_x = *x;
        }
    }
    let pi = s.disc.panels.iter().position(|p| best_x >= p.lo && best_x <= p.hi).unwrap_or(0);
    let lo = pi.saturating_sub(1);
    let hi = (pi + 1).min(s.disc.panels.len() - 1);
    for p in &s.disc.panels[lo..=hi] {
        for k in 1..PEAK_SAMPLES {
            let xs = p.lo + p.len() * k as f64 / PEAK_SAMPLES as f64;
            let v = s.disc.interpolate(&s.density, xs, Side::Auto).abs() / s.reference;
            if v > best_v {
                best_v = v;
                best_x = xs;
            }
        }
    }
    // an edge within PEAK_TIE of the maximum wins
    let mut edge_best: Option<(f64, f64)> = None;
    for (x, v) in prof.r.iter().zip(&prof.stress) {
        if classify(*x) != PeakLocation::Interior
            && v.abs() >= (1.0 - PEAK_TIE) * best_v
            && edge_best.is_none_or(|(_, ev)| v.abs() > ev)
        {
            edge_best = Some((*x, v.abs()));
        }
    }
    if let Some((x, v)) = edge_best {
        return Peak { location: classify(x), r_over_b: x, peak_to_mean: v };
    }
    // a maximum within PEAK_SNAP of an edge is that edge's peak (a cusp's discrete maximum)
    let edges = [0.0, a, 1.0];
    for e in edges {
        if (e > 0.0 || a == 0.0 || e == 0.0) && (best_x - e).abs() <= PEAK_SNAP && classify(e) != PeakLocation::Interior
        {
            return Peak { location: classify(e), r_over_b: e, peak_to_mean: best_v };
        }
    }
    Peak { location: classify(best_x), r_over_b: best_x, peak_to_mean: best_v }
}
