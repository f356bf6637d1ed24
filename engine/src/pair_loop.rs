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

use crate::contact::{rolling, HertzMindlin, PairConstants, PairInput, PairOutput};
use crate::neighbor::PeriodicImage;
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
    /// cell lengths, m
    pub lengths: DVec3,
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

impl PairLoop<'_> {
    /// The pairs of particles `particles`, whose shear histories (and, when `RECORD`, output
    /// records) are `history`, `records`: the slices of the pair range
    /// `first[particles.start]..first[particles.end]`.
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
        for i in particles {
            let (x_i, v_i, w_i, r_i) = (self.position[i], self.velocity[i], self.angular_velocity[i], self.radius[i]);
            let mut force_i = DVec3::ZERO;
            let mut torque_i = DVec3::ZERO;
            for k in self.first[i] as usize..self.first[i + 1] as usize {
                let local = k - pair0;
                let j = self.partner[k] as usize;
                let d = x_i - self.position[j] - self.image[k].shift(self.lengths);
                let r_j = self.radius[j];
                let radius_sum = r_i + r_j;
                let xi = &mut history[local];
                if d.length_squared() >= radius_sum * radius_sum {
                    // apart: no force, history reset (written only when it changes)
                    if *xi != DVec3::ZERO {
                        *xi = DVec3::ZERO;
                    }
                    if RECORD {
                        records[local] = PairOutput::default();
                    }
                    continue;
                }
                let (v_j, w_j) = (self.velocity[j], self.angular_velocity[j]);
                let input = PairInput {
                    d,
                    // relative velocity including the affine field across periodic images
                    v_rel: v_i - v_j + self.strain_rate * d,
                    omega_i: w_i,
                    omega_j: w_j,
                    r_i,
                    r_j,
                };
                let damping = self.damping[k];
                let constants = PairConstants {
                    radius_sum,
                    r_eff: r_i * r_j / radius_sum,
                    damping_n: damping[0],
                    damping_t: damping[1],
                };
                let o = self.law.contact(&input, &constants, xi, self.dt, self.update_history);
                force_i += o.force_on_i;
                torque_i -= o.c_i * o.n_cross_ft;
                let mut torque_j = -(o.c_j * o.n_cross_ft);
                if ROLLING {
                    let m = rolling::torque(self.rolling_friction, constants.r_eff, o.normal_force, w_i - w_j);
                    torque_i += m;
                    torque_j -= m;
                }
                // SAFETY: j is a partner of this block's particles (caller's contract)
                unsafe { out.add(j, -o.force_on_i, torque_j) };
                if RECORD {
                    records[local] = o;
                }
            }
            // SAFETY: i belongs to this block (caller's contract)
            unsafe { out.add(i, force_i, torque_i) };
        }
    }
}
