//! One recorded moment of a run, as every output sees it: the MCAP trajectory stores frames,
//! the VTK export and the Rerun viewer read them back (or take them live from the engine).
//!
//! The three message types are the JSON bodies of the MCAP channels `/particles`,
//! `/contacts` and `/series` (see `mcap_sink`); their field names are the file format.

use engine::measures::StateMeasures;
use engine::Simulation;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// Undefined quantities: serde_json writes a non-finite `f64` (an unbalanced-force ratio with
/// no contacts is NaN) as `null`; the reader takes `null` back as NaN, so no undefined value
/// makes a trajectory unreadable.
pub mod nullable {
    use serde::{Deserialize, Deserializer};

    pub fn scalar<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }

    pub fn list<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        Ok(Vec::<Option<f64>>::deserialize(d)?.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
    }

    pub fn triple<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
        Ok(<[Option<f64>; 3]>::deserialize(d)?.map(|x| x.unwrap_or(f64::NAN)))
    }
}

/// `/particles` (`cemdem.ParticleFrame`): the particle state, SI.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct ParticleMessage {
    pub step: u64,
    /// simulated time, s
    #[serde(deserialize_with = "nullable::scalar")]
    pub time: f64,
    pub ids: Vec<u64>,
    /// x0 y0 z0 x1 …, m
    #[serde(deserialize_with = "nullable::list")]
    pub positions: Vec<f64>,
    /// vx0 vy0 vz0 …, m/s
    #[serde(deserialize_with = "nullable::list")]
    pub velocities: Vec<f64>,
    /// ωx0 ωy0 ωz0 …, rad/s (empty in trajectories written before it was recorded)
    #[serde(default, deserialize_with = "nullable::list")]
    pub angular_velocities: Vec<f64>,
    /// m
    #[serde(deserialize_with = "nullable::list")]
    pub radii: Vec<f64>,
    /// net force on each grain at the frame's force call (contacts, bonds, walls, body force,
    /// after local damping), fx0 fy0 fz0 …, N (empty in trajectories written before it was
    /// recorded)
    #[serde(default, deserialize_with = "nullable::list")]
    pub forces: Vec<f64>,
    /// average stress in each grain, the symmetric part of `(1/V_i) Σ_c f_c ⊗ x_c` (engine
    /// `grain_stresses`; bond moments make the point-force sum slightly unsymmetric, the
    /// stress in the grain is symmetric), compression positive, six components per grain in
    /// Voigt order σxx σyy σzz σyz σxz σxy, Pa (empty in trajectories written before it was
    /// recorded)
    #[serde(default, deserialize_with = "nullable::list")]
    pub stresses: Vec<f64>,
    /// crushed-fragment generation, 0 = intact grain
    pub generation: Vec<u32>,
    /// id of the grain each fragment came from (0 for grains of the initial pack: ids start at 1)
    #[serde(default)]
    pub parent_ids: Vec<u64>,
    /// lower corner of the periodic cell, m
    #[serde(deserialize_with = "nullable::triple")]
    pub cell_lo: [f64; 3],
    /// edge lengths of the periodic cell (the diagonal of its matrix H), m
    #[serde(deserialize_with = "nullable::triple")]
    pub cell_lengths: [f64; 3],
    /// tilts of a sheared (triclinic) cell, LAMMPS' xy, xz, yz: the edge vectors are
    /// a = (lx, 0, 0), b = (xy, ly, 0), c = (xz, yz, lz), m (zero, and absent in older files,
    /// for a box)
    #[serde(default, deserialize_with = "nullable::triple")]
    pub cell_tilts: [f64; 3],
}

/// `/contacts` (`cemdem.ContactNetwork`): contacts (and, with cement, bonds) of a frame.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct ContactMessage {
    pub step: u64,
    #[serde(deserialize_with = "nullable::scalar")]
    pub time: f64,
    /// particle ids, id_i0 id_j0 id_i1 id_j1 …
    pub pairs: Vec<u64>,
    /// normal force of each pair, N, compression positive
    #[serde(deserialize_with = "nullable::list")]
    pub normal_force: Vec<f64>,
    /// [`BondState`] code of each pair (0: a contact without cement)
    pub bond_state: Vec<u8>,
}

/// State of a pair's cement; the codes of `ContactMessage::bond_state` and
/// `BondMessage::state` (the engine's [`engine::bonds::BondStatus`]).
pub use engine::bonds::BondStatus as BondState;

/// `/bonds` (`cemdem.BondNetwork`): every bond of a frame, intact and broken, SI.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct BondMessage {
    pub step: u64,
    #[serde(deserialize_with = "nullable::scalar")]
    pub time: f64,
    /// grain ids, id_i0 id_j0 id_i1 id_j1 …
    pub pairs: Vec<u64>,
    /// [`BondState`] code of each bond
    pub state: Vec<u8>,
    /// radius a of the direct contact when the cement set, m
    #[serde(deserialize_with = "nullable::list")]
    pub contact_radius: Vec<f64>,
    /// radius b of the cemented disk, m
    #[serde(deserialize_with = "nullable::list")]
    pub cement_radius: Vec<f64>,
    /// minimum half-gap h0 of separated grains, m
    #[serde(deserialize_with = "nullable::list")]
    pub gap: Vec<f64>,
    /// N/m of relative displacement (the contact stiffness of `cemdem contact`); 0 once broken
    #[serde(deserialize_with = "nullable::list")]
    pub normal_stiffness: Vec<f64>,
    #[serde(deserialize_with = "nullable::list")]
    pub shear_stiffness: Vec<f64>,
    /// N·m/rad of relative rotation
    #[serde(deserialize_with = "nullable::list")]
    pub twisting_stiffness: Vec<f64>,
    #[serde(deserialize_with = "nullable::list")]
    pub bending_stiffness: Vec<f64>,
}

/// `/bond_events` (`cemdem.BondEvent`): a bond that broke.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BondEventMessage {
    pub step: u64,
    #[serde(deserialize_with = "nullable::scalar")]
    pub time: f64,
    pub ids: [u64; 2],
    /// `center`, `contact_edge`, `cement_edge`, `interior`, `bond` or `grain_crushed`
    pub location: String,
    /// the failure mode: `tension`, `compression`, `shear`, `combined`, or `grain_crushed`
    #[serde(default)]
    pub failure_mode: String,
    /// the same as `failure_mode`, under the name earlier recordings used (written for
    /// readers of those; a recording that has only one of the two is read either way)
    #[serde(default)]
    pub failure: String,
    /// the cement's stress ratio when it yielded (≥ 1; 0 for a crushed grain)
    #[serde(deserialize_with = "nullable::scalar")]
    pub stress_ratio: f64,
}

impl BondEventMessage {
    pub fn from_event(e: &engine::bonds::BondEvent) -> Self {
        use engine::bonds::BreakCause;
        let (failure, stress_ratio) = match e.cause {
            BreakCause::Yield { failure, stress_ratio, .. } => (
                serde_json::to_value(failure).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default(),
                stress_ratio,
            ),
            BreakCause::GrainCrushed => ("grain_crushed".into(), 0.0),
        };
        BondEventMessage {
            step: e.step,
            time: e.time,
            ids: e.ids,
            location: e.location_name().into(),
            failure_mode: failure.clone(),
            failure,
            stress_ratio,
        }
    }

    /// Fill whichever of `failure_mode` and `failure` a recording left out from the other.
    pub fn with_both_failure_names(mut self) -> Self {
        if self.failure_mode.is_empty() {
            self.failure_mode = self.failure.clone();
        } else if self.failure.is_empty() {
            self.failure = self.failure_mode.clone();
        }
        self
    }
}

/// `/series` (`cemdem.Scalars`): the scalar measures of a frame, SI.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct SeriesMessage {
    pub step: u64,
    #[serde(deserialize_with = "nullable::scalar")]
    pub time: f64,
    /// −tr σ / 3 of the Love–Weber stress, Pa, compression positive
    #[serde(deserialize_with = "nullable::scalar")]
    pub pressure: f64,
    #[serde(deserialize_with = "nullable::scalar")]
    pub porosity: f64,
    #[serde(deserialize_with = "nullable::scalar")]
    pub coordination: f64,
    #[serde(deserialize_with = "nullable::scalar")]
    pub mechanical_coordination: f64,
    /// J
    #[serde(deserialize_with = "nullable::scalar")]
    pub kinetic_energy: f64,
    /// J
    #[serde(deserialize_with = "nullable::scalar")]
    pub elastic_energy: f64,
    #[serde(deserialize_with = "nullable::scalar")]
    pub unbalanced_force_ratio: f64,
    /// grains of the initial pack crushed so far
    pub crushed_grains: u64,
    /// fragments in the pack (generation ≥ 1)
    #[serde(default)]
    pub fragments: u64,
    pub broken_bonds: u64,
}

/// A frame: particles, the contact network, the bonds and the scalar measures at one step.
#[derive(Clone, Debug, Default)]
pub struct Frame {
    pub particles: ParticleMessage,
    pub contacts: ContactMessage,
    pub bonds: Option<BondMessage>,
    pub series: Option<SeriesMessage>,
    /// the `/stages` report (a `StageReport` as JSON) of the stage this frame ends, when it
    /// ends one (its `steps` is the frame's step); filled in by the trajectory reader
    pub stage_end: Option<serde_json::Value>,
}

fn flatten(v: &[glam::DVec3]) -> Vec<f64> {
    v.iter().flat_map(|x| [x.x, x.y, x.z]).collect()
}

impl Frame {
    /// Take a frame of a running simulation.
    pub fn capture(sim: &Simulation, m: &StateMeasures) -> Frame {
        let p = &sim.particles;
        let (step, time) = (sim.step_count, sim.time);
        let (pairs, normal_force) = sim.contact_network();
        let network = sim.bonds.network();
        let bonded: std::collections::HashSet<(u64, u64)> = network
            .ids
            .chunks_exact(2)
            .zip(&network.state)
            .filter(|(_, s)| **s == BondState::Intact as u8)
            .map(|(p, _)| (p[0].min(p[1]), p[0].max(p[1])))
            .collect();
        let bond_state = pairs
            .chunks_exact(2)
            .map(|p| if bonded.contains(&(p[0].min(p[1]), p[0].max(p[1]))) { BondState::Intact } else { BondState::Contact } as u8)
            .collect();
        let k = |m: usize| network.stiffness.iter().map(|s| s[m]).collect::<Vec<f64>>();
        let bonds = BondMessage {
            step,
            time,
            normal_stiffness: k(0),
            shear_stiffness: k(1),
            twisting_stiffness: k(2),
            bending_stiffness: k(3),
            pairs: network.ids,
            state: network.state,
            contact_radius: network.contact_radius,
            cement_radius: network.cement_radius,
            gap: network.gap,
        };
        Frame {
            particles: ParticleMessage {
                step,
                time,
                ids: p.id.clone(),
                positions: flatten(&p.position),
                velocities: flatten(&p.velocity),
                angular_velocities: flatten(&p.angular_velocity),
                radii: p.radius.clone(),
                forces: flatten(&p.force),
                stresses: sim
                    .grain_stresses()
                    .iter()
                    .flat_map(|s| {
                        let sym = |r: usize, c: usize| 0.5 * (s.col(c)[r] + s.col(r)[c]);
                        [sym(0, 0), sym(1, 1), sym(2, 2), sym(1, 2), sym(0, 2), sym(0, 1)]
                    })
                    .collect(),
                generation: p.state.iter().map(|s| u32::from(s.generation)).collect(),
                parent_ids: p.parent.clone(),
                cell_lo: sim.cell.lo.to_array(),
                cell_lengths: sim.cell.lengths().to_array(),
                cell_tilts: sim.cell.tilts().to_array(),
            },
            contacts: ContactMessage { step, time, pairs, normal_force, bond_state },
            bonds: Some(bonds),
            stage_end: None,
            series: Some(SeriesMessage {
                step,
                time,
                pressure: m.pressure,
                porosity: m.porosity,
                coordination: m.coordination,
                mechanical_coordination: m.mechanical_coordination,
                kinetic_energy: m.kinetic_energy,
                elastic_energy: m.elastic_energy,
                unbalanced_force_ratio: m.unbalanced_force_ratio,
                crushed_grains: sim.crushed_original_grains,
                fragments: p.state.iter().filter(|s| s.generation > 0).count() as u64,
                broken_bonds: m.broken_bonds as u64,
            }),
        }
    }

    pub fn len(&self) -> usize {
        self.particles.radii.len()
    }

    pub fn position(&self, i: usize) -> [f64; 3] {
        let x = &self.particles.positions[3 * i..3 * i + 3];
        [x[0], x[1], x[2]]
    }

    pub fn speed(&self, i: usize) -> f64 {
        let v = &self.particles.velocities[3 * i..3 * i + 3];
        (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
    }

    /// The contacts as particle indices of this frame (pairs naming unknown ids are skipped),
    /// with the branch vector from the first to the second particle (minimum image, m), the
    /// normal force (N) and the bond state code.
    pub fn contact_geometry(&self) -> Vec<ContactGeometry> {
        let index: HashMap<u64, usize> = self.particles.ids.iter().enumerate().map(|(i, id)| (*id, i)).collect();
        let c = &self.contacts;
        c.pairs
            .chunks_exact(2)
            .enumerate()
            .filter_map(|(k, pair)| {
                let (&a, &b) = (index.get(&pair[0])?, index.get(&pair[1])?);
                let branch = self.branch(a, b);
                Some(ContactGeometry {
                    i: a,
                    j: b,
                    branch,
                    normal_force: c.normal_force.get(k).copied().unwrap_or(0.0),
                    bond_state: c.bond_state.get(k).copied().unwrap_or(0),
                })
            })
            .collect()
    }

    /// The bonds as particle indices of this frame (bonds naming unknown ids — grains crushed
    /// since — are skipped), with their branch vector and state code.
    pub fn bond_geometry(&self) -> Vec<ContactGeometry> {
        let Some(b) = &self.bonds else { return Vec::new() };
        let index: HashMap<u64, usize> = self.particles.ids.iter().enumerate().map(|(i, id)| (*id, i)).collect();
        b.pairs
            .chunks_exact(2)
            .zip(&b.state)
            .filter_map(|(pair, state)| {
                let (&i, &j) = (index.get(&pair[0])?, index.get(&pair[1])?);
                Some(ContactGeometry { i, j, branch: self.branch(i, j), normal_force: 0.0, bond_state: *state })
            })
            .collect()
    }

    /// From particle i to particle j, minimum periodic image, m.
    pub fn branch(&self, i: usize, j: usize) -> [f64; 3] {
        let (xa, xb) = (self.position(i), self.position(j));
        self.minimum_image([xb[0] - xa[0], xb[1] - xa[1], xb[2] - xa[2]])
    }

    /// The cell's edge vectors a, b, c (the columns of H), m.
    pub fn cell_edges(&self) -> [[f64; 3]; 3] {
        let [lx, ly, lz] = self.particles.cell_lengths;
        let [xy, xz, yz] = self.particles.cell_tilts;
        [[lx, 0.0, 0.0], [xy, ly, 0.0], [xz, yz, lz]]
    }

    /// The cell's corners `lo + H s`, s ∈ {0, 1}³, bit k of the corner's index being s_k, m.
    pub fn cell_corners(&self) -> [[f64; 3]; 8] {
        let lo = self.particles.cell_lo;
        let [a, b, c] = self.cell_edges();
        std::array::from_fn(|corner| {
            let s = [corner & 1, (corner >> 1) & 1, (corner >> 2) & 1].map(|b| b as f64);
            std::array::from_fn(|k| lo[k] + s[0] * a[k] + s[1] * b[k] + s[2] * c[k])
        })
    }

    /// The minimum periodic image of a separation `d` in the (possibly sheared) cell: `d − H
    /// round(H⁻¹ d)`, the fractional coordinates by back substitution on the
    /// upper-triangular H as the engine computes them (`PeriodicCell::minimum_image`). An
    /// axis of zero length is not periodic.
    pub fn minimum_image(&self, d: [f64; 3]) -> [f64; 3] {
        let [lx, ly, lz] = self.particles.cell_lengths;
        let [xy, xz, yz] = self.particles.cell_tilts;
        let over = |x: f64, l: f64| if l > 0.0 { x / l } else { 0.0 };
        let z = over(d[2], lz);
        let y = over(d[1] - yz * z, ly);
        let x = over(d[0] - xy * y - xz * z, lx);
        let (nx, ny, nz) = (x.round(), y.round(), z.round());
        [d[0] - lx * nx - xy * ny - xz * nz, d[1] - ly * ny - yz * nz, d[2] - lz * nz]
    }

    /// [`Frame::grain_pressure_of`] with this frame's contacts.
    #[cfg(test)]
    pub fn grain_pressure(&self) -> Vec<f64> {
        self.grain_pressure_of(&self.contact_geometry())
    }

    /// Mean stress in each grain from the frame's contacts (`contact_geometry`), Pa,
    /// compression positive (`F_n` signed, compression positive):
    /// `p_i = (1 / 3V_i) Σ_c F_n,c ℓ_i,c`, with `V_i = 4πR_i³/3` and `ℓ_i,c` the distance from the
    /// grain's centre to the contact point (the middle of the overlap, `R_i − δ/2`). This is
    /// the trace of the grain's average stress tensor `(1/V_i) Σ_c x_c ⊗ f_c`; tangential
    /// forces are normal to `x_c` and do not enter it. Summed over grains,
    /// `Σ_i p_i V_i = V_cell · p` with `p` the Love–Weber pressure of the pack.
    pub fn grain_pressure_of(&self, contacts: &[ContactGeometry]) -> Vec<f64> {
        let r = &self.particles.radii;
        let mut sum = vec![0.0; r.len()];
        for c in contacts {
            let d = (c.branch[0].powi(2) + c.branch[1].powi(2) + c.branch[2].powi(2)).sqrt();
            let half_overlap = 0.5 * (r[c.i] + r[c.j] - d);
            sum[c.i] += c.normal_force * (r[c.i] - half_overlap);
            sum[c.j] += c.normal_force * (r[c.j] - half_overlap);
        }
        sum.iter().zip(r).map(|(s, &ri)| s / (4.0 * std::f64::consts::PI * ri.powi(3))).collect()
    }
}

/// The 12 edges of the cell's outline as pairs of [`Frame::cell_corners`] indices (corners that
/// differ in one bit).
pub const CELL_EDGES: [[usize; 2]; 12] =
    [[0, 1], [0, 2], [0, 4], [1, 3], [1, 5], [2, 3], [2, 6], [3, 7], [4, 5], [4, 6], [5, 7], [6, 7]];

/// Two grains (ids 7 and 9, R = 0.06) in contact in a unit cell with the given tilts: the
/// frame the output unit tests share.
#[cfg(test)]
pub(crate) fn two_grains(positions: Vec<f64>, tilts: [f64; 3]) -> Frame {
    Frame {
        particles: ParticleMessage {
            ids: vec![7, 9],
            positions,
            velocities: vec![0.0; 6],
            radii: vec![0.06; 2],
            generation: vec![0; 2],
            cell_lengths: [1.0; 3],
            cell_tilts: tilts,
            ..Default::default()
        },
        contacts: ContactMessage {
            pairs: vec![7, 9],
            normal_force: vec![1.0],
            bond_state: vec![0],
            ..Default::default()
        },
        ..Default::default()
    }
}

/// One contact of a frame in particle indices.
#[derive(Clone, Copy, Debug)]
pub struct ContactGeometry {
    pub i: usize,
    pub j: usize,
    /// from particle i to particle j (minimum periodic image), m
    pub branch: [f64; 3],
    pub normal_force: f64,
    pub bond_state: u8,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bond event is written with its failure mode under both names, and a recording that
    /// has only one of them (earlier recordings: `failure`) reads back with both.
    #[test]
    fn a_bond_event_carries_its_failure_mode_under_both_names() {
        let written = BondEventMessage {
            step: 7,
            time: 1e-6,
            ids: [3, 9],
            location: "center".into(),
            failure_mode: "tension".into(),
            failure: "tension".into(),
            stress_ratio: 1.01,
        };
        let json = serde_json::to_value(&written).unwrap();
        assert_eq!(json["failure_mode"], "tension");
        assert_eq!(json["failure"], "tension");
        for only in ["failure", "failure_mode"] {
            let mut old = json.clone();
            old.as_object_mut().unwrap().remove(if only == "failure" { "failure_mode" } else { "failure" });
            let read: BondEventMessage = serde_json::from_value(old).unwrap();
            assert_eq!(read.with_both_failure_names(), written, "a recording with only `{only}`");
        }
    }

    /// A grain squeezed by six equal contacts: p = 6 F ℓ / (3 · 4πR³/3).
    #[test]
    fn grain_pressure_of_six_equal_contacts_is_the_hand_value() {
        let (radius, overlap, force) = (1e-3, 1e-6, 5.0);
        let d = 2.0 * radius - overlap;
        let mut positions = vec![0.0, 0.0, 0.0];
        let mut pairs = Vec::new();
        for (k, axis) in
            [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]
                .iter()
                .enumerate()
        {
            positions.extend(axis.iter().map(|a| a * d));
            pairs.extend([0, k as u64 + 1]);
        }
        let n = 7;
        let frame = Frame {
            particles: ParticleMessage {
                ids: (0..n as u64).collect(),
                positions,
                velocities: vec![0.0; 3 * n],
                radii: vec![radius; n],
                generation: vec![0; n],
                cell_lengths: [1.0; 3],
                ..Default::default()
            },
            contacts: ContactMessage {
                pairs,
                normal_force: vec![force; 6],
                bond_state: vec![0; 6],
                ..Default::default()
            },
            bonds: None,
            series: None,
            stage_end: None,
        };
        let p = frame.grain_pressure();
        let lever = radius - overlap / 2.0;
        let expected = 6.0 * force * lever / (4.0 * std::f64::consts::PI * radius.powi(3));
        assert!((p[0] / expected - 1.0).abs() < 1e-14, "{} vs {expected}", p[0]);
        let outer = force * lever / (4.0 * std::f64::consts::PI * radius.powi(3));
        assert!(p[1..].iter().all(|x| (x / outer - 1.0).abs() < 1e-14));
    }

    /// Σ_i p_i V_i = V_cell · p: the grains' mean stresses add up to the Love–Weber pressure
    /// that the engine computes from the full contact forces (shared bench pack, after some
    /// steps so that tangential forces and damping are present).
    #[test]
    fn grain_pressures_add_up_to_the_love_weber_pressure() {
        use engine::contact::HertzMindlin;
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/bench/packs/pack_10000.txt");
        let pack = engine::Pack::read(std::path::Path::new(path)).expect("the shared bench pack");
        let b = crate::bench_cmd::BenchPhysics::default();
        let mut sim = Simulation::new(
            &pack,
            b.density,
            HertzMindlin::new(b.young, b.poisson, b.restitution, b.friction),
            b.time_step,
            b.skin,
        );
        for _ in 0..299 {
            sim.step();
        }
        sim.step_recorded();
        let m = sim.measures();
        let f = Frame::capture(&sim, &m);
        let volume_weighted: f64 = f
            .grain_pressure()
            .iter()
            .zip(&f.particles.radii)
            .map(|(p, r)| p * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3))
            .sum();
        let expected = m.volume * m.pressure;
        assert!(m.contacts > 1000 && m.pressure > 0.0);
        assert!((volume_weighted / expected - 1.0).abs() < 1e-9, "{volume_weighted} vs {expected}");
    }

    /// Contacts across a periodic face use the minimum image.
    #[test]
    fn contact_branch_uses_the_minimum_image() {
        let frame = two_grains(vec![0.05, 0.5, 0.5, 0.95, 0.5, 0.5], [0.0; 3]);
        let c = frame.contact_geometry();
        assert_eq!(c.len(), 1);
        assert!((c[0].branch[0] + 0.1).abs() < 1e-12, "{:?}", c[0].branch);
    }
}
