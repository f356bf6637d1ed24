//! The time-stepper.

use crate::bond_states::BondStatesMut;
use crate::bonds::{BondEvent, Bonds, BreakCause, NewBond, NO_BOND};
use crate::cell::{PeriodicCell, VelocityGradient};
use crate::contact::bond::bond_energy;
use crate::contact::hertz::energy as hertz_energy;
use crate::contact::HertzMindlin;
use crate::measures::{mat_to_array, StateMeasures};
use crate::neighbor::NeighborList;
use crate::pack::Pack;
use crate::pair_loop::{BondPair, BondView, PairLoop, PairRecord, SharedForces, UnbondedPairs, YieldEvent};
use crate::pair_state::CarriedHistory;
use crate::particles::{NewGrain, Particles};
use crate::schedule::BlockSchedule;
use glam::{DMat3, DVec3};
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
    records: Vec<PairRecord>,
    /// the step whose force call filled `records` (None: stale)
    records_step: Option<u64>,
    /// `Σ_i |F_i|` of the raw net forces (contacts + walls + body forces, before local
    /// damping) at the last recorded force call, N
    raw_net_force: f64,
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

    /// The pair records of the last force call, which must have been recorded (a set-up
    /// call, or [`step_recorded`](Self::step_recorded) as the last step).
    fn records(&self) -> &[PairRecord] {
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

    /// Bytes per particle held by the particle store and the neighbour/contact lists.
    pub fn bytes_per_particle(&self) -> f64 {
        let pairs = self.records.capacity() * std::mem::size_of::<PairRecord>()
            + self.pair_damping.capacity() * std::mem::size_of::<[f64; 2]>();
        (self.particles.bytes() + self.neighbors.bytes() + pairs) as f64 / self.particles.len() as f64
    }

    /// The run's health: the cell wide enough ([`check_cell_width`](Self::check_cell_width)),
    /// then [`check_dynamics`](Self::check_dynamics).
    pub fn check_finite(&self) -> Result<(), String> {
        self.check_cell_width().map_err(|e| format!("at step {}: {e}", self.step_count))?;
        self.check_dynamics()
    }

    /// A sound cell shape, and no non-finite position or velocity, runaway motion or excessive
    /// overlap: the run has not gone unstable.
    pub fn check_dynamics(&self) -> Result<(), String> {
        let p = &self.particles;
        let (lengths, tilts) = (self.cell.lengths(), self.cell.tilts());
        if !(lengths.is_finite() && tilts.is_finite()) {
            return Err(format!(
                "the periodic cell became non-finite at step {} (lengths {lengths} m, tilts {tilts} m): the stress servo's strain rate was not finite, or the run blew up",
                self.step_count
            ));
        }
        self.cell.validate().map_err(|e| {
            let (r_min, r_max) = p.radius.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), r| (lo.min(*r), hi.max(*r)));
            format!(
                "at step {}: {e} — a shear stage strained the cell too far, or the stress servo tilted it chasing a shear stress the pack cannot hold: too few grains across the cell ({} grains), or sizes too unequal (largest/smallest radius {:.1}; a unit slip in pack.radius_max?)",
                self.step_count,
                p.len(),
                r_max / r_min
            )
        })?;
        if let Some(i) = (0..p.len()).find(|&i| !(p.position[i].is_finite() && p.velocity[i].is_finite())) {
            return Err(format!(
                "particle {} has a non-finite position or velocity at step {} (t = {:e} s): the time step {:e} s is too large for the contact stiffness, or the loading too fast",
                p.id[i], self.step_count, self.time, self.dt
            ));
        }
        // a grain that moves a tenth of its radius in one step is in a numerical blow-up
        // (quasi-static loading moves grains by far less), long before values overflow
        if let Some(i) = (0..p.len()).find(|&i| p.velocity[i].length() * self.dt > MAX_STEP_MOTION * p.radius[i]) {
            return Err(format!(
                "particle {} moves {:.2} of its radius in one step at step {} (speed {:.3e} m/s): the run is blowing up — the time step {:e} s is too large for the stiffest contact or bond (lower time.safety), or the loading is too fast (loading.max_strain_rate)",
                p.id[i],
                p.velocity[i].length() * self.dt / p.radius[i],
                self.step_count,
                p.velocity[i].length(),
                self.dt
            ));
        }
        // Hertz (and the contact laws' thin-layer bonds) hold for overlaps of a few per cent;
        // read from the last recorded force call (lever arm c_i = R_i − δ/2), no distances
        if self.records_step != Some(self.step_count) {
            return Ok(());
        }
        let nl = &self.neighbors;
        let worst = self
            .records
            .iter()
            .enumerate()
            .filter(|(_, r)| r.touching())
            .map(|(k, r)| {
                let (i, j) = (nl.owner[k] as usize, nl.partner[k] as usize);
                (2.0 * (p.radius[i] - r.lever_i) / p.radius[i].min(p.radius[j]), k)
            })
            .fold((0.0f64, 0usize), |a, b| if b.0 > a.0 { b } else { a });
        if worst.0 > MAX_OVERLAP {
            let k = worst.1;
            let (i, j) = (nl.owner[k] as usize, nl.partner[k] as usize);
            return Err(format!(
                "grains {} and {} overlap by {:.2} of the smaller radius at step {} (limit {MAX_OVERLAP}): far outside Hertz's small-strain range — the pressure is too high for these grains (a unit slip? pressures are Pa), or the time step is too large (time.safety)",
                p.id[i], p.id[j], worst.0, self.step_count
            ));
        }
        Ok(())
    }
}

impl Simulation {
    /// The fines of crushed grains ([`fines_volume`](Self::fines_volume): solid volume that
    /// carries no load and takes no room, [`crate::crushing`]) must fit in the pore space the
    /// grains leave. Once they fill it, the porosity counting them as solid is ≤ 0 and the
    /// model no longer describes the pack: an error naming the settings to change.
    pub fn check_fines(&self) -> Result<(), String> {
        if self.fines_volume == 0.0 {
            return Ok(());
        }
        let (cell, grains) = (self.cell.volume(), self.particles.solid_volume());
        let pore = cell - grains;
        if self.fines_volume < pore {
            return Ok(());
        }
        Err(format!(
            "at step {}: the fines of the crushed grains ({:.3e} m³, {:.0}% of the solid volume) no longer fit in the pore space between the grains ({:.3e} m³): counted as solid, they would make the porosity {:.2e}. The model keeps the fines as solid that carries no load and takes no room, so it does not hold past this point; the grains are too weak for this pressure (raise crushing.characteristic_strength or crushing.min_radius, or lower the target pressure)",
            self.step_count,
            self.fines_volume,
            100.0 * self.fines_volume / (self.fines_volume + grains),
            pore,
            1.0 - (grains + self.fines_volume) / cell,
        ))
    }

    /// The periodic cell must be at least twice the pair cutoff `2R_max + skin` across each
    /// pair of faces: the pair list keeps one (the minimum) image per pair, so in a narrower
    /// cell a grain could touch two images of one neighbour (or its own image), and the
    /// contacts it misses would let grains pass through each other.
    pub fn check_cell_width(&self) -> Result<(), String> {
        let r_max = self.particles.radius.iter().cloned().fold(0.0, f64::max);
        let needed = 2.0 * (2.0 * r_max + self.neighbors.skin);
        let width = self.cell.perpendicular_heights().min_element();
        // a non-finite cell is no narrow one: `check_dynamics` diagnoses it
        if width >= needed || !width.is_finite() {
            return Ok(());
        }
        // grains needed for the cell to stay `needed` wide when compacted to a dense packing
        // (the width scales as the cube root of the volume)
        let solids = self.particles.solid_volume();
        let dense_width = width * (solids / self.cell.volume() / DENSE_SOLID_FRACTION).cbrt().min(1.0);
        let grains = (self.particles.len() as f64 * (needed / dense_width).powi(3)).ceil();
        Err(format!(
            "the periodic cell is {width:.3e} m across, less than twice the pair cutoff 2(2R_max + skin) = {needed:.3e} m: a grain could touch two images of one neighbour, which the pair list cannot represent — the pack has too few grains for its cell (use at least ≈ {grains} grains, enough for a dense packing)"
        ))
    }
}

/// A solid fraction beyond what compaction reaches (glass beads: 0.63 at 100 MPa), for the
/// advice of [`Simulation::check_cell_width`].
const DENSE_SOLID_FRACTION: f64 = 0.70;

/// [`Simulation::check_finite`] stops a run where a grain moves more than this fraction of its
/// radius in one step.
pub const MAX_STEP_MOTION: f64 = 0.1;

/// [`Simulation::check_finite`] stops a run where two grains overlap by more than this
/// fraction of the smaller radius (glass at 500 MPa overlaps ≈ 0.1).
pub const MAX_OVERLAP: f64 = 0.3;
