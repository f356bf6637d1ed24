//! The sphere–sphere pair loop of one block of the [`BlockSchedule`](crate::schedule).
//!
//! For each particle `i` of the block, in index order, and each of its pairs `(i, j)`,
//! `j > i`, in list order: the contact law gives the force on `i`; `i` sums its own pairs
//! locally and `j` receives the opposite force at once (Newton's third law, each pair
//! evaluated once). Optional sub-models are compile-time switches, so a scene that does not
//! enable them runs a loop without them:
//! - `RECORD` keeps every pair's [`PairOutput`] (for stress, coordination, energies and the
//!   contact network; the bench and the runner ask for it only on the steps they measure);
//! - `ROLLING` adds the rolling-resistance torque ([`crate::contact::rolling`]).

use crate::contact::{rolling, ContactGeometry, HertzMindlin, PairConstants, PairInput, PairOutput};
use crate::neighbor::{PeriodicImage, PeriodicShifts};
use glam::DVec3;
use std::ops::Range;

/// Everything a block reads.
pub struct PairLoop<'a> {
    pub position: &'a [DVec3],
    pub velocity: &'a [DVec3],
    pub angular_velocity: &'a [DVec3],
    pub radius: &'a [f64],
    /// CSR of the half neighbour list
    pub first: &'a [u32],
    pub partner: &'a [u32],
    pub image: &'a [PeriodicImage],
    /// per-pair damping prefactors `(γ_n, γ_t)/√a`
    pub damping: &'a [[f64; 2]],
    pub law: HertzMindlin,
    /// time step, s
    pub dt: f64,
    /// strain rate of the cell axes, 1/s (relative velocity across images includes it)
    pub strain_rate: DVec3,
    /// the periodic image shifts of the current cell, m
    pub shifts: PeriodicShifts,
    /// advance the shear histories (every step but set-up force calls)
    pub update_history: bool,
    /// rolling-resistance coefficient μ_r (read only when `ROLLING`)
    pub rolling_friction: f64,
}

/// Force and torque arrays that several blocks write at once — each element by one block
/// only, which the schedule guarantees.
pub struct SharedForces {
    force: *mut DVec3,
    torque: *mut DVec3,
    len: usize,
}

// SAFETY: the pointers come from two live `&mut [DVec3]` that outlive every use (see
// `SharedForces::new`), and concurrent blocks write disjoint elements.
unsafe impl Send for SharedForces {}
unsafe impl Sync for SharedForces {}

impl SharedForces {
    /// Borrow `force` and `torque` (same length) for the duration of one pair loop.
    pub fn new(force: &mut [DVec3], torque: &mut [DVec3]) -> Self {
        assert_eq!(force.len(), torque.len());
        SharedForces { force: force.as_mut_ptr(), torque: torque.as_mut_ptr(), len: force.len() }
    }

    /// # Safety
    /// No other thread accesses element `i` during this call.
    #[inline(always)]
    unsafe fn add(&self, i: usize, f: DVec3, t: DVec3) {
        debug_assert!(i < self.len);
        unsafe {
            *self.force.add(i) += f;
            *self.torque.add(i) += t;
        }
    }
}

/// Touching pairs gathered before their forces are evaluated (see [`PairLoop::run_block`]).
const BATCH: usize = 64;

/// A batch of touching pairs, structure of arrays: what the scan found, then the geometry
/// that [`Batch::take_roots`] computes for all of them at once.
struct Batch {
    len: usize,
    pair: [u32; BATCH],
    owner: [u32; BATCH],
    d: [DVec3; BATCH],
    distance_squared: [f64; BATCH],
    radius_sum: [f64; BATCH],
    /// `R_i R_j`, then `R* = R_i R_j / (R_i + R_j)` after [`Batch::take_roots`]
    r_eff: [f64; BATCH],
    geometry: [ContactGeometry; BATCH],
}

impl Batch {
    fn new() -> Self {
        Batch {
            len: 0,
            pair: [0; BATCH],
            owner: [0; BATCH],
            d: [DVec3::ZERO; BATCH],
            distance_squared: [0.0; BATCH],
            radius_sum: [0.0; BATCH],
            r_eff: [0.0; BATCH],
            geometry: [ContactGeometry::default(); BATCH],
        }
    }

    /// `R*`, the square roots and divisions of every pair of the batch, in one branch-free loop
    /// that the compiler vectorises (IEEE square root and division are exact in every SIMD
    /// lane, so this equals [`ContactGeometry::new`] pair by pair).
    #[inline(always)]
    fn take_roots(&mut self) {
        let n = self.len;
        for (((g, &rsq), &rs), re) in self.geometry[..n]
            .iter_mut()
            .zip(&self.distance_squared[..n])
            .zip(&self.radius_sum[..n])
            .zip(&mut self.r_eff[..n])
        {
            *re /= rs;
            *g = ContactGeometry::new(rsq, rs, *re);
        }
    }
}

impl PairLoop<'_> {
    /// The pairs of particles `particles`, whose shear histories (and, when `RECORD`, output
    /// records) are `history`, `records`: the slices of the pair range
    /// `first[particles.start]..first[particles.end]`.
    ///
    /// The pairs are scanned in order (particle by particle, each particle's list in order);
    /// the touching ones fill a [`Batch`], whose square roots are taken together, then their
    /// forces are evaluated in the same order. Each particle sums its own pairs locally and
    /// adds the sum once; partners receive their share at once.
    ///
    /// # Safety
    /// While this runs, no other thread accesses the forces or torques of `particles` or of
    /// their partners (the blocks of one schedule phase have disjoint write sets).
    #[inline(always)]
    pub unsafe fn run_block<const RECORD: bool, const ROLLING: bool>(
        &self,
        particles: Range<usize>,
        history: &mut [DVec3],
        records: &mut [PairOutput],
        out: &SharedForces,
    ) {
        let pair0 = self.first[particles.start] as usize;
        assert_eq!(history.len(), self.first[particles.end] as usize - pair0);
        if RECORD {
            assert_eq!(records.len(), history.len());
        }
        let mut batch = Batch::new();
        // the particle whose own pairs are being summed, and its sums
        let mut sums = OwnerSums { owner: usize::MAX, force: DVec3::ZERO, torque: DVec3::ZERO };
        for i in particles {
            let (x_i, r_i) = (self.position[i], self.radius[i]);
            for k in self.first[i] as usize..self.first[i + 1] as usize {
                let j = self.partner[k] as usize;
                let d = x_i - self.position[j] - self.shifts.of(self.image[k]);
                let r_j = self.radius[j];
                let radius_sum = r_i + r_j;
                let distance_squared = d.length_squared();
                if distance_squared >= radius_sum * radius_sum {
                    // apart: no force, history reset (written only when it changes)
                    let xi = &mut history[k - pair0];
                    if *xi != DVec3::ZERO {
                        *xi = DVec3::ZERO;
                    }
                    if RECORD {
                        records[k - pair0] = PairOutput::default();
                    }
                    continue;
                }
                let b = batch.len;
                batch.pair[b] = k as u32;
                batch.owner[b] = i as u32;
                batch.d[b] = d;
                batch.distance_squared[b] = distance_squared;
                batch.radius_sum[b] = radius_sum;
                batch.r_eff[b] = r_i * r_j;
                batch.len += 1;
                if batch.len == BATCH {
                    // SAFETY: forwarded contract
                    unsafe { self.evaluate::<RECORD, ROLLING>(&mut batch, &mut sums, pair0, history, records, out) };
                }
            }
        }
        // SAFETY: forwarded contract
        unsafe {
            self.evaluate::<RECORD, ROLLING>(&mut batch, &mut sums, pair0, history, records, out);
            sums.flush(out);
        }
    }

    /// Forces of the pairs of a batch, in batch order; empties it.
    ///
    /// # Safety
    /// As [`run_block`](Self::run_block).
    #[inline(always)]
    unsafe fn evaluate<const RECORD: bool, const ROLLING: bool>(
        &self,
        batch: &mut Batch,
        sums: &mut OwnerSums,
        pair0: usize,
        history: &mut [DVec3],
        records: &mut [PairOutput],
        out: &SharedForces,
    ) {
        batch.take_roots();
        for b in 0..batch.len {
            let (k, i) = (batch.pair[b] as usize, batch.owner[b] as usize);
            if i != sums.owner {
                // SAFETY: forwarded contract
                unsafe { sums.flush(out) };
                *sums = OwnerSums { owner: i, force: DVec3::ZERO, torque: DVec3::ZERO };
            }
            let local = k - pair0;
            let j = self.partner[k] as usize;
            let d = batch.d[b];
            let (w_i, w_j) = (self.angular_velocity[i], self.angular_velocity[j]);
            let input = PairInput {
                d,
                // relative velocity including the affine field across periodic images
                v_rel: self.velocity[i] - self.velocity[j] + self.strain_rate * d,
                omega_i: w_i,
                omega_j: w_j,
                r_i: self.radius[i],
                r_j: self.radius[j],
            };
            let damping = self.damping[k];
            let constants = PairConstants {
                radius_sum: batch.radius_sum[b],
                r_eff: batch.r_eff[b],
                damping_n: damping[0],
                damping_t: damping[1],
            };
            let o = self.law.contact_with(
                &input,
                &constants,
                &batch.geometry[b],
                &mut history[local],
                self.dt,
                self.update_history,
            );
            sums.force += o.force_on_i;
            sums.torque -= o.c_i * o.n_cross_ft;
            let mut torque_j = -(o.c_j * o.n_cross_ft);
            if ROLLING {
                let m = rolling::torque(self.rolling_friction, constants.r_eff, o.normal_force, w_i - w_j);
                sums.torque += m;
                torque_j -= m;
            }
            // SAFETY: j is a partner of this block's particles (caller's contract)
            unsafe { out.add(j, -o.force_on_i, torque_j) };
            if RECORD {
                records[local] = o;
            }
        }
        batch.len = 0;
    }
}

/// The running sums of one particle's own pairs.
struct OwnerSums {
    owner: usize,
    force: DVec3,
    torque: DVec3,
}

impl OwnerSums {
    /// Add the sums to the owner (once, after its last touching pair).
    ///
    /// # Safety
    /// The owner belongs to the block being run.
    #[inline(always)]
    unsafe fn flush(&self, out: &SharedForces) {
        if self.owner != usize::MAX {
            unsafe { out.add(self.owner, self.force, self.torque) };
        }
    }
}
