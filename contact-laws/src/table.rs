//! Precomputed stiffness and stress-concentration tables for one grain/cement pair.
//!
//! The engine never solves an integral equation in its time loop: it reads these tables.
//! By the exact invariances (tests/invariances.rs) the normalised results depend on lengths
//! only through ratios, so one table per material pair covers every grain size:
//!
//! | geometry | coordinates | grid |
//! |---|---|---|
//! | point contact | `u = ln(b/R)` | log-spaced, `b/R` ∈ [1e-3, 0.9] |
//! | precompacted  | `u`, `v = ln(t/(1−t))`, `t = a/b` | log-odds spaced, `t` ∈ [0.01, 0.999] |
//! | separated     | `u`, `w = ln(h0/R)` | log-spaced, `h0/R` ∈ [1e-6, 0.1] |
//!
//! Stored per node and mode: `ln(k/k_punch(b))`, the normalised traction at the candidate
//! points (centre, contact edge from both sides, cement edge), and the traction profile at 16
//! points inside the direct contact and 32 inside the cement annulus (Chebyshev-clustered at the
//! segment ends, stored relative to a smooth blend of the segment's end values). Lookups
//! interpolate with local cubics (4-point Lagrange per dimension) in those coordinates. The
//! peak is the largest of the interpolated candidates and profile samples (an edge within
//! `PEAK_TIE` of the maximum wins, as in the solver), so peak locations switch where the
//! tractions cross, and an interior maximum that appears or moves between nodes is found
//! where it is (interpolating its value and position instead got torsion and bending peak
//! locations right in only 94% / 78% of off-grid bonds). Every table carries its
//! interpolation error, measured on a held-out set (cell midpoints, never grid nodes) against
//! exact solves.
//!
//! Files: JSON (serde), keyed by everything that made them (materials, grids, solver
//! resolution, format version) and protected by a SHA-256 checksum of the payload; written
//! atomically (temporary file + rename).

use crate::analytic::rigid_punch_stiffness;
use crate::geometry::Geometry;
use crate::kernel::Mode;
use crate::params::{CementedContact, Elastic};
use crate::properties::{BondProperties, CandidateTractions, ModeProperties};
use crate::solver::{solve, ModeSolution, PeakLocation, SolverOptions, PEAK_TIE};
use crate::{ContactError, Parameter};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::Path;

/// Bumped whenever the file layout or the meaning of a stored number changes.
pub const FORMAT_VERSION: u32 = 3;

/// Traction samples stored per node and mode inside the direct contact `0 < r < a` …
pub const PROFILE_INNER: usize = 16;
/// … and inside the cement annulus `a < r < b` (the whole of `0 < r < b` without a contact).
pub const PROFILE_OUTER: usize = 32;
const PROFILE_SAMPLES: usize = PROFILE_INNER + PROFILE_OUTER;

/// Where a node's traction profile is sampled, as fractions of each segment: the interior
/// Chebyshev–Lobatto points `(1 − cos(πk/(n+1)))/2`, `k = 1..n`, which cluster at both ends,
/// where interior maxima merge into the edges.
fn segment_fraction(k: usize, n: usize) -> f64 {
    0.5 * (1.0 - (std::f64::consts::PI * (k + 1) as f64 / (n + 1) as f64).cos())
}

/// [`segment_fraction`] of every sample: the inner segment's, then the outer one's.
static FRACTIONS: std::sync::LazyLock<[f64; PROFILE_SAMPLES]> = std::sync::LazyLock::new(|| {
    std::array::from_fn(|k| {
        if k < PROFILE_INNER {
            segment_fraction(k, PROFILE_INNER)
        } else {
            segment_fraction(k - PROFILE_INNER, PROFILE_OUTER)
        }
    })
});

/// The smooth reference the samples are stored against: |a⁻| on the inner segment; on the outer
/// one the log-linear blend of its end values, |a⁺| (or, without a contact, |centre| — except
/// in torsion and bending, whose centre traction vanishes by symmetry) and |b|. Smooth in the
/// geometry, unlike the largest edge, whose switch between edges would make the interpolated
/// ratios overshoot.
fn profile_references(candidates: &[f64; 4], rotational: bool, has_contact: bool) -> [f64; PROFILE_SAMPLES] {
    let tiny = f64::MIN_POSITIVE;
    let inner = candidates[1].abs().max(tiny);
    let end = candidates[3].abs().max(tiny);
    let start = match (has_contact, rotational) {
        (true, _) => candidates[2].abs().max(tiny),
        (false, false) => candidates[0].abs().max(tiny),
        (false, true) => end,
    };
    // log-linear (a linear blend measured 3× the peak-value error in bending: 0.71% vs 0.23%)
    let log_ratio = (end / start).ln();
    std::array::from_fn(|k| if k < PROFILE_INNER { inner } else { start * (log_ratio * FRACTIONS[k]).exp() })
}

/// `r/b` of sample `k` of the inner (`k < PROFILE_INNER`) or outer segments for `a/b = a`.
fn sample_position(a: f64, k: usize) -> f64 {
    if k < PROFILE_INNER {
        a * FRACTIONS[k]
    } else {
        a + (1.0 - a) * FRACTIONS[k]
    }
}

/// Grid ranges (dimensionless).
pub const B_OVER_R_RANGE: (f64, f64) = (1e-3, 0.9);
pub const A_OVER_B_RANGE: (f64, f64) = (0.01, 0.999);
pub const GAP_OVER_R_RANGE: (f64, f64) = (1e-6, 0.1);

/// Grid sizes at resolution 1 (the default): nodes in b/R, a/b, h0/R.
pub const DEFAULT_GRID: (usize, usize, usize) = (14, 20, 14);

/// Collocation nodes of the solves behind a table (its interpolation error, ~1e-3, dwarfs
/// the solver's at this resolution, ~1e-7; see the convergence study).
pub const TABLE_SOLVER_NODES: usize = 128;

fn logit(t: f64) -> f64 {
    (t / (1.0 - t)).ln()
}

/// Everything that determines a table's contents.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TableKey {
    pub format_version: u32,
    pub grain: Elastic,
    pub cement: Elastic,
    /// grid-size multiplier (1 = default)
    pub resolution: usize,
    pub b_over_r: Vec<f64>,
    pub a_over_b: Vec<f64>,
    pub gap_over_r: Vec<f64>,
    pub solver: SolverOptions,
}

impl TableKey {
    pub fn new(grain: Elastic, cement: Elastic, resolution: usize) -> Result<Self, ContactError> {
        if !(1..=8).contains(&resolution) {
            return Err(ContactError::InvalidParameter {
                parameter: Parameter::Nodes,
                value: resolution as f64,
                range: "1 ≤ resolution ≤ 8".into(),
            });
        }
        let (nb, na, nh) = DEFAULT_GRID;
        let log_grid = |lo: f64, hi: f64, n: usize| -> Vec<f64> {
            (0..n).map(|i| (lo.ln() + (hi.ln() - lo.ln()) * i as f64 / (n - 1) as f64).exp()).collect()
        };
        let na = na * resolution;
        let (v0, v1) = (logit(A_OVER_B_RANGE.0), logit(A_OVER_B_RANGE.1));
        let a_over_b = (0..na)
            .map(|i| {
                let v = v0 + (v1 - v0) * i as f64 / (na - 1) as f64;
                1.0 / (1.0 + (-v).exp())
            })
            .collect();
        Ok(Self {
            format_version: FORMAT_VERSION,
            grain,
            cement,
            resolution,
            b_over_r: log_grid(B_OVER_R_RANGE.0, B_OVER_R_RANGE.1, nb * resolution),
            a_over_b,
            gap_over_r: log_grid(GAP_OVER_R_RANGE.0, GAP_OVER_R_RANGE.1, nh * resolution),
            solver: SolverOptions { base_nodes: TABLE_SOLVER_NODES, ..SolverOptions::default() },
        })
    }
}

/// One node, one mode.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Node {
    /// `ln(k / k_punch(b))`
    pub log_stiffness_ratio: f64,
    /// normalised traction at centre, a⁻, a⁺, b
    pub candidates: [f64; 4],
    /// |traction| / `profile_references` at the inner samples (`r = a·f_k`; zeros without a
    /// contact) and the outer samples (`r = a + (b − a)·f_k`), `f_k` as `segment_fraction`:
    /// scale-free, so that it interpolates across nodes where the tractions span decades; the
    /// interior peak of a lookup is the maximum of the interpolated profile (format 3; single
    /// precision, 6e-8, far below the interpolation error and the 1e-4 peak tie)
    pub inner_profile: [f32; PROFILE_INNER],
    pub outer_profile: [f32; PROFILE_OUTER],
    /// fraction of the load carried inside r < a (format 2)
    #[serde(default)]
    pub inner_load_fraction: f64,
}

/// Measured interpolation error on the held-out set: max relative stiffness error per mode,
/// and the fraction of held-out points whose peak location differs from the exact one.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct InterpolationError {
    pub held_out_points: usize,
    pub max_stiffness_error: [f64; 4],
    pub peak_location_mismatch: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Payload {
    pub key: TableKey,
    /// `[b][mode]`
    pub point: Vec<[Node; 4]>,
    /// `[b][a][mode]`, a fastest
    pub precompacted: Vec<[Node; 4]>,
    /// `[b][h][mode]`, h fastest
    pub separated: Vec<[Node; 4]>,
    pub error_point: InterpolationError,
    pub error_precompacted: InterpolationError,
    pub error_separated: InterpolationError,
    pub build_seconds: f64,
}

/// A table file: payload plus its checksum.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ContactTable {
    pub payload: Payload,
    /// SHA-256 of the payload's JSON, hex
    pub checksum: String,
    /// interpolation coordinates of the grids (derived, not stored)
    #[serde(skip)]
    coords: std::sync::OnceLock<Coordinates>,
}

impl PartialEq for ContactTable {
    /// Tables are equal when their stored contents are (the derived coordinates follow).
    fn eq(&self, other: &Self) -> bool {
        self.payload == other.payload && self.checksum == other.checksum
    }
}

/// Grid nodes in interpolation coordinates — ln(b/R), logit(a/b), ln(h0/R) — with the
/// Lagrange denominators of every 4-node stencil, and the stiffness ratios packed per node
/// (what the hot lookup reads).
#[derive(Clone, Debug, PartialEq)]
struct Coordinates {
    b: Grid,
    a: Grid,
    h: Grid,
    log_ratio_point: Vec<[f64; 4]>,
    log_ratio_precompacted: Vec<[f64; 4]>,
    log_ratio_separated: Vec<[f64; 4]>,
}

#[derive(Clone, Debug, PartialEq)]
struct Grid {
    x: Vec<f64>,
    /// `1/∏_{b≠a}(x_a − x_b)` for the stencil starting at node j − 1, indexed by j
    inv_denominators: Vec<[f64; 4]>,
}

impl Grid {
    fn new(x: Vec<f64>) -> Self {
        let n = x.len();
        let inv_denominators = (0..n)
            .map(|j| {
                let j = j.clamp(1, n - 3);
                let idx = [j - 1, j, j + 1, j + 2];
                let mut d = [1.0; 4];
                for a in 0..4 {
                    for b in 0..4 {
                        if a != b {
                            d[a] *= x[idx[a]] - x[idx[b]];
                        }
                    }
                    d[a] = 1.0 / d[a];
                }
                d
            })
            .collect();
        Self { x, inv_denominators }
    }

    /// 4-point Lagrange weights around `t` and the stencil's first node.
    #[inline]
    fn stencil(&self, t: f64) -> ([f64; 4], usize) {
        let n = self.x.len();
        let j = self.x.partition_point(|g| *g <= t).saturating_sub(1).clamp(1, n - 3);
        let d = [t - self.x[j - 1], t - self.x[j], t - self.x[j + 1], t - self.x[j + 2]];
        let inv = &self.inv_denominators[j];
        (
            [
                d[1] * d[2] * d[3] * inv[0],
                d[0] * d[2] * d[3] * inv[1],
                d[0] * d[1] * d[3] * inv[2],
                d[0] * d[1] * d[2] * inv[3],
            ],
            j - 1,
        )
    }
}

/// Up to 16 (weight, node) pairs of a lookup's stencil.
struct Stencil<'a> {
    weights: [(f64, usize); 16],
    len: usize,
    nodes: &'a [[Node; 4]],
    /// 0 point, 1 precompacted, 2 separated
    kind: usize,
}

/// Problems with table files.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    #[error("cannot read or write table file {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("table file {path} is not a valid table ({reason})")]
    Corrupt { path: String, reason: String },
    #[error("table file {path} was made for other inputs: {reason}")]
    Mismatch { path: String, reason: String },
    #[error("query outside the table: {0}")]
    OutOfRange(String),
    #[error(transparent)]
    Contact(#[from] ContactError),
}

fn checksum(payload: &Payload) -> String {
    let bytes = serde_json::to_vec(payload).expect("payload serialises");
    let digest = Sha256::digest(&bytes);
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

fn node_from(contact: &CementedContact, s: &ModeSolution) -> Node {
    let punch = rigid_punch_stiffness(s.mode, &contact.grain, contact.cement_radius);
    let a = contact.geometry.contact_radius() / contact.cement_radius;
    let candidates = s.stress_at_candidates();
    let mut inner_profile = [0.0; PROFILE_INNER];
    let mut outer_profile = [0.0; PROFILE_OUTER];
    let reference = profile_references(&candidates, s.mode.is_rotational(), a > 0.0);
    for k in 0..PROFILE_SAMPLES {
        if k < PROFILE_INNER && a == 0.0 {
            continue;
        }
        let v = s.stress_at(sample_position(a, k)).abs() / reference[k];
        if k < PROFILE_INNER {
            inner_profile[k] = v as f32;
        } else {
            outer_profile[k - PROFILE_INNER] = v as f32;
        }
    }
    Node {
        log_stiffness_ratio: (s.stiffness / punch).ln(),
        candidates,
        inner_profile,
        outer_profile,
        inner_load_fraction: if a > 0.0 { s.load_fraction_inside(a) } else { 0.0 },
    }
}

fn contact_at(key: &TableKey, b_over_r: f64, geometry: Geometry) -> CementedContact {
    // unit grain radius: the table is dimensionless in lengths
    CementedContact { grain: key.grain, cement: key.cement, grain_radius: 1.0, cement_radius: b_over_r, geometry }
}

fn solve_nodes(key: &TableKey, b_over_r: f64, geometry: Geometry) -> Result<[Node; 4], ContactError> {
    let c = contact_at(key, b_over_r, geometry);
    let mut out = [Node {
        log_stiffness_ratio: 0.0,
        candidates: [0.0; 4],
        inner_profile: [0.0; PROFILE_INNER],
        outer_profile: [0.0; PROFILE_OUTER],
        inner_load_fraction: 0.0,
    }; 4];
    for (i, mode) in Mode::ALL.iter().enumerate() {
        out[i] = node_from(&c, &solve(&c, *mode, &key.solver)?);
    }
    Ok(out)
}

impl ContactTable {
    /// Build the table for `key` in parallel (rayon); `progress(done, total)` is called as
    /// nodes complete.
    pub fn build(key: TableKey, progress: &(dyn Fn(usize, usize) + Sync)) -> Result<Self, ContactError> {
        let start = std::time::Instant::now();
        let nb = key.b_over_r.len();
        let (na, nh) = (key.a_over_b.len(), key.gap_over_r.len());
        let mut jobs: Vec<(f64, Geometry)> = Vec::with_capacity(nb * (1 + na + nh));
        for &b in &key.b_over_r {
            jobs.push((b, Geometry::PointContact));
        }
        for &b in &key.b_over_r {
            for &t in &key.a_over_b {
                jobs.push((b, precompacted(b, t)));
            }
        }
        for &b in &key.b_over_r {
            for &g in &key.gap_over_r {
                jobs.push((b, Geometry::Separated { half_gap: g }));
            }
        }
        let held_out = held_out_points(&key);
        let total = jobs.len() + held_out.len();
        let done = std::sync::atomic::AtomicUsize::new(0);
        let tick = || {
            let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress(d, total);
        };
        let nodes: Vec<[Node; 4]> = jobs
            .par_iter()
            .map(|&(b, g)| {
                let r = solve_nodes(&key, b, g);
                tick();
                r
            })
            .collect::<Result<_, _>>()?;
        let exact: Vec<(Query, BondProperties)> = held_out
            .par_iter()
            .map(|q| {
                let c = contact_at(&key, q.b_over_r, q.geometry);
                let r = crate::properties::exact_bond(&c, &key.solver).map(|p| (*q, p));
                tick();
                r
            })
            .collect::<Result<_, _>>()?;
        let mut payload = Payload {
            point: nodes[..nb].to_vec(),
            precompacted: nodes[nb..nb + nb * na].to_vec(),
            separated: nodes[nb + nb * na..].to_vec(),
            key,
            error_point: InterpolationError::default(),
            error_precompacted: InterpolationError::default(),
            error_separated: InterpolationError::default(),
            build_seconds: 0.0,
        };
        let table = ContactTable { payload: payload.clone(), checksum: String::new(), coords: Default::default() };
        for kind in 0..3 {
            let mut err = InterpolationError::default();
            let mut mismatches = 0;
            for (q, exact) in exact.iter().filter(|(q, _)| q.kind() == kind) {
                let interp = table.lookup_dimensionless(q.b_over_r, q.geometry).expect("held-out points lie inside");
                err.held_out_points += 1;
                for (i, mode) in Mode::ALL.iter().enumerate() {
                    let e = (interp.mode(*mode).stiffness / exact.mode(*mode).stiffness - 1.0).abs();
                    err.max_stiffness_error[i] = err.max_stiffness_error[i].max(e);
                    if interp.mode(*mode).max_at != exact.mode(*mode).max_at {
                        mismatches += 1;
                    }
                }
            }
            err.peak_location_mismatch = mismatches as f64 / (4 * err.held_out_points.max(1)) as f64;
            match kind {
                0 => payload.error_point = err,
                1 => payload.error_precompacted = err,
                _ => payload.error_separated = err,
            }
        }
        payload.build_seconds = start.elapsed().as_secs_f64();
        let checksum = checksum(&payload);
        Ok(ContactTable { payload, checksum, coords: Default::default() })
    }

    /// Write atomically: a temporary file in the same directory, then rename.
    pub fn save(&self, path: &Path) -> Result<(), TableError> {
        let io = |e: std::io::Error| TableError::Io { path: path.display().to_string(), source: e };
        crate::atomic_file::write_with(path, true, |w| serde_json::to_writer(w, self).map_err(std::io::Error::from))
            .map_err(io)?;
        Ok(())
    }

    /// Read and verify a table file (format version, checksum, internal consistency).
    pub fn load(path: &Path) -> Result<Self, TableError> {
        let p = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|e| TableError::Io { path: p.clone(), source: e })?;
        let t: ContactTable = serde_json::from_slice(&bytes)
            .map_err(|e| TableError::Corrupt { path: p.clone(), reason: e.to_string() })?;
        if t.payload.key.format_version != FORMAT_VERSION {
            return Err(TableError::Mismatch {
                path: p,
                reason: format!("format version {} (this build reads {FORMAT_VERSION})", t.payload.key.format_version),
            });
        }
        if checksum(&t.payload) != t.checksum {
            return Err(TableError::Corrupt { path: p, reason: "checksum mismatch".into() });
        }
        let k = &t.payload.key;
        let (nb, na, nh) = (k.b_over_r.len(), k.a_over_b.len(), k.gap_over_r.len());
        if nb < 4
            || na < 4
            || nh < 4
            || t.payload.point.len() != nb
            || t.payload.precompacted.len() != nb * na
            || t.payload.separated.len() != nb * nh
        {
            return Err(TableError::Corrupt { path: p, reason: "grid sizes do not match the data".into() });
        }
        Ok(t)
    }

    /// Load `path` if it was made from `key`; otherwise (missing, stale or corrupt) rebuild it,
    /// say why on `warn`, and save it. Never uses a corrupt file.
    pub fn load_or_build(
        path: &Path,
        key: TableKey,
        warn: &dyn Fn(&str),
        progress: &(dyn Fn(usize, usize) + Sync),
    ) -> Result<Self, TableError> {
        match Self::load(path) {
            Ok(t) if t.payload.key == key => return Ok(t),
            Ok(_) => warn(&format!("table {} was made for other inputs; rebuilding", path.display())),
            Err(TableError::Io { .. }) if !path.exists() => {}
            Err(e) => warn(&format!("{e}; rebuilding")),
        }
        let t = Self::build(key, progress)?;
        t.save(path)?;
        Ok(t)
    }

    /// Properties of a bond between grains of radius `grain_radius` (m).
    pub fn lookup(
        &self,
        grain_radius: f64,
        cement_radius: f64,
        geometry: Geometry,
    ) -> Result<BondProperties, TableError> {
        let c = CementedContact {
            grain: self.payload.key.grain,
            cement: self.payload.key.cement,
            grain_radius,
            cement_radius,
            geometry,
        };
        c.validate()?;
        let scaled = match geometry {
            Geometry::PointContact => Geometry::PointContact,
            Geometry::Precompacted { contact_radius } => {
                Geometry::Precompacted { contact_radius: contact_radius / grain_radius }
            }
            Geometry::Separated { half_gap } => Geometry::Separated { half_gap: half_gap / grain_radius },
        };
        let mut p = self.lookup_dimensionless(cement_radius / grain_radius, scaled)?;
        // scale back from R = 1: force stiffness ∝ length, moment stiffness ∝ length³
        for mode in Mode::ALL {
            let s = if mode.is_rotational() { grain_radius.powi(3) } else { grain_radius };
            let per_load = if mode.is_rotational() { grain_radius.powi(3) } else { grain_radius.powi(2) };
            let m = match mode {
                Mode::Normal => &mut p.normal,
                Mode::Shear => &mut p.shear,
                Mode::Torsion => &mut p.torsion,
                Mode::Bending => &mut p.bending,
            };
            m.stiffness *= s;
            m.contact_stiffness *= s;
            let t = &mut m.tractions;
            for v in [
                &mut t.center,
                &mut t.contact_edge_inner,
                &mut t.contact_edge_outer,
                &mut t.cement_edge,
                &mut t.interior,
            ] {
                *v /= per_load;
            }
        }
        Ok(p)
    }

    fn coords(&self) -> &Coordinates {
        self.coords.get_or_init(|| {
            let k = &self.payload.key;
            let pack = |v: &[[Node; 4]]| v.iter().map(|n| [0, 1, 2, 3].map(|m| n[m].log_stiffness_ratio)).collect();
            Coordinates {
                b: Grid::new(k.b_over_r.iter().map(|b| b.ln()).collect()),
                a: Grid::new(k.a_over_b.iter().map(|t| logit(*t)).collect()),
                h: Grid::new(k.gap_over_r.iter().map(|h| h.ln()).collect()),
                log_ratio_point: pack(&self.payload.point),
                log_ratio_precompacted: pack(&self.payload.precompacted),
                log_ratio_separated: pack(&self.payload.separated),
            }
        })
    }

    /// The interpolation stencil of a query (dimensionless: unit grain radius).
    fn stencil(&self, b_over_r: f64, geometry: Geometry) -> Result<Stencil<'_>, TableError> {
        let k = &self.payload.key;
        let c = self.coords();
        in_range("cement radius / grain radius", b_over_r, k.b_over_r[0], k.b_over_r[k.b_over_r.len() - 1])?;
        let (wb, ib) = c.b.stencil(b_over_r.ln());
        let mut out = Stencil { weights: [(0.0, 0); 16], len: 0, nodes: &self.payload.point, kind: 0 };
        let (second, stride) = match geometry {
            Geometry::PointContact => (None, 1),
            Geometry::Precompacted { contact_radius } => {
                let t = contact_radius / b_over_r;
                in_range("contact radius / cement radius", t, k.a_over_b[0], k.a_over_b[k.a_over_b.len() - 1])?;
                out.nodes = &self.payload.precompacted;
                out.kind = 1;
                (Some(c.a.stencil(logit(t))), k.a_over_b.len())
            }
            Geometry::Separated { half_gap } => {
                in_range("gap / grain radius", half_gap, k.gap_over_r[0], k.gap_over_r[k.gap_over_r.len() - 1])?;
                out.nodes = &self.payload.separated;
                out.kind = 2;
                (Some(c.h.stencil(half_gap.ln())), k.gap_over_r.len())
            }
        };
        for (p, w1) in wb.iter().enumerate() {
            let i1 = ib + p;
            match second {
                None => {
                    out.weights[out.len] = (*w1, i1);
                    out.len += 1;
                }
                Some((w2s, i2)) => {
                    for (q, w2) in w2s.iter().enumerate() {
                        out.weights[out.len] = (w1 * w2, i1 * stride + i2 + q);
                        out.len += 1;
                    }
                }
            }
        }
        Ok(out)
    }

    /// The four per-grain stiffnesses (normal, shear, torsion, bending; N/m, N/m, N·m/rad,
    /// N·m/rad) of a bond — the engine's hot lookup at bond formation.
    pub fn stiffnesses(
        &self,
        grain_radius: f64,
        cement_radius: f64,
        geometry: Geometry,
    ) -> Result<[f64; 4], TableError> {
        let scaled = match geometry {
            Geometry::PointContact => Geometry::PointContact,
            Geometry::Precompacted { contact_radius } => {
                Geometry::Precompacted { contact_radius: contact_radius / grain_radius }
            }
            Geometry::Separated { half_gap } => Geometry::Separated { half_gap: half_gap / grain_radius },
        };
        let b = cement_radius / grain_radius;
        let st = self.stencil(b, scaled)?;
        let c = self.coords();
        let packed = match st.kind {
            0 => &c.log_ratio_point,
            1 => &c.log_ratio_precompacted,
            _ => &c.log_ratio_separated,
        };
        let mut log_ratio = [0.0; 4];
        for &(w, i) in &st.weights[..st.len] {
            let node = &packed[i];
            for m in 0..4 {
                log_ratio[m] += w * node[m];
            }
        }
        let g = &self.payload.key.grain;
        let mut out = [0.0; 4];
        for (m, mode) in Mode::ALL.iter().enumerate() {
            out[m] = log_ratio[m].exp() * rigid_punch_stiffness(*mode, g, cement_radius);
        }
        Ok(out)
    }

    /// Interpolated properties for a unit grain radius.
    fn lookup_dimensionless(&self, b_over_r: f64, geometry: Geometry) -> Result<BondProperties, TableError> {
        let k = &self.payload.key;
        let st = self.stencil(b_over_r, geometry)?;
        let mut acc = Accumulator::default();
        for &(w, i) in &st.weights[..st.len] {
            acc.add(w, &st.nodes[i]);
        }
        let c = contact_at(k, b_over_r, geometry);
        let has_contact = geometry.contact_radius() > 0.0;
        let props = |i: usize, mode: Mode| -> ModeProperties {
            let punch = rigid_punch_stiffness(mode, &c.grain, b_over_r);
            let stiffness = acc.log_ratio[i].exp() * punch;
            let cand = acc.candidates(i);
            let per_load = ModeSolution::reference_stress_per_unit_load(mode, b_over_r);
            // peak: largest candidate (edges first, as the solver's tie rule), else interior
            let edges: [(PeakLocation, f64, f64); 3] = [
                (PeakLocation::Center, 0.0, cand[0].abs()),
                (
                    PeakLocation::ContactEdge,
                    geometry.contact_radius() / b_over_r,
                    if has_contact { cand[1].abs().max(cand[2].abs()) } else { 0.0 },
                ),
                (PeakLocation::CementEdge, 1.0, cand[3].abs()),
            ];
            let mut best = edges[0];
            for e in edges {
                if e.2 > best.2 {
                    best = e;
                }
            }
            // interior or edge: the interpolated profile's maximum against the largest edge
            // (the solver's rule: an edge within PEAK_TIE of the maximum wins)
            let a_over_b = geometry.contact_radius() / b_over_r;
            let (profile, k_max) = acc.profile_tractions(i, &cand, mode.is_rotational(), has_contact);
            let interior = profile[k_max];
            let (max_at, r_max, peak) = if interior > (1.0 + PEAK_TIE) * best.2 {
                (PeakLocation::Interior, refined_position(&profile, k_max, a_over_b), interior)
            } else {
                best
            };
            ModeProperties {
                stiffness,
                contact_stiffness: 0.5 * stiffness,
                max_at,
                r_max,
                peak_to_mean: peak,
                tractions: CandidateTractions {
                    center: cand[0] * per_load,
                    contact_edge_inner: cand[1] * per_load,
                    contact_edge_outer: cand[2] * per_load,
                    cement_edge: cand[3] * per_load,
                    interior: interior * per_load,
                },
                inner_load_fraction: if has_contact { acc.inner_load_fraction[i] } else { 0.0 },
            }
        };
        Ok(BondProperties {
            normal: props(0, Mode::Normal),
            shear: props(1, Mode::Shear),
            torsion: props(2, Mode::Torsion),
            bending: props(3, Mode::Bending),
        })
    }

    /// The held-out interpolation error of the table for `geometry`'s kind.
    pub fn interpolation_error(&self, geometry: Geometry) -> &InterpolationError {
        match geometry {
            Geometry::PointContact => &self.payload.error_point,
            Geometry::Precompacted { .. } => &self.payload.error_precompacted,
            Geometry::Separated { .. } => &self.payload.error_separated,
        }
    }
}

fn precompacted(b: f64, t: f64) -> Geometry {
    if t == 0.0 {
        Geometry::PointContact
    } else {
        Geometry::Precompacted { contact_radius: t * b }
    }
}

fn in_range(what: &str, v: f64, lo: f64, hi: f64) -> Result<(), TableError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(TableError::OutOfRange(format!("{what} = {v:e} outside the table's [{lo:e}, {hi:e}]")))
    }
}

/// The position (r/b) of an interior maximum at sample `k` of the tractions `profile`: the
/// vertex of the parabola through it and its neighbours in the same segment (the sample itself
/// at a segment's end).
fn refined_position(profile: &[f64; PROFILE_SAMPLES], k: usize, a: f64) -> f64 {
    let x = |k: usize| sample_position(a, k);
    let first = if k < PROFILE_INNER { 0 } else { PROFILE_INNER };
    let last = if k < PROFILE_INNER { PROFILE_INNER - 1 } else { PROFILE_SAMPLES - 1 };
    if k == first || k == last {
        return x(k);
    }
    let (x0, x1, x2) = (x(k - 1), x(k), x(k + 1));
    let (y0, y1, y2) = (profile[k - 1], profile[k], profile[k + 1]);
    let num = (x1 - x0).powi(2) * (y1 - y2) - (x1 - x2).powi(2) * (y1 - y0);
    let den = (x1 - x0) * (y1 - y2) - (x1 - x2) * (y1 - y0);
    if den.abs() > 0.0 {
        (x1 - 0.5 * num / den).clamp(x0, x2)
    } else {
        x1
    }
}

/// Weighted sums over a stencil. Candidate tractions, which span decades, are interpolated in
/// `ln|·|` (with their sign) where every stencil value is non-zero, linearly otherwise (the
/// torsion and bending tractions vanish at the centre).
struct Accumulator {
    log_ratio: [f64; 4],
    linear: [[f64; 4]; 4],
    log_abs: [[f64; 4]; 4],
    any_zero: [[bool; 4]; 4],
    sign: [[f64; 4]; 4],
    /// interpolated |traction| / [`profile_references`] at the inner then the outer samples
    profile: [[f64; PROFILE_SAMPLES]; 4],
    inner_load_fraction: [f64; 4],
}

impl Default for Accumulator {
    fn default() -> Self {
        Self {
            log_ratio: [0.0; 4],
            linear: [[0.0; 4]; 4],
            log_abs: [[0.0; 4]; 4],
            any_zero: [[false; 4]; 4],
            sign: [[0.0; 4]; 4],
            profile: [[0.0; PROFILE_SAMPLES]; 4],
            inner_load_fraction: [0.0; 4],
        }
    }
}

impl Accumulator {
    /// The interpolated |traction| samples of mode `i` (normalised like the candidates), given
    /// the interpolated candidates, and the index of the largest (in the inner segment only
    /// with a direct contact).
    fn profile_tractions(
        &self,
        i: usize,
        candidates: &[f64; 4],
        rotational: bool,
        has_contact: bool,
    ) -> ([f64; PROFILE_SAMPLES], usize) {
        let reference = profile_references(candidates, rotational, has_contact);
        let tractions: [f64; PROFILE_SAMPLES] = std::array::from_fn(|k| self.profile[i][k] * reference[k]);
        let first = if has_contact { 0 } else { PROFILE_INNER };
        let k_max =
            (first..PROFILE_SAMPLES).fold(first, |best, k| if tractions[k] > tractions[best] { k } else { best });
        (tractions, k_max)
    }

    fn add(&mut self, w: f64, node: &[Node; 4]) {
        for (i, n) in node.iter().enumerate() {
            self.log_ratio[i] += w * n.log_stiffness_ratio;
            for c in 0..4 {
                let v = n.candidates[c];
                self.linear[i][c] += w * v;
                if v == 0.0 {
                    self.any_zero[i][c] = true;
                } else {
                    self.log_abs[i][c] += w * v.abs().ln();
                    self.sign[i][c] += w * v.signum();
                }
            }
            for (p, v) in self.profile[i].iter_mut().zip(n.inner_profile.iter().chain(&n.outer_profile)) {
                *p += w * f64::from(*v);
            }
            self.inner_load_fraction[i] += w * n.inner_load_fraction;
        }
    }

    fn candidates(&self, i: usize) -> [f64; 4] {
        std::array::from_fn(|c| {
            let same_sign = self.sign[i][c].abs() > 0.999;
            if self.any_zero[i][c] || !same_sign {
                self.linear[i][c]
            } else {
                self.sign[i][c].signum() * self.log_abs[i][c].exp()
            }
        })
    }
}

/// A held-out query point.
#[derive(Clone, Copy, Debug)]
struct Query {
    b_over_r: f64,
    geometry: Geometry,
}

impl Query {
    fn kind(&self) -> usize {
        match self.geometry {
            Geometry::PointContact => 0,
            Geometry::Precompacted { .. } => 1,
            Geometry::Separated { .. } => 2,
        }
    }
}

/// Cell midpoints (in the interpolation coordinates): every cell in b for point contacts,
/// a checkerboard of cells for the 2D tables.
fn held_out_points(key: &TableKey) -> Vec<Query> {
    let mid_log = |g: &[f64], i: usize| (0.5 * (g[i].ln() + g[i + 1].ln())).exp();
    let mut q = Vec::new();
    for i in 0..key.b_over_r.len() - 1 {
        q.push(Query { b_over_r: mid_log(&key.b_over_r, i), geometry: Geometry::PointContact });
    }
    for i in (0..key.b_over_r.len() - 1).step_by(2) {
        let b = mid_log(&key.b_over_r, i);
        for j in (i % 4 / 2..key.a_over_b.len() - 1).step_by(2) {
            let v = 0.5 * (logit(key.a_over_b[j]) + logit(key.a_over_b[j + 1]));
            let t = 1.0 / (1.0 + (-v).exp());
            q.push(Query { b_over_r: b, geometry: Geometry::Precompacted { contact_radius: t * b } });
        }
        for j in (i % 4 / 2..key.gap_over_r.len() - 1).step_by(2) {
            q.push(Query { b_over_r: b, geometry: Geometry::Separated { half_gap: mid_log(&key.gap_over_r, j) } });
        }
    }
    q
}
