//! The time-stepper.

use crate::cell::PeriodicCell;
use crate::contact::hertz::energy as hertz_energy;
use crate::contact::{HertzMindlin, PairConstants, PairInput, PairOutput};
use crate::measures::{mat_to_array, StateMeasures};
use crate::neighbor::NeighborList;
use crate::pack::Pack;
use crate::particles::Particles;
use glam::{DMat3, DVec3};
use rayon::prelude::*;
use serde::Serialize;
use std::time::{Duration, Instant};

/// Wall-clock time per stage of the step, and counters.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct StepTimers {
    pub neighbor_seconds: f64,
    pub force_seconds: f64,
    pub integration_seconds: f64,
    pub neighbor_builds: u64,
    pub steps: u64,
}

/// Optional physics, hoisted out of the loops (a disabled option costs nothing).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Options {
    /// Cundall's local non-viscous damping coefficient α ∈ [0, 1) (0: off)
    pub local_damping: f64,
    /// body acceleration, m/s² (zero: off)
    pub gravity: DVec3,
    /// rolling-resistance coefficient μ_r (constant directional torque; 0: off)
    pub rolling_friction: f64,
}

pub struct Simulation {
    pub particles: Particles,
    pub cell: PeriodicCell,
    pub law: HertzMindlin,
    pub neighbors: NeighborList,
    /// time step, s
    pub dt: f64,
    pub time: f64,
    pub step_count: u64,
    /// strain rate of the cell axes (set by a servo), 1/s
    pub strain_rate: DVec3,
    pub options: Options,
    pub timers: StepTimers,
    /// per-pair force call output (force on i, n × F_t, lever arms)
    pair_out: Vec<PairOutput>,
    /// per-pair damping prefactors `(γ_n, γ_t)/√a`, refreshed at every neighbour build (the
    /// radius sum and R* are recomputed from the cached radii: less to stream per step)
    pair_damping: Vec<[f64; 2]>,
    /// rigid walls (container scenes); none in periodic compaction
    pub walls: Vec<crate::walls::Wall>,
    /// shear history of each (wall, particle)
    wall_history: Vec<Vec<DVec3>>,
}

/// Particle order along a cell grid (z, y, x), so that neighbours sit close in memory.
fn spatial_order(pack: &Pack) -> Vec<usize> {
    let r_max = pack.radii.iter().cloned().fold(0.0, f64::max);
    let cell = &pack.cell;
    let dims = (cell.lengths / (2.0 * r_max)).floor().max(DVec3::ONE);
    let key = |p: DVec3| {
        let s = (cell.wrap(p) - cell.lo) / cell.lengths * dims;
        let c = |v: f64, m: f64| (v.min(m - 1.0).max(0.0)) as u64;
        (c(s.z, dims.z) * dims.y as u64 + c(s.y, dims.y)) * dims.x as u64 + c(s.x, dims.x)
    };
    let mut order: Vec<usize> = (0..pack.positions.len()).collect();
    order.sort_by_key(|&i| (key(pack.positions[i]), i));
    order
}

fn secs(d: Duration) -> f64 {
    d.as_secs_f64()
}

impl Simulation {
    pub fn new(pack: &Pack, density: f64, law: HertzMindlin, dt: f64, skin: f64) -> Self {
        let order = spatial_order(pack);
        let particles = Particles::from_spheres(
            order.iter().map(|&i| pack.ids[i]).collect(),
            order.iter().map(|&i| pack.positions[i]).collect(),
            order.iter().map(|&i| pack.radii[i]).collect(),
            density,
        );
        let mut s = Simulation {
            particles,
            cell: pack.cell,
            law,
            neighbors: NeighborList::new(skin),
            dt,
            time: 0.0,
            step_count: 0,
            strain_rate: DVec3::ZERO,
            options: Options::default(),
            timers: StepTimers::default(),
            pair_out: Vec::new(),
            pair_damping: Vec::new(),
            walls: Vec::new(),
            wall_history: Vec::new(),
        };
        for p in s.particles.position.iter_mut() {
            *p = s.cell.wrap(*p);
        }
        s.rebuild_neighbors();
        s.compute_forces(false);
        s
    }

    /// Rayleigh time step `T_R = π r_min √(ρ/G) / (0.1631ν + 0.8766)` (the usual critical step
    /// of Hertzian DEM; Li et al. 2005), s.
    pub fn rayleigh_time(r_min: f64, density: f64, shear_modulus: f64, poisson: f64) -> f64 {
        std::f64::consts::PI * r_min * (density / shear_modulus).sqrt() / (0.1631 * poisson + 0.8766)
    }

    fn rebuild_neighbors(&mut self) {
        let t = Instant::now();
        self.neighbors.build(&self.cell, &self.particles.position, &self.particles.radius);
        self.pair_out.resize(self.neighbors.pairs(), PairOutput::default());
        let (p, nl, law) = (&self.particles, &self.neighbors, &self.law);
        self.pair_damping = nl
            .owner
            .par_iter()
            .zip(nl.partner.par_iter())
            .map(|(&i, &j)| {
                let (i, j) = (i as usize, j as usize);
                let k = law.constants(p.radius[i], p.radius[j], p.mass[i], p.mass[j]);
                [k.damping_n, k.damping_t]
            })
            .collect();
        self.timers.neighbor_builds += 1;
        self.timers.neighbor_seconds += secs(t.elapsed());
    }

    /// One velocity-Verlet step: half kick, drift, cell deformation, neighbour check, forces,
    /// half kick (the order of LIGGGHTS' `fix nve/sphere`).
    pub fn step(&mut self) {
        let t = Instant::now();
        self.half_kick_and_drift();
        self.deform_cell();
        self.timers.integration_seconds += secs(t.elapsed());

        let t = Instant::now();
        if self.neighbors.needs_rebuild(&self.cell, &self.particles.position) {
            for p in self.particles.position.iter_mut() {
                *p = self.cell.wrap(*p);
            }
            self.timers.neighbor_seconds += secs(t.elapsed());
            self.rebuild_neighbors();
        } else {
            self.timers.neighbor_seconds += secs(t.elapsed());
        }

        self.compute_forces(true);

        let t = Instant::now();
        if self.options.local_damping > 0.0 {
            self.apply_local_damping();
        }
        self.half_kick();
        self.timers.integration_seconds += secs(t.elapsed());
        self.time += self.dt;
        self.step_count += 1;
        self.timers.steps += 1;
    }

    fn half_kick(&mut self) {
        let h = 0.5 * self.dt;
        let p = &mut self.particles;
        p.velocity.par_iter_mut().zip(&p.force).zip(&p.inv_mass).for_each(|((v, f), im)| *v += h * im * *f);
        p.angular_velocity.par_iter_mut().zip(&p.torque).zip(&p.inv_inertia).for_each(|((w, t), ii)| *w += h * ii * *t);
    }

    /// First half kick and drift in one pass over the particles.
    fn half_kick_and_drift(&mut self) {
        let (h, dt) = (0.5 * self.dt, self.dt);
        let p = &mut self.particles;
        p.position.par_iter_mut().zip(p.velocity.par_iter_mut()).zip(&p.force).zip(&p.inv_mass).for_each(
            |(((x, v), f), im)| {
                *v += h * im * *f;
                *x += dt * *v;
            },
        );
        p.angular_velocity.par_iter_mut().zip(&p.torque).zip(&p.inv_inertia).for_each(|((w, t), ii)| *w += h * ii * *t);
    }

    /// Homothetic deformation of the cell at `strain_rate`: positions follow affinely,
    /// velocities stay fluctuations about the affine field.
    fn deform_cell(&mut self) {
        if self.strain_rate == DVec3::ZERO {
            return;
        }
        let map = self.cell.deform(self.strain_rate * self.dt);
        self.particles.position.par_iter_mut().for_each(|x| *x = map(*x));
    }

    /// Cundall's local damping: `F ← F − α |F| sign(v)` per component (force and torque).
    fn apply_local_damping(&mut self) {
        let a = self.options.local_damping;
        let damp = |f: &mut DVec3, v: &DVec3| {
            for k in 0..3 {
                f[k] -= a * f[k].abs() * v[k].signum() * (v[k] != 0.0) as i32 as f64;
            }
        };
        let p = &mut self.particles;
        p.force.par_iter_mut().zip(&p.velocity).for_each(|(f, v)| damp(f, v));
        p.torque.par_iter_mut().zip(&p.angular_velocity).for_each(|(t, w)| damp(t, w));
    }

    /// Pair forces. Every particle's force is summed in one fixed order — its pairs by
    /// increasing pair index (those where it is the partner come first, as their owners have
    /// lower indices, then its own) — so results do not depend on the thread count. With one
    /// thread the pairs accumulate directly; with several they are computed in parallel into
    /// per-pair slots and each particle gathers its slots in that same order.
    pub fn compute_forces(&mut self, update_history: bool) {
        let t = Instant::now();
        let mut force = std::mem::take(&mut self.particles.force);
        let mut torque = std::mem::take(&mut self.particles.torque);
        let p = &self.particles;
        let law = self.law;
        let dt = self.dt;
        let rate = self.strain_rate;
        let lengths = self.cell.lengths;
        let pair = |i: usize,
                    j: usize,
                    image: &crate::neighbor::PeriodicImage,
                    damping: &[f64; 2],
                    out: &mut PairOutput,
                    xi: &mut DVec3|
         -> bool {
            let d = p.position[i] - p.position[j] - image.shift(lengths);
            let (r_i, r_j) = (p.radius[i], p.radius[j]);
            let radius_sum = r_i + r_j;
            if d.length_squared() >= radius_sum * radius_sum {
                // apart: no force, history reset (written only when it changes)
                if out.c_i != 0.0 {
                    *out = PairOutput::default();
                }
                if *xi != DVec3::ZERO {
                    *xi = DVec3::ZERO;
                }
                return false;
            }
            let input = PairInput {
                d,
                // relative velocity including the affine field across periodic images
                v_rel: p.velocity[i] - p.velocity[j] + rate * d,
                omega_i: p.angular_velocity[i],
                omega_j: p.angular_velocity[j],
                r_i,
                r_j,
                m_i: p.mass[i],
                m_j: p.mass[j],
            };
            let k = PairConstants {
                radius_sum,
                r_eff: r_i * r_j / radius_sum,
                damping_n: damping[0],
                damping_t: damping[1],
            };
            *out = law.contact(&input, &k, xi, dt, update_history);
            true
        };
        let nl = &mut self.neighbors;
        let owned = p.owned;
        if rayon::current_num_threads() == 1 {
            force.iter_mut().for_each(|f| *f = DVec3::ZERO);
            torque.iter_mut().for_each(|t| *t = DVec3::ZERO);
            for k in 0..nl.partner.len() {
                let (i, j) = (nl.owner[k] as usize, nl.partner[k] as usize);
                let out = &mut self.pair_out[k];
                if pair(i, j, &nl.image[k], &self.pair_damping[k], out, &mut nl.history[k]) {
                    force[i] += out.force_on_i;
                    torque[i] -= out.c_i * out.n_cross_ft;
                    force[j] -= out.force_on_i;
                    torque[j] -= out.c_j * out.n_cross_ft;
                }
            }
        } else {
            self.pair_out
                .par_iter_mut()
                .zip(nl.history.par_iter_mut())
                .zip(nl.owner.par_iter().zip(nl.partner.par_iter()).zip(nl.image.par_iter()))
                .zip(self.pair_damping.par_iter())
                .for_each(|(((out, xi), ((&i, &j), image)), damping)| {
                    pair(i as usize, j as usize, image, damping, out, xi);
                });
            let nl = &self.neighbors;
            let pair_out = &self.pair_out;
            force[..owned].par_iter_mut().zip(torque[..owned].par_iter_mut()).enumerate().for_each(|(i, (f, tq))| {
                let mut fs = DVec3::ZERO;
                let mut ts = DVec3::ZERO;
                // apart pairs hold zeros, which change no sum (up to the sign of a zero total)
                for &k in &nl.reverse[nl.reverse_first[i] as usize..nl.reverse_first[i + 1] as usize] {
                    let o = &pair_out[k as usize];
                    fs -= o.force_on_i;
                    ts -= o.c_j * o.n_cross_ft;
                }
                for o in &pair_out[nl.first[i] as usize..nl.first[i + 1] as usize] {
                    fs += o.force_on_i;
                    ts -= o.c_i * o.n_cross_ft;
                }
                *f = fs;
                *tq = ts;
            });
        }
        self.particles.force = force;
        self.particles.torque = torque;
        if !self.walls.is_empty() {
            self.add_wall_forces(update_history);
        }
        if self.options.rolling_friction > 0.0 {
            self.add_rolling_resistance();
        }
        if self.options.gravity != DVec3::ZERO {
            let g = self.options.gravity;
            let p = &mut self.particles;
            p.force.par_iter_mut().zip(&p.mass).for_each(|(f, m)| *f += *m * g);
        }
        self.timers.force_seconds += secs(t.elapsed());
    }

    /// Rolling resistance on touching pairs: per-pair torques, then a fixed-order gather.
    fn add_rolling_resistance(&mut self) {
        let mu_r = self.options.rolling_friction;
        let p = &self.particles;
        let nl = &self.neighbors;
        let cell = self.cell;
        let torques: Vec<DVec3> = (0..nl.pairs())
            .into_par_iter()
            .map(|k| {
                let o = &self.pair_out[k];
                if o.c_i <= 0.0 {
                    return DVec3::ZERO;
                }
                let (i, j) = (nl.owner[k] as usize, nl.partner[k] as usize);
                let n = cell.minimum_image(p.position[i] - p.position[j]).normalize();
                let fn_ = o.force_on_i.dot(n);
                let (ri, rj) = (p.radius[i], p.radius[j]);
                let r_eff = ri * rj / (ri + rj);
                crate::contact::rolling::torque(mu_r, r_eff, fn_, p.angular_velocity[i] - p.angular_velocity[j])
            })
            .collect();
        let owned = self.particles.owned;
        let nl = &self.neighbors;
        self.particles.torque[..owned].par_iter_mut().enumerate().for_each(|(i, t)| {
            for k in nl.first[i] as usize..nl.first[i + 1] as usize {
                *t += torques[k];
            }
            for &k in &nl.reverse[nl.reverse_first[i] as usize..nl.reverse_first[i + 1] as usize] {
                *t -= torques[k as usize];
            }
        });
    }

    /// Set the container walls (resets their shear histories).
    pub fn set_walls(&mut self, walls: Vec<crate::walls::Wall>) {
        self.wall_history = vec![vec![DVec3::ZERO; self.particles.len()]; walls.len()];
        self.walls = walls;
        self.compute_forces(false);
    }

    fn add_wall_forces(&mut self, update_history: bool) {
        let (law, dt) = (self.law, self.dt);
        for (wall, hist) in self.walls.iter().zip(self.wall_history.iter_mut()) {
            let p = &mut self.particles;
            p.force.par_iter_mut().zip(p.torque.par_iter_mut()).zip(hist.par_iter_mut()).enumerate().for_each(
                |(i, ((f, tq), xi))| match wall.contact(p.position[i], p.radius[i]) {
                    Some((overlap, n)) => {
                        let (wf, wt) = crate::walls::wall_force(
                            &law,
                            overlap,
                            n,
                            p.radius[i],
                            p.mass[i],
                            p.velocity[i],
                            p.angular_velocity[i],
                            xi,
                            dt,
                            update_history,
                        );
                        *f += wf;
                        *tq += wt;
                    }
                    None => *xi = DVec3::ZERO,
                },
            );
        }
    }

    /// Love–Weber contact stress tensor (compression positive), from the last force call.
    pub fn contact_stress(&self) -> DMat3 {
        let p = &self.particles;
        let nl = &self.neighbors;
        let mut s = DMat3::ZERO;
        for k in 0..nl.pairs() {
            let o = &self.pair_out[k];
            if o.c_i == 0.0 && o.force_on_i == DVec3::ZERO {
                continue;
            }
            let (i, j) = (nl.owner[k] as usize, nl.partner[k] as usize);
            let d = self.cell.minimum_image(p.position[i] - p.position[j]);
            let f = o.force_on_i;
            s += DMat3::from_cols(f * d.x, f * d.y, f * d.z);
        }
        s * (1.0 / self.cell.volume())
    }

    /// `−tr σ/3` of the contact stress in the mechanics convention = `tr σ/3` here, Pa.
    pub fn pressure(&self) -> f64 {
        let s = self.contact_stress();
        (s.x_axis.x + s.y_axis.y + s.z_axis.z) / 3.0
    }

    /// Contacts (pairs touching at the last force call) and per-particle contact counts.
    fn contact_counts(&self) -> (usize, Vec<u32>) {
        let nl = &self.neighbors;
        let mut counts = vec![0u32; self.particles.len()];
        let mut c = 0;
        for k in 0..nl.pairs() {
            if self.pair_out[k].c_i > 0.0 {
                c += 1;
                counts[nl.owner[k] as usize] += 1;
                counts[nl.partner[k] as usize] += 1;
            }
        }
        (c, counts)
    }

    pub fn measures(&self) -> StateMeasures {
        let p = &self.particles;
        let n = p.len();
        let stress = self.contact_stress();
        let pressure = (stress.x_axis.x + stress.y_axis.y + stress.z_axis.z) / 3.0;
        let (contacts, counts) = self.contact_counts();
        let n0 = counts.iter().filter(|c| **c == 0).count();
        let n1 = counts.iter().filter(|c| **c == 1).count();
        let solid: f64 = p.radius.iter().map(|r| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3)).sum();
        let volume = self.cell.volume();
        let mut ke_t = 0.0;
        let mut ke_r = 0.0;
        for i in 0..n {
            ke_t += 0.5 * p.mass[i] * p.velocity[i].length_squared();
            ke_r += 0.5 / p.inv_inertia[i] * p.angular_velocity[i].length_squared();
        }
        let nl = &self.neighbors;
        let mut elastic = 0.0;
        let mut contact_force_sum = 0.0;
        for k in 0..nl.pairs() {
            let o = &self.pair_out[k];
            if o.c_i <= 0.0 {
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
            contact_force_sum += o.force_on_i.length();
        }
        let net: f64 = p.force.iter().map(|f| f.length()).sum();
        let unbalanced =
            if contacts > 0 { (net / n as f64) / (contact_force_sum / contacts as f64) } else { f64::INFINITY };
        let mech = if n > n0 + n1 { (2.0 * contacts as f64 - n1 as f64) / (n - n0 - n1) as f64 } else { 0.0 };
        StateMeasures {
            stress: mat_to_array(stress),
            pressure,
            porosity: 1.0 - solid / volume,
            coordination: 2.0 * contacts as f64 / n as f64,
            mechanical_coordination: mech,
            contacts,
            kinetic_energy: ke_t + ke_r,
            translational_kinetic_energy: ke_t,
            elastic_energy: elastic,
            unbalanced_force_ratio: unbalanced,
            volume,
        }
    }

    /// Touching pairs as particle ids `[i0, j0, i1, j1, …]` and their normal forces, N,
    /// compression positive (a damped contact that is separating fast can pull: negative).
    pub fn contact_network(&self) -> (Vec<u64>, Vec<f64>) {
        let p = &self.particles;
        let nl = &self.neighbors;
        let mut pairs = Vec::new();
        let mut forces = Vec::new();
        for k in 0..nl.pairs() {
            let o = &self.pair_out[k];
            if o.c_i <= 0.0 {
                continue;
            }
            let (i, j) = (nl.owner[k] as usize, nl.partner[k] as usize);
            let d = self.cell.minimum_image(p.position[i] - p.position[j]);
            pairs.extend([p.id[i], p.id[j]]);
            forces.push(o.force_on_i.dot(d.normalize()));
        }
        (pairs, forces)
    }

    /// Bytes per particle held by the particle store and the neighbour/contact lists.
    pub fn bytes_per_particle(&self) -> f64 {
        let pairs = self.pair_out.capacity() * std::mem::size_of::<PairOutput>()
            + self.pair_damping.capacity() * std::mem::size_of::<[f64; 2]>();
        (self.particles.bytes() + self.neighbors.bytes() + pairs) as f64 / self.particles.len() as f64
    }

    /// Any non-finite position or velocity: the run has gone unstable.
    pub fn check_finite(&self) -> Result<(), String> {
        let p = &self.particles;
        if let Some(i) = (0..p.len()).find(|&i| !(p.position[i].is_finite() && p.velocity[i].is_finite())) {
            return Err(format!(
                "particle {} has a non-finite position or velocity at step {} (t = {:e} s): the time step {:e} s is too large for the contact stiffness, or the loading too fast",
                p.id[i], self.step_count, self.time, self.dt
            ));
        }
        Ok(())
    }
}
