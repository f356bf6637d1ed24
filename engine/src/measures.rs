//! Stress and state measures of a pack.

use crate::bonds::NO_BOND;
use crate::contact::bond::bond_energy;
use crate::contact::hertz::energy as hertz_energy;
use crate::pair_loop::PairRecord;
use crate::Simulation;
use glam::{DMat3, DVec3};
use serde::Serialize;

/// Snapshot of the state (SI). Stress in the geomechanics convention: compression positive.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct StateMeasures {
    /// Love–Weber contact stress `σ = (1/V) Σ_c f_c ⊗ d_c` (f on i, d = x_i − x_j), Pa,
    /// rows: [σxx σxy σxz], ...; compression positive
    pub stress: [[f64; 3]; 3],
    /// `tr σ / 3`, Pa
    pub pressure: f64,
    /// von Mises deviatoric stress `q = √(3/2 s:s)`, `s` the deviator of the symmetrised
    /// stress, Pa (zero under a hydrostatic state)
    pub deviatoric_stress: f64,
    /// `1 − Σ V_particle / V_cell`
    pub porosity: f64,
    /// `2 C / N`
    pub coordination: f64,
    /// `(2C − N₁)/(N − N₀ − N₁)` (Thornton): rattlers with 0 or 1 contacts excluded
    pub mechanical_coordination: f64,
    pub contacts: usize,
    /// translational + rotational, J
    pub kinetic_energy: f64,
    pub translational_kinetic_energy: f64,
    /// Hertz normal + tangential spring energy, J
    pub elastic_energy: f64,
    /// mean |net force| over mean |contact force| (PFC's and YADE's unbalanced force), from
    /// the raw forces before local damping; NaN when the pack has no contact
    pub unbalanced_force_ratio: f64,
    pub volume: f64,
    /// intact cemented bonds (they count among the contacts)
    pub bonds: usize,
    /// bonds broken so far
    pub broken_bonds: usize,
    /// of the broken bonds, those whose cracked cement stays between the grains and carries
    /// compression (`after_failure = "confined"`)
    #[serde(default)]
    pub cracked_bonds: usize,
}

pub(crate) fn mat_to_array(m: DMat3) -> [[f64; 3]; 3] {
    // DMat3 is column-major: row r = (x_axis[r], y_axis[r], z_axis[r])
    let c = m.to_cols_array_2d();
    [[c[0][0], c[1][0], c[2][0]], [c[0][1], c[1][1], c[2][1]], [c[0][2], c[1][2], c[2][2]]]
}

/// `q = √(3/2 s:s)` of a stress given as rows (symmetrised), Pa.
#[allow(clippy::needless_range_loop)] // the tensor's indices a, b
pub fn von_mises(stress: &[[f64; 3]; 3]) -> f64 {
    let p = (stress[0][0] + stress[1][1] + stress[2][2]) / 3.0;
    let mut ss = 0.0;
    for a in 0..3 {
        for b in 0..3 {
            let s = 0.5 * (stress[a][b] + stress[b][a]) - if a == b { p } else { 0.0 };
            ss += s * s;
        }
    }
    (1.5 * ss).sqrt()
}

/// The measures of a state, from the pair records of its last recorded force call.
impl Simulation {
    /// The pair records of the last force call, which must have been recorded (a set-up
    /// call, or [`step_recorded`](Self::step_recorded) as the last step).
    pub(crate) fn records(&self) -> &[PairRecord] {
        assert_eq!(
            self.records_step,
            Some(self.step_count),
            "measures read the pair forces of the last step: make it a step_recorded()"
        );
        &self.records
    }

    /// Love–Weber contact stress tensor `σ = (1/V) Σ_c f_c ⊗ d_c` over the touching pairs
    /// (compression positive), Pa, from the last force call. Like every measure it reads the
    /// pair records: the last step must have been a [`step_recorded`](Self::step_recorded)
    /// (or no step since construction or [`set_walls`](Self::set_walls)); it panics otherwise.
    pub fn contact_stress(&self) -> DMat3 {
        let mut s = DMat3::ZERO;
        for (_, _, d, o) in self.touching_pairs() {
            let f = o.force_on_i;
            s += DMat3::from_cols(f * d.x, f * d.y, f * d.z);
        }
        s * (1.0 / self.cell.volume())
    }

    /// The pairs touching at the last recorded force call, in pair-slot order: owner and
    /// partner indices, the minimum-image separation `x_i − x_j` and the record.
    fn touching_pairs(&self) -> impl Iterator<Item = (usize, usize, DVec3, &PairRecord)> + '_ {
        let (records, p, nl) = (self.records(), &self.particles, &self.neighbors);
        records[..nl.pairs()].iter().enumerate().filter(|(_, o)| o.touching()).map(move |(k, o)| {
            let (i, j) = (nl.owner[k] as usize, nl.partner[k] as usize);
            (i, j, self.cell.minimum_image(p.position[i] - p.position[j]), o)
        })
    }

    /// Average stress in each grain, `σ_i = (1/V_i) Σ_c f_c ⊗ x_c` (Pa, compression positive,
    /// the convention of [`contact_stress`](Self::contact_stress)): `V_i = 4πR_i³/3`, the sum runs
    /// over the grain's contacts and bonds at the last recorded force call, `x_c` is the
    /// vector from the grain's centre to the contact point (the recorded lever arm along the
    /// branch) and `f_c` the force the partner exerts, normal and tangential. By the
    /// divergence theorem this is the volume average of the stress inside an elastic grain in
    /// equilibrium (Love 1927; Christoffersen, Mehrabadi & Nemat-Nasser 1981). Contacts with
    /// container walls enter with the wall force re-evaluated from the stored shear history
    /// (nothing advances). Summed over grains, `Σ_i V_i σ_i = V_cell σ` with `σ` the
    /// Love–Weber contact stress of the pack (the contact point splits each branch vector).
    /// Element `(r, c)` is `Σ f_r x_c`; a bond carrying a moment makes it slightly
    /// unsymmetric, so all nine components are returned.
    pub fn grain_stresses(&self) -> Vec<DMat3> {
        let p = &self.particles;
        let mut sum = vec![DMat3::ZERO; p.len()];
        let outer = |f: DVec3, x: DVec3| DMat3::from_cols(f * x.x, f * x.y, f * x.z);
        for (i, j, d, o) in self.touching_pairs() {
            let distance = d.length();
            let n = d / distance;
            // contact point: lever_i from i towards j, the rest of the branch from j
            sum[i] += outer(o.force_on_i, n * o.lever_i);
            sum[j] += outer(o.force_on_i, n * (distance - o.lever_i));
        }
        for (wall, hist) in self.walls.iter().zip(&p.wall_history) {
            for i in 0..p.len() {
                if let Some((overlap, normal)) = wall.contact(p.position[i], p.radius[i]) {
                    let mut xi = hist[i];
                    let (f, _) = crate::walls::wall_force(
                        &self.law,
                        overlap,
                        normal,
                        p.radius[i],
                        p.mass[i],
                        p.velocity[i],
                        p.angular_velocity[i],
                        &mut xi,
                        self.dt,
                        false,
                    );
                    // the wall normal points from the wall into the grain (as a partner's
                    // branch); the contact point sits in the middle of the overlap
                    sum[i] += outer(f, normal * (p.radius[i] - 0.5 * overlap));
                }
            }
        }
        sum.iter().zip(&p.radius).map(|(s, r)| *s * (3.0 / (4.0 * std::f64::consts::PI * r.powi(3)))).collect()
    }

    /// `−tr σ/3` of the contact stress in the mechanics convention = `tr σ/3` here, Pa.
    pub fn pressure(&self) -> f64 {
        let s = self.contact_stress();
        (s.x_axis.x + s.y_axis.y + s.z_axis.z) / 3.0
    }

    /// Contacts (pairs touching at the last force call) and per-particle contact counts.
    fn contact_counts(&self) -> (usize, Vec<u32>) {
        let records = self.records();
        let nl = &self.neighbors;
        let mut counts = vec![0u32; self.particles.len()];
        let mut c = 0;
        for k in 0..nl.pairs() {
            if records[k].touching() {
                c += 1;
                counts[nl.owner[k] as usize] += 1;
                counts[nl.partner[k] as usize] += 1;
            }
        }
        (c, counts)
    }

    /// Stress, pressure, porosity, coordination (all and mechanical, without rattlers), kinetic
    /// and elastic energies and the unbalanced-force ratio of the current state (the last step
    /// must have been recorded, see [`contact_stress`](Self::contact_stress)).
    pub fn measures(&self) -> StateMeasures {
        let p = &self.particles;
        let n = p.len();
        let stress = self.contact_stress();
        let pressure = (stress.x_axis.x + stress.y_axis.y + stress.z_axis.z) / 3.0;
        let (contacts, counts) = self.contact_counts();
        let n0 = counts.iter().filter(|c| **c == 0).count();
        let n1 = counts.iter().filter(|c| **c == 1).count();
        let solid = p.solid_volume();
        let volume = self.cell.volume();
        let mut ke_t = 0.0;
        let mut ke_r = 0.0;
        for i in 0..n {
            ke_t += 0.5 * p.mass[i] * p.velocity[i].length_squared();
            ke_r += 0.5 / p.inv_inertia[i] * p.angular_velocity[i].length_squared();
        }
        let nl = &self.neighbors;
        let records = self.records();
        let mut elastic = 0.0;
        let mut contact_force_sum = 0.0;
        for (k, o) in records[..nl.pairs()].iter().enumerate() {
            if !o.touching() {
                continue;
            }
            contact_force_sum += o.force_on_i.length();
            if let Some(&b) = nl.bond.get(k).filter(|b| **b != NO_BOND) {
                // a bond: its springs, the preload's work and the Hertz energy it set with
                let (b, bonds) = (b as usize, &self.bonds);
                let (i, j) = (nl.owner[k] as usize, nl.partner[k] as usize);
                let r = self.cell.minimum_image(p.position[i] - p.position[j]).length();
                elastic += bonds.geometry[b].formed_energy + bond_energy(&bonds.state.get(b), &bonds.constants(b), r);
                continue;
            }
            let (i, j) = (nl.owner[k] as usize, nl.partner[k] as usize);
            let (ri, rj) = (p.radius[i], p.radius[j]);
            let d = self.cell.minimum_image(p.position[i] - p.position[j]).length();
            let delta = (ri + rj - d).max(0.0);
            let r_eff = ri * rj / (ri + rj);
            elastic += hertz_energy(self.law.e_eff, r_eff, delta);
            let kt = 8.0 * self.law.g_eff * (r_eff * delta).sqrt();
            elastic += 0.5 * kt * nl.history[k].length_squared();
        }
        // PFC's and YADE's unbalancedForce: mean |net force| over mean |contact force|, from
        // the raw forces (local damping rewrites them and would bias the ratio)
        let net = self.raw_net_force;
        let unbalanced = if contacts > 0 { (net / n as f64) / (contact_force_sum / contacts as f64) } else { f64::NAN };
        let mech = if n > n0 + n1 { (2.0 * contacts as f64 - n1 as f64) / (n - n0 - n1) as f64 } else { 0.0 };
        let rows = mat_to_array(stress);
        StateMeasures {
            stress: rows,
            pressure,
            deviatoric_stress: crate::measures::von_mises(&rows),
            porosity: 1.0 - (solid + self.fines_volume) / volume,
            coordination: 2.0 * contacts as f64 / n as f64,
            mechanical_coordination: mech,
            contacts,
            kinetic_energy: ke_t + ke_r,
            translational_kinetic_energy: ke_t,
            elastic_energy: elastic,
            unbalanced_force_ratio: unbalanced,
            volume,
            bonds: self.bonds.intact(),
            broken_bonds: self.bonds.broken.len(),
            cracked_bonds: self.bonds.cracked_count(),
        }
    }

    /// Touching pairs as particle ids `[i0, j0, i1, j1, …]` and their normal forces, N,
    /// compression positive (a damped contact that is separating fast can pull: negative).
    pub fn contact_network(&self) -> (Vec<u64>, Vec<f64>) {
        let records = self.records();
        let p = &self.particles;
        let nl = &self.neighbors;
        let mut pairs = Vec::new();
        let mut forces = Vec::new();
        for (k, o) in records[..nl.pairs()].iter().enumerate() {
            if !o.touching() {
                continue;
            }
            let (i, j) = (nl.owner[k] as usize, nl.partner[k] as usize);
            let d = self.cell.minimum_image(p.position[i] - p.position[j]);
            pairs.extend([p.id[i], p.id[j]]);
            forces.push(o.force_on_i.dot(d.normalize()));
        }
        (pairs, forces)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Uniaxial stress σ: q = σ; hydrostatic: q = 0; pure shear τ: q = √3 τ.
    #[test]
    fn von_mises_of_uniaxial_hydrostatic_and_shear_stress() {
        assert!((von_mises(&[[2.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]) - 2.0).abs() < 1e-15);
        assert!(von_mises(&[[5.0, 0.0, 0.0], [0.0, 5.0, 0.0], [0.0, 0.0, 5.0]]).abs() < 1e-15);
        let t = von_mises(&[[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]);
        assert!((t - 3f64.sqrt()).abs() < 1e-15);
    }
}
