//! The time-stepper.

use crate::bond_states::BondStatesMut;
use crate::bonds::{BondEvent, Bonds, BreakCause, NewBond, NO_BOND};
use crate::cell::{PeriodicCell, VelocityGradient};
use crate::contact::HertzMindlin;
use crate::neighbor::NeighborList;
use crate::pack::Pack;
use crate::pair_loop::{BondPair, BondView, PairLoop, PairRecord, SharedForces, UnbondedPairs, YieldEvent};
use crate::pair_state::CarriedHistory;
use crate::particles::{NewGrain, Particles};
use crate::schedule::BlockSchedule;
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::{HashMap, HashSet};
use std::time::{Duration, Instant};

/// Wall-clock time per stage of the step, and counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StepTimers {
    pub neighbor_seconds: f64,
    pub force_seconds: f64,
    pub integration_seconds: f64,
    pub neighbor_builds: u64,
    pub steps: u64,
}

/// Optional physics, hoisted out of the loops (a disabled option costs nothing), and the
/// store's re-sorting policy.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Options {
    /// Cundall's local non-viscous damping coefficient α ∈ [0, 1) (0: off)
    pub local_damping: f64,
    /// body acceleration, m/s² (zero: off)
    pub gravity: DVec3,
    /// rolling-resistance coefficient μ_r (constant directional torque; 0: off)
    pub rolling_friction: f64,
    /// Re-sort the particle store spatially at the neighbour build after this many builds
    /// since the last sort (0: never on this count). The store is always re-sorted at the
    /// first build after grains were inserted or removed. Default [`RESORT_EVERY_BUILDS`].
    pub resort_every_builds: u64,
}

/// Default of [`Options::resort_every_builds`]: grains drift by about a skin between builds,
/// so after 50 builds a grain may sit tens of radii from where the spatial order put it and
/// the pair loop's blocks (slabs of the order) start to widen.
pub const RESORT_EVERY_BUILDS: u64 = 50;

impl Default for Options {
    fn default() -> Self {
        Options {
            local_damping: 0.0,
            gravity: DVec3::ZERO,
            rolling_friction: 0.0,
            resort_every_builds: RESORT_EVERY_BUILDS,
        }
    }
}

/// The whole state of a run. `Clone` is the in-memory snapshot (for probes); serde gives the
/// checkpoint (everything but what is derived: the block schedule, the per-pair damping
/// prefactors, the bonds' pairs and the unbonded pairs, rebuilt by
/// [`Simulation::restore_derived`]; walls are not checkpointed).
#[derive(Clone, Serialize, Deserialize)]
pub struct Simulation {
    pub particles: Particles,
    pub cell: PeriodicCell,
    pub law: HertzMindlin,
    pub neighbors: NeighborList,
    /// time step, s
    pub dt: f64,
    pub time: f64,
    pub step_count: u64,
    /// velocity gradient of the cell (set by a servo or a strain-controlled stage), 1/s
    pub strain_rate: VelocityGradient,
    pub options: Options,
    pub timers: StepTimers,
    /// conflict-free parallel schedule of the pair loop, rebuilt with the neighbour list
    #[serde(skip)]
    pub schedule: BlockSchedule,
    /// every pair's force on i and lever arm of the last recorded force call, for the measures
    pub(crate) records: Vec<PairRecord>,
    /// the step whose force call filled `records` (None: stale)
    pub(crate) records_step: Option<u64>,
    /// `Σ_i |F_i|` of the raw net forces (contacts + walls + body forces, before local
    /// damping) at the last recorded force call, N
    pub(crate) raw_net_force: f64,
    /// per-pair damping prefactors `(γ_n, γ_t)/√a`, refreshed at every neighbour build (the
    /// radius sum and R* are recomputed from the cached radii: less to stream per step)
    #[serde(skip)]
    pair_damping: Vec<[f64; 2]>,
    /// each bond's grains and image from its slot, refreshed at every neighbour build (the
    /// bond loop streams them in bond order)
    #[serde(skip)]
    bond_pairs: Vec<BondPair>,
    /// the pair slots without a bond, refreshed at every neighbour build and when bonds break
    /// (the Hertz–Mindlin scan of a cemented pack visits these)
    #[serde(skip)]
    unbonded_pairs: UnbondedPairs,
    /// rigid walls (container scenes); none in periodic compaction
    #[serde(skip)]
    pub walls: Vec<crate::walls::Wall>,
    /// the cemented bonds (none in an uncemented scene: the pair loop then has no bond code)
    pub bonds: Bonds,
    /// volume of crushed grains not carried by their fragments (fines: solid, no load), m³
    #[serde(default)]
    pub fines_volume: f64,
    /// the largest grain id ever used (new ids are issued above it)
    #[serde(default)]
    pub max_id_issued: u64,
    /// grains of the initial pack (generation 0) crushed so far
    #[serde(default)]
    pub crushed_original_grains: u64,
    /// neighbour builds since the store was last sorted spatially
    builds_since_sort: u64,
    /// grains were inserted or removed since the last sort
    resort_pending: bool,
}

/// Particle order along a cell grid of the cell's fractional coordinates (z, y, x slabs),
/// so that neighbours sit close in memory; ties by id. It depends on the positions, radii
/// and ids only (never on the thread count or the previous order).
fn spatial_order(cell: &PeriodicCell, positions: &[DVec3], radii: &[f64], ids: &[u64]) -> Vec<usize> {
    let r_max = radii.iter().cloned().fold(0.0, f64::max);
    let dims = (cell.perpendicular_heights() / (2.0 * r_max)).floor().max(DVec3::ONE);
    let key = |p: DVec3| {
        let s = cell.fractional(cell.wrap(p) - cell.lo) * dims;
        let c = |v: f64, m: f64| (v.min(m - 1.0).max(0.0)) as u64;
        (c(s.z, dims.z) * dims.y as u64 + c(s.y, dims.y)) * dims.x as u64 + c(s.x, dims.x)
    };
    let mut order: Vec<usize> = (0..positions.len()).collect();
    order.sort_by_key(|&i| (key(positions[i]), ids[i]));
    order
}

/// Particle loops (kicks, drift, damping, zeroing) hand each rayon task at least this many
/// particles: below it, splitting costs more than it saves.
pub const PARTICLES_PER_TASK: usize = 4096;

fn secs(d: Duration) -> f64 {
    d.as_secs_f64()
}

impl Simulation {
    pub fn new(pack: &Pack, density: f64, law: HertzMindlin, dt: f64, skin: f64) -> Self {
        let particles = Particles::from_spheres(pack.ids.clone(), pack.positions.clone(), pack.radii.clone(), density);
        let mut s = Simulation {
            particles,
            cell: pack.cell,
            law,
            neighbors: NeighborList::new(skin),
            dt,
            time: 0.0,
            step_count: 0,
            strain_rate: VelocityGradient::ZERO,
            options: Options::default(),
            timers: StepTimers::default(),
            schedule: BlockSchedule::default(),
            records: Vec::new(),
            records_step: None,
            raw_net_force: 0.0,
            pair_damping: Vec::new(),
            bond_pairs: Vec::new(),
            unbonded_pairs: UnbondedPairs::default(),
            walls: Vec::new(),
            bonds: Bonds::default(),
            fines_volume: 0.0,
            crushed_original_grains: 0,
            max_id_issued: pack.ids.iter().copied().max().unwrap_or(0),
            builds_since_sort: 0,
            resort_pending: true,
        };
        s.rebuild_neighbors(CarriedHistory::default());
        s.compute_forces(false, true);
        s
    }

    /// Rayleigh time step `T_R = π r_min √(ρ/G) / (0.1631ν + 0.8766)` (the usual critical step
    /// of Hertzian DEM; Li et al. 2005), s.
    pub fn rayleigh_time(r_min: f64, density: f64, shear_modulus: f64, poisson: f64) -> f64 {
        std::f64::consts::PI * r_min * (density / shear_modulus).sqrt() / (0.1631 * poisson + 0.8766)
    }

    /// Wrap the positions, re-sort the store if due, and rebuild the neighbour list (with the
    /// pair states `carried`, id-keyed), the block schedule and the per-pair constants.
    fn rebuild_neighbors(&mut self, carried: CarriedHistory) {
        let t = Instant::now();
        for p in self.particles.position.iter_mut() {
            *p = self.cell.wrap(*p);
        }
        let every = self.options.resort_every_builds;
        if self.resort_pending || (every > 0 && self.builds_since_sort >= every) {
            let p = &self.particles;
            let order = spatial_order(&self.cell, &p.position, &p.radius, &p.id);
            if order.iter().enumerate().any(|(k, &i)| k != i) {
                self.particles.permute(&order);
                // the records are index-addressed and would be stale
                self.records_step = None;
            }
            self.builds_since_sort = 0;
            self.resort_pending = false;
        }
        let p = &self.particles;
        let forced = self.bonds.forced_pairs(&p.id);
        self.neighbors.build(&self.cell, &p.position, &p.radius, &p.id, &carried, &forced);
        self.bonds.attach(&mut self.neighbors, &p.id);
        self.builds_since_sort += 1;
        self.restore_derived_pair_data();
        self.timers.neighbor_builds += 1;
        self.timers.neighbor_seconds += secs(t.elapsed());
    }

    /// The schedule, per-pair constants, the bonds' pairs and the unbonded pairs, which follow
    /// from the neighbour list.
    fn restore_derived_pair_data(&mut self) {
        self.schedule = BlockSchedule::new(self.particles.len(), &self.neighbors.first, &self.neighbors.partner);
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
        self.bond_pairs = BondPair::of_slots(&self.bonds.slot, &nl.owner, &nl.partner, &nl.image);
        self.unbonded_pairs = UnbondedPairs::of(&nl.first, &nl.bond);
    }

    /// After deserialising a checkpoint: rebuild what is derived from the stored state (the
    /// block schedule, per-pair damping, the bonds' pairs and the unbonded pairs), exactly as
    /// the run that wrote it had them.
    pub fn restore_derived(&mut self) {
        self.restore_derived_pair_data();
    }

    /// The shear history of every pair in id-keyed form (vectors as seen from the lower id).
    pub fn pair_history(&self) -> CarriedHistory {
        self.neighbors.detach(&self.particles.id)
    }

    /// Remove the grains with these ids. Every other pair keeps its state bit for bit; the
    /// store is re-sorted, the neighbour list rebuilt and the forces recomputed (without
    /// advancing any history), so the next step starts from a consistent state.
    pub fn remove_grains(&mut self, ids: &[u64]) -> Result<(), String> {
        let gone: HashSet<u64> = ids.iter().copied().collect();
        let present: HashSet<u64> = self.particles.id.iter().copied().collect();
        if let Some(id) = ids.iter().find(|id| !present.contains(id)) {
            return Err(format!("no grain with id {id} to remove"));
        }
        let mut carried = self.pair_history();
        carried.retain_grains(|id| gone.contains(&id));
        self.bonds.break_bonds_of(|id| gone.contains(&id), &mut self.neighbors, self.step_count, self.time);
        let mask: Vec<bool> = self.particles.id.iter().map(|id| gone.contains(id)).collect();
        self.particles.remove(&mask);
        self.structure_changed(carried);
        Ok(())
    }

    /// Remove the grains `gone` and insert `new` in one change of the pack (one re-sort and
    /// rebuild): crushing's replacement of a grain by its fragments. Bonds of removed grains
    /// break (`grain_crushed`); every other pair keeps its state bit for bit.
    pub fn replace_grains(&mut self, gone: &[u64], new: &[NewGrain]) -> Result<(), String> {
        let gone_set: HashSet<u64> = gone.iter().copied().collect();
        let mut present: HashSet<u64> = self.particles.id.iter().copied().collect();
        if let Some(id) = gone.iter().find(|id| !present.contains(id)) {
            return Err(format!("no grain with id {id} to remove"));
        }
        for g in new {
            if gone_set.contains(&g.id) || !present.insert(g.id) {
                return Err(format!("a grain with id {} exists already", g.id));
            }
        }
        let mut carried = self.pair_history();
        carried.retain_grains(|id| gone_set.contains(&id));
        self.bonds.break_bonds_of(|id| gone_set.contains(&id), &mut self.neighbors, self.step_count, self.time);
        let mask: Vec<bool> = self.particles.id.iter().map(|id| gone_set.contains(id)).collect();
        self.particles.remove(&mask);
        for g in new {
            self.particles.push(g);
            self.max_id_issued = self.max_id_issued.max(g.id);
        }
        self.structure_changed(carried);
        Ok(())
    }

    /// The pair records of the last recorded force call (force on the owner, lever arm), in
    /// pair-slot order.
    pub fn pair_records(&self) -> &[PairRecord] {
        self.records()
    }

    /// Insert grains (ids must be new). Every existing pair keeps its state bit for bit; as
    /// [`remove_grains`](Self::remove_grains), the store is re-sorted and forces recomputed.
    pub fn insert_grains(&mut self, grains: &[NewGrain]) -> Result<(), String> {
        let mut present: HashSet<u64> = self.particles.id.iter().copied().collect();
        for g in grains {
            if !present.insert(g.id) {
                return Err(format!("a grain with id {} exists already", g.id));
            }
            if !(g.radius.is_finite() && g.radius > 0.0 && g.density.is_finite() && g.density > 0.0) {
                return Err(format!("grain {}: radius and density must be finite and > 0", g.id));
            }
        }
        let carried = self.pair_history();
        for g in grains {
            self.particles.push(g);
            self.max_id_issued = self.max_id_issued.max(g.id);
        }
        self.structure_changed(carried);
        Ok(())
    }

    /// Replace every pair's shear history by `carried` (id-keyed, e.g. taken from another
    /// simulation of the same grains); forces are recomputed without advancing it.
    pub fn set_pair_history(&mut self, carried: CarriedHistory) {
        self.records_step = None;
        self.rebuild_neighbors(carried);
        self.compute_forces(false, true);
    }

    /// Deform the cell affinely by the velocity gradient `rate` applied for `duration`
    /// (positions follow; velocities, histories unchanged), then recompute the forces without
    /// advancing any history: an instantaneous strain increment (a probe's affine step).
    pub fn deform_affinely(&mut self, rate: &VelocityGradient, duration: f64) -> Result<(), String> {
        self.move_with_cell(rate, duration)?;
        self.compute_forces(false, true);
        Ok(())
    }

    /// Deform the cell by `rate` for `duration`, the grains following affinely (refused, and
    /// nothing changed, if the cell would tilt too far); rebuild the neighbour list if needed.
    fn move_with_cell(&mut self, rate: &VelocityGradient, duration: f64) -> Result<(), String> {
        let mut cell = self.cell;
        let map = cell.deform(rate, duration);
        cell.validate()?;
        self.cell = cell;
        self.particles.position.par_iter_mut().with_min_len(PARTICLES_PER_TASK).for_each(|x| *x = map(*x));
        if self.neighbors.needs_rebuild(&self.cell, &self.particles.position) {
            let carried = self.pair_history();
            self.rebuild_neighbors(carried);
        }
        Ok(())
    }

    /// A copy of this state at rest and without viscous damping, its forces recomputed: the
    /// base of a strain probe ([`crate::probe`]). Velocities and spins are zeroed and every
    /// pair's and bond's damping coefficient set to zero, so that the forces are the elastic
    /// ones (with the unchanged histories) and an affine strain applied over a few force calls
    /// meets no viscous resistance; [`restore_damping`](Self::restore_damping) undoes the
    /// latter for a relaxation.
    pub fn quiet_copy(&self) -> Simulation {
        let mut s = self.clone();
        s.restore_derived_pair_data();
        s.particles.velocity.iter_mut().for_each(|v| *v = DVec3::ZERO);
        s.particles.angular_velocity.iter_mut().for_each(|w| *w = DVec3::ZERO);
        s.strain_rate = VelocityGradient::ZERO;
        s.pair_damping.iter_mut().for_each(|d| *d = [0.0; 2]);
        s.bonds.loop_constants.clear_damping();
        s.compute_forces(false, true);
        s
    }

    /// The viscous damping of `original` (the state [`quiet_copy`](Self::quiet_copy) was made
    /// from) back on every pair and bond, matched by grain identity.
    pub fn restore_damping(&mut self, original: &Simulation) {
        self.restore_derived_pair_data();
        let by_key: HashMap<crate::pair_state::PairKey, usize> =
            original.bonds.key.iter().enumerate().map(|(b, k)| (*k, b)).collect();
        let (from, to) = (&original.bonds.loop_constants, &mut self.bonds.loop_constants);
        for (b, k) in self.bonds.key.iter().enumerate() {
            if let Some(&o) = by_key.get(k) {
                to.set_damping(b, from.get(o).damping);
            }
        }
    }

    /// Strain the cell by the displacement gradient `gradient` (upper triangular, the entries
    /// of a [`VelocityGradient`] read as strains) over `substeps` force calls that advance every
    /// history — shear springs, bond increments, sliding — while the grains follow the affine
    /// field and do not move otherwise (no kicks); then recompute the forces at rest. The time
    /// and step count do not advance. The affine (unrelaxed) response of [`crate::probe`].
    pub fn strain_affinely(&mut self, gradient: &VelocityGradient, substeps: u32) -> Result<(), String> {
        let substeps = substeps.max(1);
        let scale = 1.0 / (substeps as f64 * self.dt);
        let rate = VelocityGradient { diagonal: gradient.diagonal * scale, shear: gradient.shear * scale };
        for _ in 0..substeps {
            self.move_with_cell(&rate, self.dt)?;
            self.strain_rate = rate;
            self.compute_forces(true, false);
        }
        self.strain_rate = VelocityGradient::ZERO;
        self.compute_forces(false, true);
        Ok(())
    }

    /// Cement: add bonds between grains (ids must exist and not be bonded yet), rebuild the
    /// neighbour list so that every bonded pair is in it, and recompute the forces (the bond
    /// of a contact carries its Hertz force as preload, so nothing jumps).
    pub fn add_bonds(&mut self, bonds: Vec<NewBond>) -> Result<(), String> {
        let present: HashSet<u64> = self.particles.id.iter().copied().collect();
        if let Some(b) = bonds.iter().find(|b| !b.ids.iter().all(|id| present.contains(id))) {
            return Err(format!("bond between unknown grains {:?}", b.ids));
        }
        let carried = self.pair_history();
        self.bonds.add(bonds)?;
        self.records_step = None;
        self.rebuild_neighbors(carried);
        // bonded pairs start from zero shear history (their tangential force is the preload)
        let nl = &mut self.neighbors;
        for (k, &b) in nl.bond.iter().enumerate() {
            if b != NO_BOND {
                nl.history[k] = DVec3::ZERO;
            }
        }
        self.compute_forces(false, true);
        Ok(())
    }

    /// Every bond broken so far, in order.
    pub fn bond_events(&self) -> &[BondEvent] {
        &self.bonds.broken
    }

    fn structure_changed(&mut self, carried: CarriedHistory) {
        self.resort_pending = true;
        self.records_step = None;
        self.rebuild_neighbors(carried);
        self.compute_forces(false, true);
    }

    /// One velocity-Verlet step: half kick, drift, cell deformation, neighbour check, forces,
    /// half kick (the order of LIGGGHTS' `fix nve/sphere`).
    pub fn step(&mut self) {
        self.advance(false);
    }

    /// [`step`](Self::step), keeping every pair's force for [`measures`](Self::measures),
    /// [`contact_stress`](Self::contact_stress) and [`contact_network`](Self::contact_network)
    /// (which read the last recorded step). Call it on the steps you measure.
    pub fn step_recorded(&mut self) {
        self.advance(true);
    }

    fn advance(&mut self, record: bool) {
        let t = Instant::now();
        self.half_kick_and_drift();
        self.deform_cell();
        self.timers.integration_seconds += secs(t.elapsed());

        let t = Instant::now();
        let rebuild = self.neighbors.needs_rebuild(&self.cell, &self.particles.position);
        self.timers.neighbor_seconds += secs(t.elapsed());
        if rebuild {
            let carried = self.pair_history();
            self.rebuild_neighbors(carried);
        }

        self.compute_forces(true, record);

        let t = Instant::now();
        if self.options.local_damping > 0.0 {
            self.apply_local_damping();
        }
        self.half_kick();
        self.timers.integration_seconds += secs(t.elapsed());
        self.time += self.dt;
        self.step_count += 1;
        self.timers.steps += 1;
        if record {
            // the force call belongs to the step it completes
            self.records_step = Some(self.step_count);
        }
    }

    fn half_kick(&mut self) {
        let h = 0.5 * self.dt;
        let p = &mut self.particles;
        p.velocity
            .par_iter_mut()
            .zip(&p.force)
            .zip(&p.inv_mass)
            .with_min_len(PARTICLES_PER_TASK)
            .for_each(|((v, f), im)| *v += h * im * *f);
        Self::kick_rotation(p, h);
    }

    /// `ω += h I⁻¹ T` for every particle.
    fn kick_rotation(p: &mut Particles, h: f64) {
        p.angular_velocity
            .par_iter_mut()
            .zip(&p.torque)
            .zip(&p.inv_inertia)
            .with_min_len(PARTICLES_PER_TASK)
            .for_each(|((w, t), ii)| *w += h * ii * *t);
    }

    /// First half kick and drift in one pass over the particles.
    fn half_kick_and_drift(&mut self) {
        let (h, dt) = (0.5 * self.dt, self.dt);
        let p = &mut self.particles;
        p.position
            .par_iter_mut()
            .zip(p.velocity.par_iter_mut())
            .zip(&p.force)
            .zip(&p.inv_mass)
            .with_min_len(PARTICLES_PER_TASK)
            .for_each(|(((x, v), f), im)| {
                *v += h * im * *f;
                *x += dt * *v;
            });
        Self::kick_rotation(p, h);
    }

    /// Homothetic deformation of the cell at `strain_rate`: positions follow affinely,
    /// velocities stay fluctuations about the affine field.
    fn deform_cell(&mut self) {
        if self.strain_rate.is_zero() {
            return;
        }
        let map = self.cell.deform(&self.strain_rate, self.dt);
        self.particles.position.par_iter_mut().with_min_len(PARTICLES_PER_TASK).for_each(|x| *x = map(*x));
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
        p.force.par_iter_mut().zip(&p.velocity).with_min_len(PARTICLES_PER_TASK).for_each(|(f, v)| damp(f, v));
        p.torque.par_iter_mut().zip(&p.angular_velocity).with_min_len(PARTICLES_PER_TASK).for_each(|(t, w)| damp(t, w));
    }

    /// Forces and torques of the current state: the pair loop over the blocks of the
    /// [`BlockSchedule`] (phase after phase, the blocks of a phase in parallel), then walls
    /// and gravity. `record` keeps every pair's output for the measures.
    pub fn compute_forces(&mut self, update_history: bool, record: bool) {
        let t = Instant::now();
        match (record, self.options.rolling_friction > 0.0, !self.bonds.is_empty()) {
            (false, false, false) => self.pair_forces::<false, false, false>(update_history),
            (false, true, false) => self.pair_forces::<false, true, false>(update_history),
            (true, false, false) => self.pair_forces::<true, false, false>(update_history),
            (true, true, false) => self.pair_forces::<true, true, false>(update_history),
            (false, false, true) => self.pair_forces::<false, false, true>(update_history),
            (false, true, true) => self.pair_forces::<false, true, true>(update_history),
            (true, false, true) => self.pair_forces::<true, false, true>(update_history),
            (true, true, true) => self.pair_forces::<true, true, true>(update_history),
        }
        self.records_step = if record { Some(self.step_count) } else { None };
        if !self.walls.is_empty() {
            self.add_wall_forces(update_history);
        }
        if self.options.gravity != DVec3::ZERO {
            let g = self.options.gravity;
            let p = &mut self.particles;
            p.force.par_iter_mut().zip(&p.mass).with_min_len(PARTICLES_PER_TASK).for_each(|(f, m)| *f += *m * g);
        }
        if record {
            // before local damping rewrites the forces (the unbalanced-force ratio's numerator)
            self.raw_net_force = self.particles.force.iter().map(|f| f.length()).sum();
        }
        self.timers.force_seconds += secs(t.elapsed());
    }

    fn pair_forces<const RECORD: bool, const ROLLING: bool, const BONDS: bool>(&mut self, update_history: bool) {
        let p = &mut self.particles;
        p.force.par_iter_mut().with_min_len(PARTICLES_PER_TASK).for_each(|f| *f = DVec3::ZERO);
        p.torque.par_iter_mut().with_min_len(PARTICLES_PER_TASK).for_each(|t| *t = DVec3::ZERO);
        let nl = &mut self.neighbors;
        if RECORD {
            self.records.resize(nl.pairs(), PairRecord::default());
        }
        let schedule = &self.schedule;
        let bonds = &mut self.bonds;
        // the bonds of each block: a contiguous range (bonds are in pair-slot order)
        let bond_ranges: Vec<std::ops::Range<usize>> = if BONDS {
            (0..schedule.blocks() as u32)
                .map(|b| {
                    let r = schedule.particles(b);
                    bonds.range_of_slots(nl.first[r.start] as usize..nl.first[r.end] as usize)
                })
                .collect()
        } else {
            Vec::new()
        };
        // each block's slices of the pair arrays and view of the bond states, handed out
        // phase by phase
        type Slices<'s> = (&'s mut [DVec3], &'s mut [PairRecord], BondStatesMut<'s>);
        let mut slices: Vec<Option<Slices>> = Vec::with_capacity(schedule.blocks());
        let (mut history, mut records) = (nl.history.as_mut_slice(), self.records.as_mut_slice());
        let mut states = if BONDS { bonds.state.split_mut(bond_ranges) } else { Vec::new() }.into_iter();
        for b in 0..schedule.blocks() as u32 {
            let range = schedule.particles(b);
            let len = (nl.first[range.end] - nl.first[range.start]) as usize;
            let (h, rest) = history.split_at_mut(len);
            history = rest;
            let r = if RECORD {
                let (r, rest) = records.split_at_mut(len);
                records = rest;
                r
            } else {
                &mut []
            };
            let s = if BONDS { states.next().expect("a view per block") } else { BondStatesMut::empty() };
            slices.push(Some((h, r, s)));
        }
        let forces = SharedForces::new(&mut p.force, &mut p.torque);
        let pair_loop = PairLoop {
            position: &p.position,
            velocity: &p.velocity,
            angular_velocity: &p.angular_velocity,
            radius: &p.radius,
            first: &nl.first,
            partner: &nl.partner,
            image: &nl.image,
            damping: &self.pair_damping,
            law: self.law,
            dt: self.dt,
            strain_rate: self.strain_rate,
            shifts: crate::neighbor::PeriodicShifts::new(&self.cell),
            update_history,
            rolling_friction: self.options.rolling_friction,
            bonds: BondView {
                unbonded_first: &self.unbonded_pairs.first,
                unbonded_slots: &self.unbonded_pairs.slots,
                slot: &bonds.slot,
                pairs: &self.bond_pairs,
                alive: &bonds.alive,
                constants: bonds.loop_constants.groups(),
                points: &bonds.points,
                geometry: &bonds.geometry,
                cements: &bonds.cements,
                cracked: &bonds.cracked,
            },
        };
        let mut yielded: Vec<YieldEvent> = Vec::new();
        for phase in &schedule.phases {
            let blocks: Vec<_> =
                phase.iter().map(|&b| (b, slices[b as usize].take().expect("one phase per block"))).collect();
            let events: Vec<Vec<YieldEvent>> = blocks
                .into_par_iter()
                .map(|(b, (history, records, states))| {
                    let mut events = Vec::new();
                    // SAFETY: the blocks of a phase write disjoint sets of particles (schedule.rs)
                    unsafe {
                        pair_loop.run_block::<RECORD, ROLLING, BONDS>(
                            schedule.particles(b),
                            history,
                            records,
                            states,
                            &mut events,
                            &forces,
                        );
                    }
                    events
                })
                .collect();
            // in block order within the phase, phases in order: independent of the threads
            yielded.extend(events.into_iter().flatten());
        }
        if BONDS && !yielded.is_empty() {
            // outcomes are applied after the force loop, in that deterministic order
            for e in yielded {
                let cause =
                    BreakCause::Yield { location: e.location, failure: e.failure, stress_ratio: e.stress_ratio };
                self.bonds.break_bond(
                    e.bond as usize,
                    &mut self.neighbors,
                    self.step_count + 1,
                    self.time + self.dt,
                    cause,
                );
            }
            // a broken bond's pair is a Hertz–Mindlin contact from the next force call on
            self.unbonded_pairs = UnbondedPairs::of(&self.neighbors.first, &self.neighbors.bond);
        }
    }

    /// Set the container walls (resets their shear histories).
    pub fn set_walls(&mut self, walls: Vec<crate::walls::Wall>) {
        self.particles.wall_history = vec![vec![DVec3::ZERO; self.particles.len()]; walls.len()];
        self.walls = walls;
        self.compute_forces(false, true);
    }

    fn add_wall_forces(&mut self, update_history: bool) {
        let (law, dt) = (self.law, self.dt);
        let p = &mut self.particles;
        for (wall, hist) in self.walls.iter().zip(p.wall_history.iter_mut()) {
            let (position, radius, mass, velocity, omega) =
                (&p.position, &p.radius, &p.mass, &p.velocity, &p.angular_velocity);
            p.force.par_iter_mut().zip(p.torque.par_iter_mut()).zip(hist.par_iter_mut()).enumerate().for_each(
                |(i, ((f, tq), xi))| match wall.contact(position[i], radius[i]) {
                    Some((overlap, n)) => {
                        let (wf, wt) = crate::walls::wall_force(
                            &law,
                            overlap,
                            n,
                            radius[i],
                            mass[i],
                            velocity[i],
                            omega[i],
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

    /// Bytes per particle held by the particle store and the neighbour/contact lists.
    pub fn bytes_per_particle(&self) -> f64 {
        let pairs = self.records.capacity() * std::mem::size_of::<PairRecord>()
            + self.pair_damping.capacity() * std::mem::size_of::<[f64; 2]>();
        (self.particles.bytes() + self.neighbors.bytes() + pairs) as f64 / self.particles.len() as f64
    }
}
