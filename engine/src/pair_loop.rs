//! The sphere–sphere pair loop of one block of the [`BlockSchedule`](crate::schedule).
//!
//! For each particle `i` of the block, in index order, and each of its pairs `(i, j)` (those
//! it owns, [`crate::neighbor::owns`]), in list order: the contact law gives the force on `i`;
//! `i` sums its own pairs
//! locally and `j` receives the opposite force at once (Newton's third law, each pair
//! evaluated once). Optional sub-models are compile-time switches, so a scene that does not
//! enable them runs a loop without them:
//! - `RECORD` keeps every pair's [`PairRecord`] (for stress, coordination, energies and the
//!   contact network; the bench and the runner ask for it only on the steps they measure);
//! - `ROLLING` adds the rolling-resistance torque ([`crate::contact::rolling`]);
//! - `BONDS` sends bonded pairs through the bond law ([`crate::contact::bond`]) instead of
//!   Hertz–Mindlin, and checks every bond's cement for yield (outcomes are returned, applied by
//!   the caller after the loop). An uncemented scene runs the loop without any of it.

use crate::bond_constants::{ConstantGroup, GROUP};
use crate::bond_states::{BondStatesMut, StateColumns};
use crate::bonds::{BondGeometry, Cement, YieldPoints, NO_BOND};
use crate::cell::VelocityGradient;
use crate::contact::bond::{
    bond_force, bond_force_at, centre_distance, length_bound_2, length_squared_2, spin_bound_squared, BondConstants,
    BondInput, BondState, BondStiffness, Crack, PairRotation, SMALL_SPIN,
};
use crate::contact::{rolling, HertzMindlin, PairConstants, PairInput, PairOutput};
use crate::neighbor::{PeriodicImage, PeriodicShifts};
use contact_laws::yield_check::{check_cement_at, BondLoads, BondOutcome, FailureMode, YieldLocation};
use glam::DVec3;
use std::marker::PhantomData;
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
    /// velocity gradient of the cell, 1/s (the relative velocity includes the affine field)
    pub strain_rate: VelocityGradient,
    /// the periodic image shifts of the current cell, m
    pub shifts: PeriodicShifts,
    /// advance the shear histories (every step but set-up force calls)
    pub update_history: bool,
    /// rolling-resistance coefficient μ_r (read only when `ROLLING`)
    pub rolling_friction: f64,
    /// the bonds (read only when `BONDS`)
    pub bonds: BondView<'a>,
}

/// What the pair loop reads of the bonds: the pairs without a bond (for the Hertz–Mindlin
/// scan) and the bonds' constant data, indexed by bond.
#[derive(Clone, Copy, Default)]
pub struct BondView<'a> {
    /// the pair slots without a bond, per particle ([`UnbondedPairs`]' `first` and `slots`)
    pub unbonded_first: &'a [u32],
    pub unbonded_slots: &'a [u32],
    /// each bond's pair slot, and whether it is still in it (bonds are in slot order)
    pub slot: &'a [u32],
    /// each bond's grains and periodic image, the slot's at the last rebuild, in bond order
    /// ([`BondPair`]: the gather streams them instead of looking them up through `slot`)
    pub pairs: &'a [BondPair],
    pub alive: &'a [bool],
    /// [`Bonds::loop_constants`](crate::bonds::Bonds::loop_constants)' groups: stiffness,
    /// damping, preload (normal and tangential), distance at formation, the yield screen's
    /// coefficients, for bonds `GROUP·g..GROUP·(g + 1)` in group `g`
    pub constants: &'a [ConstantGroup],
    pub points: &'a [YieldPoints],
    pub geometry: &'a [BondGeometry],
    pub cements: &'a [Cement],
    /// bonds whose cement cracked and stays ([`crate::bonds::Bonds::cracked`]; may be
    /// shorter than the bonds: missing entries are intact)
    pub cracked: &'a [bool],
}

/// A bond's pair as the neighbour list had it at the last rebuild: the owner and partner
/// grains (store indices) and the partner's periodic image. Derived from the bond's slot
/// (`owner[slot]`, `partner[slot]`, `image[slot]`), in bond order, so that the bond loop
/// reads it as one contiguous stream: through the slot, each bond's grains were a dependent
/// load from the list's arrays before the grains' own loads could start (the bond loop's
/// hottest instructions).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(C)]
pub struct BondPair {
    pub owner: u32,
    pub partner: u32,
    pub image: PeriodicImage,
}

impl BondPair {
    /// The pairs of bonds in slots `slot` of the list (`owner`, `partner`, `image` per slot).
    pub fn of_slots(slot: &[u32], owner: &[u32], partner: &[u32], image: &[PeriodicImage]) -> Vec<BondPair> {
        slot.iter()
            .map(|&k| {
                let k = k as usize;
                BondPair { owner: owner[k], partner: partner[k], image: image[k] }
            })
            .collect()
    }
}

/// The pair slots without a bond, particle by particle (CSR: particle `i`'s are
/// `slots[first[i]..first[i + 1]]`, in slot order): the pairs the Hertz–Mindlin scan of a
/// cemented pack visits, so that it tests no pair for a bond (a test whose outcome varies
/// from pair to pair and which the branch predictor misses). Derived from the neighbour list
/// and its bonds, like the per-pair damping: rebuilt at every neighbour build and whenever a
/// bond leaves its slot.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct UnbondedPairs {
    pub first: Vec<u32>,
    pub slots: Vec<u32>,
}

impl UnbondedPairs {
    /// The slots of the list (`first`, CSR over the particles) whose `bond` is [`NO_BOND`];
    /// none without bonds (`bond` empty).
    pub fn of(first: &[u32], bond: &[u32]) -> Self {
        if bond.is_empty() {
            return Self::default();
        }
        let mut u = UnbondedPairs { first: Vec::with_capacity(first.len()), slots: Vec::with_capacity(bond.len()) };
        u.first.push(0);
        for w in first.windows(2) {
            u.slots.extend((w[0]..w[1]).filter(|&k| bond[k as usize] == NO_BOND));
            u.first.push(u.slots.len() as u32);
        }
        u
    }
}

/// A bond whose cement yielded in this force call.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct YieldEvent {
    pub bond: u32,
    pub location: YieldLocation,
    pub failure: FailureMode,
    pub stress_ratio: f64,
}

/// Force and torque arrays that several blocks write at once — each element by one block
/// only, which the schedule guarantees.
pub struct SharedForces<'a> {
    force: *mut DVec3,
    torque: *mut DVec3,
    len: usize,
    /// the two arrays stay mutably borrowed while this lives
    _borrow: PhantomData<&'a mut [DVec3]>,
}

// SAFETY: the pointers come from two `&'a mut [DVec3]` held for the lifetime `'a` of this
// value, and concurrent blocks write disjoint elements (the schedule's guarantee).
unsafe impl Send for SharedForces<'_> {}
unsafe impl Sync for SharedForces<'_> {}

impl<'a> SharedForces<'a> {
    /// Borrow `force` and `torque` (same length) for the duration of one pair loop.
    pub fn new(force: &'a mut [DVec3], torque: &'a mut [DVec3]) -> Self {
        assert_eq!(force.len(), torque.len());
        SharedForces { force: force.as_mut_ptr(), torque: torque.as_mut_ptr(), len: force.len(), _borrow: PhantomData }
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

/// What a recorded step keeps of each pair for the measures (stress, coordination, energies,
/// contact network): the force on the owner, N, and its lever arm `c_i = R_i − δ/2`, m (zero
/// for a pair apart).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PairRecord {
    pub force_on_i: DVec3,
    pub lever_i: f64,
}

impl PairRecord {
    /// The pair touched at the recorded force call.
    #[inline]
    pub fn touching(&self) -> bool {
        self.lever_i > 0.0
    }
}

/// Touching pairs gathered before their forces are evaluated (see [`PairLoop::run_block`]).
const BATCH: usize = 64;

/// Bonded pairs gathered before the bond law runs on them: fewer than [`BATCH`], since a bond
/// lane holds about twice a Hertz lane's numbers (≈ 50 against 29); at 16 lanes the two batches
/// take ≈ 5 kB and 15 kB, well inside L1 (measured ≈ 5% faster than 64 lanes on the bonded
/// bench, within its noise; same bits).
const BOND_LANES: usize = GROUP;

/// Three components per lane, structure of arrays.
#[derive(Clone, Copy)]
struct Lanes3<const N: usize = BATCH> {
    x: [f64; N],
    y: [f64; N],
    z: [f64; N],
}

impl<const N: usize> Lanes3<N> {
    const ZERO: Lanes3<N> = Lanes3 { x: [0.0; N], y: [0.0; N], z: [0.0; N] };

    #[inline(always)]
    fn get(&self, b: usize) -> DVec3 {
        DVec3::new(self.x[b], self.y[b], self.z[b])
    }

    #[inline(always)]
    fn set(&mut self, b: usize, v: DVec3) {
        (self.x[b], self.y[b], self.z[b]) = (v.x, v.y, v.z);
    }
}

/// A batch of touching pairs in structure-of-arrays lanes: what the scan gathered (pair,
/// owner, separation, velocities, radii, damping, shear history), then the law's output.
struct Batch {
    len: usize,
    pair: [u32; BATCH],
    owner: [u32; BATCH],
    d: Lanes3,
    v_rel: Lanes3,
    omega_i: Lanes3,
    omega_j: Lanes3,
    history: Lanes3,
    r_i: [f64; BATCH],
    r_j: [f64; BATCH],
    damping_n: [f64; BATCH],
    damping_t: [f64; BATCH],
    // outputs
    force_on_i: Lanes3,
    n_cross_ft: Lanes3,
    c_i: [f64; BATCH],
    c_j: [f64; BATCH],
    normal_force: [f64; BATCH],
    r_eff: [f64; BATCH],
}

thread_local! {
    /// One Hertz–Mindlin batch per thread, reused by every block it runs: no allocation and
    /// no 15 kB of zeroing per block (the lanes past a batch's `len` hold an earlier batch's
    /// inputs, or zeros, whose outputs are never read).
    static HERTZ_BATCH: std::cell::RefCell<Option<Box<Batch>>> = const { std::cell::RefCell::new(None) };
}

impl Batch {
    /// This thread's batch (allocated on first use), empty.
    fn take() -> Box<Self> {
        let mut b = HERTZ_BATCH.with(|c| c.borrow_mut().take()).unwrap_or_else(|| Box::new(Self::new()));
        b.len = 0;
        b
    }

    fn give_back(b: Box<Self>) {
        HERTZ_BATCH.with(|c| *c.borrow_mut() = Some(b));
    }

    fn new() -> Self {
        Batch {
            len: 0,
            pair: [0; BATCH],
            owner: [0; BATCH],
            d: Lanes3::ZERO,
            v_rel: Lanes3::ZERO,
            omega_i: Lanes3::ZERO,
            omega_j: Lanes3::ZERO,
            history: Lanes3::ZERO,
            r_i: [0.0; BATCH],
            r_j: [0.0; BATCH],
            damping_n: [0.0; BATCH],
            damping_t: [0.0; BATCH],
            force_on_i: Lanes3::ZERO,
            n_cross_ft: Lanes3::ZERO,
            c_i: [0.0; BATCH],
            c_j: [0.0; BATCH],
            normal_force: [0.0; BATCH],
            r_eff: [0.0; BATCH],
        }
    }

    /// The contact law on every lane: one loop without branches (the law is branch-free,
    /// [`HertzMindlin::contact`]) that the compiler vectorises; IEEE arithmetic is exact per
    /// lane, so each lane equals the scalar law bit for bit. All `BATCH` lanes are computed
    /// (lanes past `len` hold stale inputs whose outputs are never read).
    #[inline(always)]
    fn apply_law<const UPDATE_HISTORY: bool>(&mut self, law: &HertzMindlin, dt: f64) {
        for b in 0..BATCH {
            let (r_i, r_j) = (self.r_i[b], self.r_j[b]);
            let d = self.d.get(b);
            let radius_sum = r_i + r_j;
            let r_eff = r_i * r_j / radius_sum;
            let input = PairInput {
                d,
                v_rel: self.v_rel.get(b),
                omega_i: self.omega_i.get(b),
                omega_j: self.omega_j.get(b),
                r_i,
                r_j,
            };
            let constants =
                PairConstants { radius_sum, r_eff, damping_n: self.damping_n[b], damping_t: self.damping_t[b] };
            let mut xi = self.history.get(b);
            let o = law.contact(&input, &constants, &mut xi, dt, UPDATE_HISTORY);
            self.history.set(b, xi);
            self.force_on_i.set(b, o.force_on_i);
            self.n_cross_ft.set(b, o.n_cross_ft);
            self.c_i[b] = o.c_i;
            self.c_j[b] = o.c_j;
            self.normal_force[b] = o.normal_force;
            self.r_eff[b] = r_eff;
        }
    }

    #[inline(always)]
    fn output(&self, b: usize) -> PairOutput {
        PairOutput {
            force_on_i: self.force_on_i.get(b),
            n_cross_ft: self.n_cross_ft.get(b),
            c_i: self.c_i[b],
            c_j: self.c_j[b],
            normal_force: self.normal_force[b],
        }
    }
}

/// The grain arrays sliced to one length (the particle count) and the pair arrays to another
/// (the pair count): one bounds check per index then covers every array read with it. A
/// check per array, as plain indexing gives, cost ≈ 25 instructions a bond in the bond gather
/// and 0.57 M instructions a step in the uncemented pack_10000 bench (cachegrind,
/// `docs/bond-cost-log.md`).
struct Checked<'a> {
    position: &'a [DVec3],
    velocity: &'a [DVec3],
    spin: &'a [DVec3],
    radius: &'a [f64],
    partner: &'a [u32],
    image: &'a [PeriodicImage],
    damping: &'a [[f64; 2]],
}

impl PairLoop<'_> {
    /// The grain and pair arrays as [`Checked`] slices.
    #[inline(always)]
    fn checked(&self) -> Checked<'_> {
        let (grains, pairs) = (self.position.len(), self.partner.len());
        Checked {
            position: &self.position[..grains],
            velocity: &self.velocity[..grains],
            spin: &self.angular_velocity[..grains],
            radius: &self.radius[..grains],
            partner: &self.partner[..pairs],
            image: &self.image[..pairs],
            damping: &self.damping[..pairs],
        }
    }

    /// The pairs of particles `particles`, whose shear histories (and, when `RECORD`, output
    /// records) are `history`, `records`: the slices of the pair range
    /// `first[particles.start]..first[particles.end]`.
    ///
    /// The pairs are scanned in order (particle by particle, each particle's list in order);
    /// the touching ones fill a `Batch`, the law runs on the whole batch in SIMD lanes, and
    /// the forces are applied in the same order. Each particle sums its own pairs locally
    /// and adds the sum once; partners receive their share at once.
    ///
    /// # Safety
    /// While this runs, no other thread accesses the forces or torques of `particles` or of
    /// their partners (the blocks of one schedule phase have disjoint write sets).
    /// `bond_states` are the states of the bonds `bond_base..` whose pairs are this block's
    /// (only with `BONDS`); yielded bonds are pushed onto `yielded`.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub unsafe fn run_block<const RECORD: bool, const ROLLING: bool, const BONDS: bool>(
        &self,
        particles: Range<usize>,
        history: &mut [DVec3],
        records: &mut [PairRecord],
        bond_states: BondStatesMut<'_>,
        yielded: &mut Vec<YieldEvent>,
        out: &SharedForces<'_>,
    ) {
        let pair0 = self.first[particles.start] as usize;
        assert_eq!(history.len(), self.first[particles.end] as usize - pair0);
        if RECORD {
            assert_eq!(records.len(), history.len());
        }
        let mut batch = Batch::take();
        let Checked { position, velocity, spin, radius, partner, image, damping, .. } = self.checked();
        // with bonds, the scan visits the unbonded pairs only (the bonded ones: the bond loop
        // below), in slot order
        let (unbonded_first, unbonded_slots) = (self.bonds.unbonded_first, self.bonds.unbonded_slots);
        if BONDS {
            assert_eq!(unbonded_first.len(), self.first.len(), "the unbonded pairs follow the list");
        }
        // the particle whose own pairs are being summed, and its sums
        let mut sums = OwnerSums::NONE;
        for i in particles {
            let (x_i, v_i, w_i, r_i) = (position[i], velocity[i], spin[i], radius[i]);
            let pairs = if BONDS {
                unbonded_first[i] as usize..unbonded_first[i + 1] as usize
            } else {
                self.first[i] as usize..self.first[i + 1] as usize
            };
            for m in pairs {
                let k = if BONDS { unbonded_slots[m] as usize } else { m };
                let j = partner[k] as usize;
                let d = x_i - position[j] - self.shifts.of(image[k]);
                let r_j = radius[j];
                let radius_sum = r_i + r_j;
                let xi = &mut history[k - pair0];
                if d.length_squared() >= radius_sum * radius_sum {
                    // apart: no force, history reset (written only when it changes)
                    if *xi != DVec3::ZERO {
                        *xi = DVec3::ZERO;
                    }
                    if RECORD {
                        records[k - pair0] = PairRecord::default();
                    }
                    continue;
                }
                let b = batch.len;
                batch.pair[b] = k as u32;
                batch.owner[b] = i as u32;
                batch.d.set(b, d);
                // relative velocity including the affine field across periodic images
                batch.v_rel.set(b, v_i - velocity[j] + self.strain_rate.apply(d));
                batch.omega_i.set(b, w_i);
                batch.omega_j.set(b, spin[j]);
                batch.history.set(b, *xi);
                batch.r_i[b] = r_i;
                batch.r_j[b] = r_j;
                let [damping_n, damping_t] = damping[k];
                batch.damping_n[b] = damping_n;
                batch.damping_t[b] = damping_t;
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
            if BONDS {
                self.evaluate_bonds::<RECORD>(bond_states, pair0, records, yielded, out);
            }
        }
        Batch::give_back(batch);
    }

    /// The law on a batch, then its forces applied in batch order; empties it.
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
        records: &mut [PairRecord],
        out: &SharedForces<'_>,
    ) {
        if batch.len == 0 {
            return;
        }
        if self.update_history {
            batch.apply_law::<true>(&self.law, self.dt);
        } else {
            batch.apply_law::<false>(&self.law, self.dt);
        }
        for b in 0..batch.len.min(BATCH) {
            let (k, i) = (batch.pair[b] as usize, batch.owner[b] as usize);
            if i != sums.owner {
                // SAFETY: forwarded contract
                unsafe { sums.flush(out) };
                *sums = OwnerSums { owner: i, force: DVec3::ZERO, torque: DVec3::ZERO };
            }
            let local = k - pair0;
            history[local] = batch.history.get(b);
            let o = batch.output(b);
            sums.force += o.force_on_i;
            sums.torque -= o.c_i * o.n_cross_ft;
            let mut torque_j = -(o.c_j * o.n_cross_ft);
            let j = self.partner[k] as usize;
            if ROLLING {
                let omega_rel = batch.omega_i.get(b) - batch.omega_j.get(b);
                let m = rolling::torque(self.rolling_friction, batch.r_eff[b], o.normal_force, omega_rel);
                sums.torque += m;
                torque_j -= m;
            }
            // SAFETY: j is a partner of this block's particles (caller's contract)
            unsafe { out.add(j, -o.force_on_i, torque_j) };
            if RECORD {
                records[local] = PairRecord { force_on_i: o.force_on_i, lever_i: o.c_i };
            }
        }
        batch.len = 0;
    }
}

/// The pair data of a run of consecutive bonds (up to [`BOND_LANES`]), in structure-of-arrays
/// lanes (as [`Batch`] for Hertz–Mindlin): the pair's motion, state and crack flag; then the
/// law's output. The bonds' states come from [`Bonds::state`](crate::bonds::Bonds::state)'s
/// groups by contiguous copies (no gather); the constants are read from their group in place.
struct BondBatch {
    /// the run is lanes `lo..len` of its constant group (lane `n` is bond `GROUP·g + n`)
    lo: usize,
    len: usize,
    /// the lane holds a bond still in its slot (false: broken this step or earlier, or
    /// outside `lo..len`)
    live: [bool; BOND_LANES],
    /// every lane is live (a whole group, and no bond broke in it since the last rebuild)
    all_live: bool,
    slot: [u32; BOND_LANES],
    owner: [u32; BOND_LANES],
    partner: [u32; BOND_LANES],
    d: Lanes3<BOND_LANES>,
    v_rel: Lanes3<BOND_LANES>,
    omega_i: Lanes3<BOND_LANES>,
    omega_j: Lanes3<BOND_LANES>,
    r_i: [f64; BOND_LANES],
    r_j: [f64; BOND_LANES],
    // the bond's constants are read from its group ([`ConstantGroup`]) where they lie
    cracked: [bool; BOND_LANES],
    crack_friction: [f64; BOND_LANES],
    /// the bonds' states, copied in from their group and back (contiguous copies)
    state: StateColumns<[f64; BOND_LANES]>,
    // output
    force_on_i: Lanes3<BOND_LANES>,
    torque_on_i: Lanes3<BOND_LANES>,
    torque_on_j: Lanes3<BOND_LANES>,
    c_i: [f64; BOND_LANES],
    /// the cement's loads with the tangential ones squared (no square root in the vector
    /// loop; the yield check takes it): `ΔN`, `|T|²`, `|M_t|`, `|M_b|²`
    loads_squared: [[f64; BOND_LANES]; 4],
    /// a bound on the loads from the yield check's coefficients ([`ConstantGroup::screen`]):
    /// `|N| a_0 + |T|' a_1 + |M_t| a_2 + |M_b|' a_3`, with `|·|'` the octagon bound on a
    /// tangent vector's length ([`length_bound_2`], ≤ 8.3% above it), so at least the
    /// loads' own bound (below 1: no point of the cement can yield; computed in the law's
    /// vector loop)
    screen_bound: [f64; BOND_LANES],
}

thread_local! {
    /// One bond batch per thread, reused by every block it runs.
    static BOND_BATCH: std::cell::RefCell<Option<Box<BondBatch>>> = const { std::cell::RefCell::new(None) };
}

/// A bond state that makes the law finite (a unit separation along x), for the lanes past a
/// block's last bond.
fn idle_state() -> BondState {
    BondState::at_rest(DVec3::X)
}

impl BondBatch {
    /// This thread's batch (allocated on first use).
    fn take() -> Box<Self> {
        BOND_BATCH.with(|c| c.borrow_mut().take()).unwrap_or_else(Self::new)
    }

    fn give_back(b: Box<Self>) {
        BOND_BATCH.with(|c| *c.borrow_mut() = Some(b));
    }

    fn new() -> Box<Self> {
        let x = Lanes3::<BOND_LANES> { x: [1.0; BOND_LANES], ..Lanes3::<BOND_LANES>::ZERO };
        // lanes past `len` hold harmless values (a unit separation along x)
        Box::new(BondBatch {
            lo: 0,
            len: 0,
            live: [false; BOND_LANES],
            all_live: false,
            slot: [0; BOND_LANES],
            owner: [0; BOND_LANES],
            partner: [0; BOND_LANES],
            d: x,
            v_rel: Lanes3::<BOND_LANES>::ZERO,
            omega_i: Lanes3::<BOND_LANES>::ZERO,
            omega_j: Lanes3::<BOND_LANES>::ZERO,
            r_i: [1.0; BOND_LANES],
            r_j: [1.0; BOND_LANES],
            cracked: [false; BOND_LANES],
            crack_friction: [0.0; BOND_LANES],
            state: StateColumns::default(),
            force_on_i: Lanes3::<BOND_LANES>::ZERO,
            torque_on_i: Lanes3::<BOND_LANES>::ZERO,
            torque_on_j: Lanes3::<BOND_LANES>::ZERO,
            c_i: [0.0; BOND_LANES],
            loads_squared: [[0.0; BOND_LANES]; 4],
            screen_bound: [0.0; BOND_LANES],
        })
    }

    /// Gather the pairs and crack flags of lanes `lo..hi` of constant group `group` (bonds
    /// `GROUP·group + lo..GROUP·group + hi`); the other lanes keep the harmless values of an
    /// earlier run and are not live. The grain and pair arrays are read through
    /// [`PairLoop::checked`], the bond arrays sliced to the run.
    #[inline(always)]
    fn gather(&mut self, l: &PairLoop, group: usize, lo: usize, hi: usize) {
        let hi = hi.min(BOND_LANES);
        let lo = lo.min(hi);
        let first = group * GROUP;
        let v = &l.bonds;
        (self.lo, self.len) = (lo, hi);
        self.live = [false; BOND_LANES];
        let Checked { position, velocity, spin, radius, partner, image, .. } = l.checked();
        let (slot, alive) = (&v.slot[first + lo..first + hi], &v.alive[first + lo..first + hi]);
        let pairs = &v.pairs[first + lo..first + hi];
        self.all_live = lo == 0 && hi == BOND_LANES && !alive.contains(&false);
        for (m, n) in (lo..hi).enumerate() {
            let (k, pair) = (slot[m] as usize, pairs[m]);
            debug_assert!(pair.partner == partner[k] && pair.image == image[k], "bond pairs stale against the list");
            let (i, j) = (pair.owner as usize, pair.partner as usize);
            let d = position[i] - position[j] - l.shifts.of(pair.image);
            // a bond broken since the last rebuild keeps its slot number, but the slot is no
            // longer its pair's bond: the lane is computed (harmlessly) and ignored
            self.live[n] = alive[m];
            self.slot[n] = k as u32;
            self.owner[n] = i as u32;
            self.partner[n] = j as u32;
            self.d.set(n, d);
            self.v_rel.set(n, velocity[i] - velocity[j] + l.strain_rate.apply(d));
            self.omega_i.set(n, spin[i]);
            self.omega_j.set(n, spin[j]);
            self.r_i[n] = radius[i];
            self.r_j[n] = radius[j];
        }
        self.gather_cracks(v, group, lo, hi);
    }

    /// The crack flags of lanes `lo..hi` of constant group `group` (the law reads the other
    /// constants from the group itself: all its lanes, those outside `lo..hi` other blocks'
    /// bonds or padding, computed and ignored).
    #[inline(always)]
    fn gather_cracks(&mut self, v: &BondView, group: usize, lo: usize, hi: usize) {
        // cracked cement (`cracked` may be shorter than the bonds: missing entries are intact)
        let first = group * GROUP;
        let known = v.cracked.len().clamp(first + lo, first + hi) - first;
        self.cracked = [false; BOND_LANES];
        self.cracked[lo..known].copy_from_slice(&v.cracked[first + lo..first + known]);
        self.crack_friction = [0.0; BOND_LANES];
        if self.cracked.contains(&true) {
            // the cold geometry (a cache line per bond) is read only for a cracked bond
            for n in lo..hi {
                if self.cracked[n] {
                    let g = &v.geometry[first + n];
                    self.crack_friction[n] = v.cements[g.cement as usize].after_failure.crack_friction();
                }
            }
        }
    }

    /// The run's lanes `lo..len` from `states`' group `group`, and the idle state in the
    /// others.
    #[inline(always)]
    fn load_states(&mut self, states: &BondStatesMut<'_>, group: usize) {
        states.load(group, &mut self.state);
        let (lo, len) = (self.lo, self.len);
        if lo > 0 || len < BOND_LANES {
            for n in (0..lo).chain(len..BOND_LANES) {
                self.state.set(n, &idle_state());
            }
        }
    }

    /// The run's lanes `lo..len` back to `states`' group `group`.
    #[inline(always)]
    fn store_states(&mut self, states: &mut BondStatesMut<'_>, group: usize) {
        states.store(group, &self.state);
    }

    #[inline(always)]
    fn input(&self, b: usize) -> BondInput {
        BondInput {
            d: self.d.get(b),
            v_rel: self.v_rel.get(b),
            omega_i: self.omega_i.get(b),
            omega_j: self.omega_j.get(b),
            r_i: self.r_i[b],
            r_j: self.r_j[b],
        }
    }

    #[inline(always)]
    fn constants(&self, c: &ConstantGroup, b: usize) -> BondConstants {
        BondConstants {
            stiffness: BondStiffness {
                normal: c.stiffness[0][b],
                shear: c.stiffness[1][b],
                twisting: c.stiffness[2][b],
                bending: c.stiffness[3][b],
            },
            preload: c.preload[b],
            preload_shear: glam::DVec2::new(c.preload_shear[0][b], c.preload_shear[1][b]),
            formed_distance: c.formed_distance[b],
            damping: [c.damping[0][b], c.damping[1][b]],
            crack: Crack { cracked: self.cracked[b], friction: self.crack_friction[b] },
        }
    }

    #[inline(always)]
    fn set_output(&mut self, c: &ConstantGroup, b: usize, o: &crate::contact::bond::BondOutput) {
        self.force_on_i.set(b, o.force_on_i);
        self.torque_on_i.set(b, o.torque_on_i);
        self.torque_on_j.set(b, o.torque_on_j);
        self.c_i[b] = o.c_i;
        let (t, m) = (o.shear_load, o.bending_load);
        self.loads_squared[0][b] = o.loads[0];
        self.loads_squared[1][b] = length_squared_2(t);
        self.loads_squared[2][b] = o.loads[2];
        self.loads_squared[3][b] = length_squared_2(m);
        self.screen_bound[b] = screen_bound(o, [0, 1, 2, 3].map(|m| f64::from(c.screen[m][b])));
    }

    /// Lane `b`'s cement loads `ΔN`, `|T|`, `|M_t|`, `|M_b|` (the square roots of the
    /// squared ones, the scalar law's loads bit for bit).
    #[inline(always)]
    fn loads(&self, b: usize) -> [f64; 4] {
        let l = self.loads_squared.map(|l| l[b]);
        [l[0], l[1].sqrt(), l[2], l[3].sqrt()]
    }

    /// The bond law on every lane, the states read and written in place: one branch-free
    /// loop the compiler vectorises, with the small-spin rotation (the caller checked every
    /// spin is small).
    #[inline(always)]
    fn apply_law<const ADVANCE: bool, const CRACKS: bool>(&mut self, c: &ConstantGroup, dt: f64) {
        // the centre distances first, a loop of their own: the square root and the division
        // that head each lane's chain then overlap across the lanes (two arrays, not an array
        // of pairs, which the vector loop would interleave)
        let (mut distance, mut inverse) = ([0.0; BOND_LANES], [0.0; BOND_LANES]);
        for b in 0..BOND_LANES {
            (distance[b], inverse[b]) = centre_distance(self.d.get(b));
        }
        for b in 0..BOND_LANES {
            let r = (distance[b], inverse[b]);
            let input = self.input(b);
            let mut state = self.state.get(b);
            let o =
                bond_force_at::<ADVANCE, CRACKS>(&mut state, &self.constants(c, b), &input, r, dt, PairRotation::small);
            if ADVANCE {
                self.state.set(b, &state);
            }
            self.set_output(c, b, &o);
        }
    }

    /// The law lane by lane with the general rotation (a run with a fast spin).
    fn apply_law_scalar(&mut self, c: &ConstantGroup, dt: f64, advance: bool) {
        for b in 0..self.len {
            if !self.live[b] {
                continue;
            }
            let input = self.input(b);
            let mut state = self.state.get(b);
            let o = bond_force(&mut state, &self.constants(c, b), &input, dt, advance);
            self.state.set(b, &state);
            self.set_output(c, b, &o);
        }
    }

    /// The law on the lanes: vectorised when every spin is small (lanes that are not live
    /// included: their pairs are real and finite).
    ///
    /// Not inlined on purpose: as a function of its own the batch is a `&mut` argument, which
    /// tells the vectoriser it aliases nothing (inlined into the bond loop the law ran scalar,
    /// at half the speed — measured).
    #[inline(never)]
    fn run_law(&mut self, c: &ConstantGroup, dt: f64, advance: bool) {
        let mut largest: f64 = 0.0;
        let mut cracks = false;
        for b in 0..BOND_LANES {
            largest = largest.max(spin_bound_squared(&self.input(b), dt));
            cracks |= self.cracked[b];
        }
        // the bound with a margin of 1% over rounding: every lane's spin is then small
        let small = largest < (0.99 * SMALL_SPIN) * (0.99 * SMALL_SPIN);
        match (small, advance, cracks) {
            (true, true, false) => self.apply_law::<true, false>(c, dt),
            (true, true, true) => self.apply_law::<true, true>(c, dt),
            (true, false, false) => self.apply_law::<false, false>(c, dt),
            (true, false, true) => self.apply_law::<false, true>(c, dt),
            (false, advance, _) => self.apply_law_scalar(c, dt, advance),
        }
    }
}

impl PairLoop<'_> {
    /// The bonds of a block (`states` are bonds `bond_base..`, in slot order), in runs of
    /// [`BOND_LANES`]: gathered, the law applied to their states in place, their forces applied
    /// to both grains, and the yield check of each cement (on steps that advance the state; a
    /// cheap bound first, the full check only where it reaches 1).
    ///
    /// # Safety
    /// As [`run_block`](Self::run_block).
    #[inline(never)]
    #[allow(clippy::too_many_arguments)]
    unsafe fn evaluate_bonds<const RECORD: bool>(
        &self,
        mut states: BondStatesMut<'_>,
        pair0: usize,
        records: &mut [PairRecord],
        yielded: &mut Vec<YieldEvent>,
        out: &SharedForces<'_>,
    ) {
        if states.is_empty() {
            return;
        }
        let (bond_base, end) = (states.range().start, states.range().end);
        let mut batch = BondBatch::take();
        // the owner's own bonds are summed locally, as its contacts are (bonds are in slot
        // order, so an owner's bonds are consecutive)
        let mut sums = OwnerSums::NONE;
        // runs aligned with the constant groups: whole groups but for the block's first and
        // last, which take the group's lanes inside the block
        for group in bond_base / GROUP..end.div_ceil(GROUP) {
            let first = group * GROUP;
            let (lo, hi) = (bond_base.max(first) - first, end.min(first + GROUP) - first);
            let at = first + lo - bond_base; // the run's first state in the view
            prefetch_run(self, &states, group + PREFETCH_AHEAD);
            batch.gather(self, group, lo, hi);
            batch.load_states(&states, group);
            batch.run_law(&self.bonds.constants[group], self.dt, self.update_history);
            if self.update_history {
                if !batch.all_live {
                    for n in lo..hi {
                        if batch.live[n] {
                            continue;
                        }
                        batch.state.set(n, &states.get(at + n - lo)); // a bond no longer in its slot keeps its state
                    }
                }
                batch.store_states(&mut states, group);
            }
            // SAFETY: forwarded contract
            unsafe { self.apply_bonds::<RECORD>(&batch, first, pair0, &mut sums, records, yielded, out) };
        }
        // SAFETY: forwarded contract
        unsafe { sums.flush(out) };
        BondBatch::give_back(batch);
    }

    /// The forces of a run's live bonds on both grains, their records, and their cements'
    /// yield checks.
    ///
    /// # Safety
    /// As [`run_block`](Self::run_block).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    unsafe fn apply_bonds<const RECORD: bool>(
        &self,
        batch: &BondBatch,
        first: usize,
        pair0: usize,
        sums: &mut OwnerSums,
        records: &mut [PairRecord],
        yielded: &mut Vec<YieldEvent>,
        out: &SharedForces<'_>,
    ) {
        let v = &self.bonds;
        // read once: the compiler cannot tell that the force writes below leave it unchanged
        let check_yield = self.update_history;
        for b in batch.lo..batch.len.min(BOND_LANES) {
            if !batch.all_live && !batch.live[b] {
                continue;
            }
            let (i, j, bond) = (batch.owner[b] as usize, batch.partner[b] as usize, first + b);
            let f = batch.force_on_i.get(b);
            if i != sums.owner {
                // SAFETY: forwarded contract
                unsafe { sums.flush(out) };
                *sums = OwnerSums { owner: i, force: DVec3::ZERO, torque: DVec3::ZERO };
            }
            sums.force += f;
            sums.torque += batch.torque_on_i.get(b);
            // SAFETY: j is one of the block's partners (caller's contract)
            unsafe { out.add(j, -f, batch.torque_on_j.get(b)) };
            if RECORD {
                records[batch.slot[b] as usize - pair0] = PairRecord { force_on_i: f, lever_i: batch.c_i[b] };
            }
            // no yield check on set-up calls, where the bound shows no point can yield, nor for
            // cement that failed already (tested last: the bound is below 1 for most bonds)
            if !check_yield || batch.screen_bound[b] < 1.0 || batch.cracked[b] {
                continue;
            }
            let l = batch.loads(b);
            let g = &v.geometry[bond];
            let loads =
                BondLoads { normal_force: l[0], shear_force: l[1], twisting_moment: l[2], bending_moment: l[3] };
            if let BondOutcome::Yielded { location, failure, stress_ratio } =
                check_cement_at(&v.points[bond], g.cement_radius, &loads, &v.cements[g.cement as usize].criterion)
            {
                yielded.push(YieldEvent { bond: bond as u32, location, failure, stress_ratio });
            }
        }
    }
}

/// The yield screen's bound for a bond's output `o` and its coefficients `a`: `|N| a_0 +
/// |T|' a_1 + |M_t| a_2 + |M_b|' a_3` (the batch's `screen_bound`).
#[inline(always)]
fn screen_bound(o: &crate::contact::bond::BondOutput, a: [f64; 4]) -> f64 {
    let l = o.loads;
    l[0].abs() * a[0] + length_bound_2(o.shear_load) * a[1] + l[2] * a[2] + length_bound_2(o.bending_load) * a[3]
}

/// How far ahead (runs) the bond loop asks for its streams.
const PREFETCH_AHEAD: usize = 2;

/// Ask the memory system for constant group `group`, the same group of the states, and the
/// group's pair slots and pairs.
#[inline(always)]
fn prefetch_run(l: &PairLoop, states: &BondStatesMut<'_>, group: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        if group * GROUP >= states.range().end {
            return;
        }
        #[inline(always)]
        fn lines<T>(p: *const T) {
            let p = p as *const i8;
            let mut o = 0;
            while o < std::mem::size_of::<T>() {
                // SAFETY: prefetch has no effect on memory, whatever the address
                unsafe { _mm_prefetch(p.wrapping_add(o), _MM_HINT_T0) };
                o += 64;
            }
        }
        lines(states.group_address(group));
        lines(&l.bonds.constants[group]);
        lines(l.bonds.slot[group * GROUP..].as_ptr() as *const [u32; GROUP]);
        lines(l.bonds.pairs[group * GROUP..].as_ptr() as *const [BondPair; GROUP]);
    }
}

/// The running sums of one particle's own pairs.
struct OwnerSums {
    owner: usize,
    force: DVec3,
    torque: DVec3,
}

impl OwnerSums {
    const NONE: OwnerSums = OwnerSums { owner: usize::MAX, force: DVec3::ZERO, torque: DVec3::ZERO };

    /// Add the sums to the owner (once, after its last touching pair).
    ///
    /// # Safety
    /// The owner belongs to the block being run.
    #[inline(always)]
    unsafe fn flush(&self, out: &SharedForces<'_>) {
        if self.owner != usize::MAX {
            unsafe { out.add(self.owner, self.force, self.torque) };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::bond::frame_for_normal;
    use rand::{RngExt, SeedableRng};

    /// A batch of random bonds around separation 2R (some in gaps, some overlapping), loaded
    /// states, mixed velocities and spins; `cracked` marks which lanes have cracked cement and
    /// `spin` scales the angular velocities (rad per step: `spin / dt`).
    #[allow(clippy::needless_range_loop)] // one lane of a dozen arrays per step
    fn random_batch(
        rng: &mut rand_chacha::ChaCha8Rng,
        cracked: &[bool],
        spin: f64,
        dt: f64,
    ) -> (Box<BondBatch>, Box<ConstantGroup>) {
        let mut batch = BondBatch::new();
        let mut c = Box::new(ConstantGroup::EMPTY);
        batch.len = BOND_LANES;
        let mut unit =
            || DVec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
        for n in 0..BOND_LANES {
            let r = 1e-4;
            let d = unit().normalize() * r * (2.0 + 0.02 * unit().x);
            batch.live[n] = true;
            batch.d.set(n, d);
            batch.v_rel.set(n, unit() * 1e-2);
            batch.omega_i.set(n, unit() * spin / dt);
            batch.omega_j.set(n, unit() * spin / dt);
            (batch.r_i[n], batch.r_j[n]) = (r * (1.0 + 0.2 * unit().x), r);
            c.stiffness[0][n] = 2e6 * (1.0 + 0.5 * unit().x);
            c.stiffness[1][n] = 1e6;
            c.stiffness[2][n] = 1e-3;
            c.stiffness[3][n] = 2e-3;
            c.damping[0][n] = 1e-3;
            c.damping[1][n] = 5e-4;
            c.preload[n] = 0.1 * unit().x.abs();
            (c.preload_shear[0][n], c.preload_shear[1][n]) = (1e-3 * unit().x, 1e-3 * unit().y);
            c.formed_distance[n] = d.length() * (1.0 + 1e-3 * unit().x);
            c.screen.iter_mut().enumerate().for_each(|(m, a)| a[n] = 1e-3 * (m + 1) as f32);
            batch.cracked[n] = cracked[n];
            batch.crack_friction[n] = if cracked[n] { 0.5 } else { 0.0 };
            let tilt = (d.normalize() + 1e-3 * unit()).normalize();
            let state = BondState {
                frame: frame_for_normal(tilt),
                shear_force: glam::DVec2::new(1e-3 * unit().x, 1e-3 * unit().y),
                twisting_moment: 1e-7 * unit().x,
                bending_moment: glam::DVec2::new(1e-7 * unit().x, 1e-7 * unit().y),
            };
            batch.state.set(n, &state);
        }
        (batch, c)
    }

    /// The unbonded pairs are every slot without a bond, particle by particle, in slot order;
    /// none without bonds.
    #[test]
    fn unbonded_pairs_are_the_slots_without_a_bond_in_order() {
        // three particles with 3, 0 and 2 pairs; slots 1 and 4 bonded
        let first = [0, 3, 3, 5];
        let bond = [NO_BOND, 7, NO_BOND, NO_BOND, 2];
        let u = UnbondedPairs::of(&first, &bond);
        assert_eq!(u.first, vec![0, 2, 2, 3]);
        assert_eq!(u.slots, vec![0, 2, 3]);
        assert_eq!(UnbondedPairs::of(&first, &[]), UnbondedPairs::default());
    }

    /// The engine's batched law (vectorised, with the intact-only and small-spin variants)
    /// gives each lane the scalar [`bond_force`] bit for bit: for intact batches, batches with
    /// cracked cement in some lanes, fast spins (the scalar path), with and without advancing.
    #[test]
    fn the_batched_bond_law_equals_the_scalar_law_bit_for_bit() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let dt = 1e-8;
        let some_cracked: Vec<bool> = (0..BOND_LANES).map(|n| n % 3 == 1).collect();
        let none = vec![false; BOND_LANES];
        for (cracked, spin) in [(&none, 1e-5), (&some_cracked, 1e-5), (&none, 3e-3), (&some_cracked, 3e-3)] {
            for advance in [true, false] {
                let (mut batch, c) = random_batch(&mut rng, cracked, spin, dt);
                let before = (0..BOND_LANES).map(|n| (batch.state.get(n), batch.constants(&c, n), batch.input(n)));
                let expected: Vec<_> = before
                    .map(|(mut s, c, input)| {
                        let o = bond_force(&mut s, &c, &input, dt, advance);
                        (s, o)
                    })
                    .collect();
                batch.run_law(&c, dt, advance);
                for (n, (s, o)) in expected.iter().enumerate() {
                    let what = format!("lane {n}, cracked {}, spin {spin}, advance {advance}", cracked[n]);
                    assert_eq!(batch.force_on_i.get(n), o.force_on_i, "{what}");
                    assert_eq!(batch.torque_on_i.get(n), o.torque_on_i, "{what}");
                    assert_eq!(batch.torque_on_j.get(n), o.torque_on_j, "{what}");
                    assert_eq!(batch.c_i[n], o.c_i, "{what}");
                    assert_eq!(batch.loads(n), o.loads, "{what}");
                    // the yield screen's bound, computed in the vector loop, from the scalar
                    // output; at least the loads' own bound, by at most 8.3%
                    let a = [0, 1, 2, 3].map(|m| f64::from(c.screen[m][n]));
                    let bound = screen_bound(o, a);
                    assert_eq!(batch.screen_bound[n], bound, "{what}");
                    let l = o.loads;
                    let own = l[0].abs() * a[0] + l[1] * a[1] + l[2] * a[2] + l[3] * a[3];
                    assert!(bound >= own && bound <= 1.083 * own, "{what}: {bound} against {own}");
                    if advance {
                        assert_eq!(batch.state.get(n), *s, "{what}");
                    }
                }
            }
        }
    }
}
