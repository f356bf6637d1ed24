//! Structure-of-arrays particle store.
//!
//! Identity: every grain has a stable id (`u64`, unique in a run); a fragment of a crushed
//! grain gets a new id and records its parent's. Indices are positions in the arrays and
//! change when the store is re-sorted, or grains are inserted or removed; anything that must
//! survive those (pair state: shear history, bonds) is keyed by ids ([`crate::pair_state`]).
//!
//! One path edits the arrays: [`Particles::push`], [`Particles::remove`] and
//! [`Particles::permute`] move every per-particle array together (a new array must be added
//! to all three and to [`Particles::bytes`]; the `every_array_moves_together` test lists them).

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Per-particle state flags.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ParticleState {
    /// times this grain's lineage has been crushed (fragment generation); 0 = intact grain
    pub generation: u8,
}

/// Id of "no parent" (an original grain).
pub const NO_PARENT: u64 = 0;

/// A grain to insert: what is not derived from density and radius.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NewGrain {
    pub id: u64,
    pub parent: u64,
    pub generation: u8,
    pub position: DVec3,
    pub velocity: DVec3,
    pub angular_velocity: DVec3,
    pub radius: f64,
    /// kg/m³
    pub density: f64,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Particles {
    pub position: Vec<DVec3>,
    pub velocity: Vec<DVec3>,
    pub angular_velocity: Vec<DVec3>,
    pub force: Vec<DVec3>,
    pub torque: Vec<DVec3>,
    pub radius: Vec<f64>,
    pub mass: Vec<f64>,
    pub inv_mass: Vec<f64>,
    /// moment of inertia of a solid sphere, 0.4 m r²
    pub inv_inertia: Vec<f64>,
    pub material: Vec<u16>,
    pub state: Vec<ParticleState>,
    /// stable identity (1-based in pack files)
    pub id: Vec<u64>,
    /// id of the grain this one is a fragment of ([`NO_PARENT`] for original grains)
    pub parent: Vec<u64>,
    /// shear history of each (wall, particle): `wall_history[w][i]`, m
    pub wall_history: Vec<Vec<DVec3>>,
}

fn sphere_mass(radius: f64, density: f64) -> f64 {
    4.0 / 3.0 * std::f64::consts::PI * radius * radius * radius * density
}

impl Particles {
    /// Solid spheres of density `density` (kg/m³) at rest.
    pub fn from_spheres(ids: Vec<u64>, positions: Vec<DVec3>, radii: Vec<f64>, density: f64) -> Self {
        let n = positions.len();
        let mass: Vec<f64> = radii.iter().map(|r| sphere_mass(*r, density)).collect();
        Particles {
            velocity: vec![DVec3::ZERO; n],
            angular_velocity: vec![DVec3::ZERO; n],
            force: vec![DVec3::ZERO; n],
            torque: vec![DVec3::ZERO; n],
            inv_mass: mass.iter().map(|m| 1.0 / m).collect(),
            inv_inertia: mass.iter().zip(&radii).map(|(m, r)| 1.0 / (0.4 * m * r * r)).collect(),
            material: vec![0; n],
            state: vec![ParticleState::default(); n],
            parent: vec![NO_PARENT; n],
            position: positions,
            radius: radii,
            mass,
            id: ids,
            wall_history: Vec::new(),
        }
    }

    pub fn len(&self) -> usize {
        self.position.len()
    }

    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// Append a grain (zero force and torque, zero wall histories).
    pub fn push(&mut self, g: &NewGrain) {
        let m = sphere_mass(g.radius, g.density);
        self.position.push(g.position);
        self.velocity.push(g.velocity);
        self.angular_velocity.push(g.angular_velocity);
        self.force.push(DVec3::ZERO);
        self.torque.push(DVec3::ZERO);
        self.radius.push(g.radius);
        self.mass.push(m);
        self.inv_mass.push(1.0 / m);
        self.inv_inertia.push(1.0 / (0.4 * m * g.radius * g.radius));
        self.material.push(0);
        self.state.push(ParticleState { generation: g.generation });
        self.id.push(g.id);
        self.parent.push(g.parent);
        for w in &mut self.wall_history {
            w.push(DVec3::ZERO);
        }
    }

    /// Remove the particles whose `remove[i]` is true, keeping the others in order.
    pub fn remove(&mut self, remove: &[bool]) {
        assert_eq!(remove.len(), self.len());
        fn keep<T>(v: &mut Vec<T>, remove: &[bool]) {
            let mut k = 0;
            v.retain(|_| {
                k += 1;
                !remove[k - 1]
            });
        }
        keep(&mut self.position, remove);
        keep(&mut self.velocity, remove);
        keep(&mut self.angular_velocity, remove);
        keep(&mut self.force, remove);
        keep(&mut self.torque, remove);
        keep(&mut self.radius, remove);
        keep(&mut self.mass, remove);
        keep(&mut self.inv_mass, remove);
        keep(&mut self.inv_inertia, remove);
        keep(&mut self.material, remove);
        keep(&mut self.state, remove);
        keep(&mut self.id, remove);
        keep(&mut self.parent, remove);
        for w in &mut self.wall_history {
            keep(w, remove);
        }
    }

    /// Re-order: the particle at new index `k` is the one at old index `order[k]` (`order`
    /// is a permutation).
    pub fn permute(&mut self, order: &[usize]) {
        assert_eq!(order.len(), self.len());
        fn apply<T: Copy>(v: &mut Vec<T>, order: &[usize]) {
            *v = order.iter().map(|&i| v[i]).collect();
        }
        apply(&mut self.position, order);
        apply(&mut self.velocity, order);
        apply(&mut self.angular_velocity, order);
        apply(&mut self.force, order);
        apply(&mut self.torque, order);
        apply(&mut self.radius, order);
        apply(&mut self.mass, order);
        apply(&mut self.inv_mass, order);
        apply(&mut self.inv_inertia, order);
        apply(&mut self.material, order);
        apply(&mut self.state, order);
        apply(&mut self.id, order);
        apply(&mut self.parent, order);
        for w in &mut self.wall_history {
            apply(w, order);
        }
    }

    /// Index of each id (ids are unique).
    pub fn index_of_ids(&self) -> std::collections::HashMap<u64, usize> {
        self.id.iter().enumerate().map(|(i, id)| (*id, i)).collect()
    }

    /// The largest id in the store (0 when empty): new ids are issued above it.
    pub fn max_id(&self) -> u64 {
        self.id.iter().copied().max().unwrap_or(0)
    }

    /// The grains' volume, Σ 4πR³/3 (m³; overlaps counted twice, as porosity counts them).
    pub fn solid_volume(&self) -> f64 {
        self.radius.iter().map(|r| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3)).sum()
    }

    /// Bytes held by the per-particle arrays.
    pub fn bytes(&self) -> usize {
        use std::mem::size_of;
        self.position.capacity() * size_of::<DVec3>() * 5
            + self.radius.capacity() * size_of::<f64>() * 4
            + self.material.capacity() * size_of::<u16>()
            + self.state.capacity() * size_of::<ParticleState>()
            + (self.id.capacity() + self.parent.capacity()) * size_of::<u64>()
            + self.wall_history.iter().map(|w| w.capacity() * size_of::<DVec3>()).sum::<usize>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn three() -> Particles {
        let mut p =
            Particles::from_spheres(vec![10, 20, 30], vec![DVec3::X, DVec3::Y, DVec3::Z], vec![1.0, 2.0, 3.0], 1000.0);
        p.wall_history = vec![vec![DVec3::splat(1.0), DVec3::splat(2.0), DVec3::splat(3.0)]];
        for i in 0..3 {
            let x = i as f64;
            p.velocity[i] = DVec3::splat(x + 0.1);
            p.angular_velocity[i] = DVec3::splat(x + 0.2);
            p.force[i] = DVec3::splat(x + 0.3);
            p.torque[i] = DVec3::splat(x + 0.4);
            p.material[i] = i as u16;
            p.state[i].generation = i as u8;
            p.parent[i] = 100 + i as u64;
        }
        p
    }

    /// Every array follows a permutation, a removal and an insertion; the particle with a
    /// given id keeps every value it had.
    #[test]
    fn every_array_moves_together() {
        let p = three();
        let row = |p: &Particles, id: u64| {
            let i = p.id.iter().position(|x| *x == id).unwrap();
            (
                (p.position[i], p.velocity[i], p.angular_velocity[i], p.force[i], p.torque[i]),
                (p.radius[i], p.mass[i], p.inv_mass[i], p.inv_inertia[i]),
                (p.material[i], p.state[i], p.parent[i], p.wall_history[0][i]),
            )
        };
        let mut q = p.clone();
        q.permute(&[2, 0, 1]);
        assert_eq!(q.id, vec![30, 10, 20]);
        q.remove(&[false, true, false]);
        assert_eq!(q.id, vec![30, 20]);
        for id in [20, 30] {
            assert_eq!(row(&q, id), row(&p, id));
        }
        q.push(&NewGrain {
            id: 40,
            parent: 30,
            generation: 1,
            position: DVec3::ONE,
            velocity: DVec3::ZERO,
            angular_velocity: DVec3::ZERO,
            radius: 0.5,
            density: 1000.0,
        });
        assert_eq!(q.len(), 3);
        assert_eq!(q.wall_history[0].len(), 3);
        assert_eq!((q.parent[2], q.state[2].generation, q.max_id()), (30, 1, 40));
        assert!((q.mass[2] - sphere_mass(0.5, 1000.0)).abs() < 1e-12);
    }
}
