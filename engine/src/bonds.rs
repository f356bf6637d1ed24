//! The cemented bonds of a pack: per-bond state in structure-of-arrays form, keyed by grain
//! ids, laid out in the neighbour list's pair-slot order.
//!
//! Identity: a bond is keyed by the unordered id pair ([`PairKey`]) and its vectors are
//! stored as seen from its current owner in the neighbour list (`owner_is_lo` says which grain
//! that is); when a rebuild hands the pair to the other grain, the vectors are negated
//! (the bond frame turned by π about a tangent axis: `BondState::flipped`), so the hot loop reads them as they are. Every neighbour rebuild re-attaches the bonds to their new pair slots (bonded
//! pairs are always listed, whatever their distance: the list's *forced* pairs) and re-orders
//! the arrays by slot, so the bonds of a block of the pair loop are a contiguous range and the
//! blocks of a phase update disjoint bond states. A bond that breaks is detached from its slot
//! at once (the pair is a Hertz–Mindlin contact from the next force call) and dropped from the
//! arrays at the next rebuild; its record stays in [`Bonds::broken`]. With a cement whose
//! [`AfterFailure`] is `Confined`, a bond whose cement yields instead *cracks*: it is recorded
//! in [`Bonds::broken`] the same way but stays in its slot with the cracked law (compression
//! and friction only, [`crate::contact::bond`]) until one of its grains is crushed.

use crate::bond_constants::{BondConstantGroups, LoopConstants};
use crate::bond_states::BondStates;
use crate::contact::bond::{flip_tangent, normal_increment, BondConstants, BondState, BondStiffness, Crack};
use crate::neighbor::{owns, NeighborList};
use crate::pair_state::PairKey;
use contact_laws::yield_check::{FailureMode, YieldCriterion, YieldLocation};
use glam::{DVec2, DVec3};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// The smallest `f32` not below `x` (NaN stays NaN; beyond `f32::MAX`, infinity).
pub fn f32_at_least(x: f64) -> f32 {
    let f = x as f32;
    if (f as f64) < x {
        next_up(f)
    } else {
        f
    }
}

/// The next `f32` above a finite `f` (`f32::next_up`, which needs Rust 1.86; MSRV is 1.85).
fn next_up(f: f32) -> f32 {
    if f == 0.0 {
        f32::from_bits(1)
    } else if f > 0.0 {
        f32::from_bits(f.to_bits() + 1)
    } else {
        f32::from_bits(f.to_bits() - 1)
    }
}

/// "No bond" in [`NeighborList::bond`].
pub const NO_BOND: u32 = u32::MAX;

/// A cement: what its bonds yield by, and what is left of a bond whose cement yielded.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cement {
    /// a label for outputs (e.g. "epoxy")
    pub name: String,
    pub criterion: YieldCriterion,
    /// what a yielded bond becomes (default: a Hertz–Mindlin contact)
    #[serde(default)]
    pub after_failure: AfterFailure,
}

/// What a bond becomes once its cement yields.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case")]
pub enum AfterFailure {
    /// The cement is gone from the mechanics: the pair is an ordinary Hertz–Mindlin contact
    /// from its current overlap, zero shear history (PFC's parallel bond, LIGGGHTS' bond
    /// forks).
    #[default]
    Contact,
    /// The cracked cement stays between the grains, confined (Dvorkin & Yin 1995, Fig. 8:
    /// "the grains stayed intact with the failure being localized within the epoxy"): it
    /// carries compression with the bond's normal stiffness and traction profile, no tension
    /// (the pair opens at zero normal force and closes again where it opened), shear only by
    /// Coulomb friction `|F_s| ≤ μ F_n` on the crack, and no twisting or bending moment.
    Confined {
        /// Coulomb coefficient of the crack
        friction: f64,
    },
}

impl AfterFailure {
    /// The Coulomb coefficient of cracked cement (0 where failed cement does not stay).
    pub fn crack_friction(&self) -> f64 {
        match *self {
            AfterFailure::Confined { friction } => friction,
            AfterFailure::Contact => 0.0,
        }
    }
}

/// The yield candidate points of a bond with their tractions per unit load
/// (`contact_laws::yield_check::cement_points`).
pub type YieldPoints = [(YieldLocation, [f64; 4]); 3];

/// How a bond was formed (cold data: outputs, crushing, energy).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BondGeometry {
    /// radius `a` of the direct contact when the cement set, m (0: point contact or apart)
    pub contact_radius: f64,
    /// radius `b` of the cemented disk, m
    pub cement_radius: f64,
    /// minimum half-gap `h0` of separated grains, m (0 otherwise)
    pub gap: f64,
    /// `2R1R2/(R1+R2)`, m
    pub equivalent_radius: f64,
    /// volume of its cement, m³
    pub cement_volume: f64,
    /// Hertz elastic energy of the direct contact when the cement set, J
    pub formed_energy: f64,
    /// the step the cement set
    pub formed_step: u64,
    /// index into [`Bonds::cements`]
    pub cement: u16,
    /// fraction of the incremental normal load the direct contact carries (`χ`)
    #[serde(default)]
    pub inner_load_fraction: f64,
    /// incremental normal traction at `a⁺` per unit load, Pa/N (the cement's support there)
    #[serde(default)]
    pub contact_edge_traction: f64,
}

/// Why a bond broke.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "cause", rename_all = "snake_case")]
pub enum BreakCause {
    /// the cement yielded (the check's location, mode and stress ratio)
    Yield { location: YieldLocation, failure: FailureMode, stress_ratio: f64 },
    /// one of its grains was crushed
    GrainCrushed,
}

/// A bond that broke.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BondEvent {
    pub step: u64,
    /// s
    pub time: f64,
    pub ids: [u64; 2],
    pub cause: BreakCause,
    pub geometry: BondGeometry,
}

impl BondEvent {
    /// `center`, `contact_edge`, `cement_edge`, `interior`, `bond` or `grain_crushed`.
    pub fn location_name(&self) -> &'static str {
        match self.cause {
            BreakCause::Yield { location, .. } => location.name(),
            BreakCause::GrainCrushed => "grain_crushed",
        }
    }
}

/// The state of a pair's cement, as outputs code it (`/bonds` `state`, Rerun class ids).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[repr(u8)]
pub enum BondStatus {
    /// grain–grain contact without cement
    Contact = 0,
    Intact = 1,
    /// cement failed at the bond centre (soft cement, point contact)
    BrokenAtCentre = 2,
    /// cement failed next to the direct contact (soft cement, precompacted)
    BrokenAtContactEdge = 3,
    /// cement failed at its outer edge (stiff cement)
    BrokenAtCementEdge = 4,
    /// cement failed inside, at an interior traction peak
    BrokenInside = 5,
    /// a grain of the bond was crushed
    BrokenByCrushing = 6,
    /// a whole-bond criterion (bpm/rotational) was met
    BrokenAsAWhole = 7,
}

impl BondStatus {
    pub const ALL: [BondStatus; 8] = [
        BondStatus::Contact,
        BondStatus::Intact,
        BondStatus::BrokenAtCentre,
        BondStatus::BrokenAtContactEdge,
        BondStatus::BrokenAtCementEdge,
        BondStatus::BrokenInside,
        BondStatus::BrokenByCrushing,
        BondStatus::BrokenAsAWhole,
    ];

    pub fn label(self) -> &'static str {
        match self {
            BondStatus::Contact => "contact (no cement)",
            BondStatus::Intact => "bond intact",
            BondStatus::BrokenAtCentre => "bond broken at centre",
            BondStatus::BrokenAtContactEdge => "bond broken at contact edge",
            BondStatus::BrokenAtCementEdge => "bond broken at cement edge",
            BondStatus::BrokenInside => "bond broken inside the cement",
            BondStatus::BrokenByCrushing => "bond broken: grain crushed",
            BondStatus::BrokenAsAWhole => "bond broken (whole-bond criterion)",
        }
    }

    pub fn of(cause: &BreakCause) -> Self {
        match cause {
            BreakCause::GrainCrushed => BondStatus::BrokenByCrushing,
            BreakCause::Yield { location, .. } => match location {
                YieldLocation::Center => BondStatus::BrokenAtCentre,
                YieldLocation::ContactEdge => BondStatus::BrokenAtContactEdge,
                YieldLocation::CementEdge => BondStatus::BrokenAtCementEdge,
                YieldLocation::Interior => BondStatus::BrokenInside,
                YieldLocation::Bond => BondStatus::BrokenAsAWhole,
            },
        }
    }
}

/// Every bond of a pack for the outputs: intact ones, then broken ones, with their geometry
/// and (intact only) stiffnesses.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BondNetwork {
    /// grain ids, two per bond
    pub ids: Vec<u64>,
    /// [`BondStatus`] codes
    pub state: Vec<u8>,
    /// m
    pub contact_radius: Vec<f64>,
    /// m
    pub cement_radius: Vec<f64>,
    /// minimum half-gap h0, m
    pub gap: Vec<f64>,
    /// normal, shear (N/m), twisting, bending (N·m/rad) — zero for broken bonds
    pub stiffness: Vec<[f64; 4]>,
}

/// A new bond, as formed by cementation.
#[derive(Clone, Debug, PartialEq)]
pub struct NewBond {
    pub ids: [u64; 2],
    pub stiffness: BondStiffness,
    pub damping: [f64; 2],
    /// normal force of the direct contact when the cement set, N
    pub preload: f64,
    /// its tangential force on `ids[0]`, N
    pub preload_shear: DVec3,
    /// `(x_0 − x_1)` at formation (minimum image), m
    pub separation: DVec3,
    pub points: YieldPoints,
    pub geometry: BondGeometry,
}

/// The intact bonds (SoA, in pair-slot order after every rebuild) and the broken ones.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Bonds {
    pub key: Vec<PairKey>,
    /// pair slot in the neighbour list
    pub slot: Vec<u32>,
    /// the pair's owner (the grain the state is seen from) is `key.lo`
    pub owner_is_lo: Vec<bool>,
    /// false once broken (until the next rebuild drops it)
    pub alive: Vec<bool>,
    /// the cement yielded and stays as confined, cracked cement ([`AfterFailure::Confined`]):
    /// the bond stays in the pair loop with its cracked law; its failure is in `broken`
    #[serde(default)]
    pub cracked: Vec<bool>,
    /// stiffnesses, damping, preload (normal and tangential), distance at formation and yield
    /// screen: what the pair loop reads of every bond every step, in groups of the loop's
    /// lanes ([`BondConstantGroups`]; [`stiffness_of`](Self::stiffness_of),
    /// [`constants`](Self::constants) for one bond's)
    pub loop_constants: BondConstantGroups,
    /// the dynamic state, as seen from the owner (`owner_is_lo`), in groups of the loop's lanes
    /// as the constants ([`BondStates`])
    pub state: BondStates,
    pub points: Vec<YieldPoints>,
    pub geometry: Vec<BondGeometry>,
    pub cements: Vec<Cement>,
    /// every bond that broke, in the order it broke
    pub broken: Vec<BondEvent>,
}

impl Bonds {
    /// Intact bonds (not yet dropped by a rebuild, alive, and not cracked).
    pub fn intact(&self) -> usize {
        (0..self.key.len()).filter(|&b| self.is_intact(b)).count()
    }

    /// Bond `b` is alive and its cement has not yielded.
    pub fn is_intact(&self, b: usize) -> bool {
        self.alive[b] && !self.is_cracked(b)
    }

    /// Bond `b`'s constants: stiffnesses, preload, distance at formation, damping, crack.
    pub fn constants(&self, b: usize) -> BondConstants {
        let crack = if self.is_cracked(b) {
            Crack {
                cracked: true,
                friction: self.cements[self.geometry[b].cement as usize].after_failure.crack_friction(),
            }
        } else {
            Crack::INTACT
        };
        let c = self.loop_constants.get(b);
        BondConstants {
            stiffness: BondStiffness::from_array(c.stiffness),
            preload: c.preload,
            preload_shear: DVec2::from_array(c.preload_shear),
            formed_distance: c.formed_distance,
            damping: c.damping,
            crack,
        }
    }

    /// Bond `b`'s stiffnesses.
    pub fn stiffness_of(&self, b: usize) -> BondStiffness {
        BondStiffness::from_array(self.loop_constants.get(b).stiffness)
    }

    /// Bond `b`'s direct-contact normal force when the cement set, N.
    pub fn preload_of(&self, b: usize) -> f64 {
        self.loop_constants.get(b).preload
    }

    /// Bond `b`'s preload shear, along its frame's tangent axes.
    pub fn preload_shear_of(&self, b: usize) -> DVec2 {
        self.loop_constants.preload_shear(b)
    }

    fn set_preload_shear(&mut self, b: usize, f: DVec2) {
        self.loop_constants.set_preload_shear(b, f)
    }

    /// The normal force increment bond `b`'s cement carries at centre distance `r`, N
    /// (compression positive; [`normal_increment`]).
    pub fn normal_increment(&self, b: usize, r: f64) -> f64 {
        let c = self.loop_constants.get(b);
        normal_increment(c.stiffness[0], c.formed_distance, r)
    }

    /// Bond `b`'s cement yielded and stays as cracked cement.
    pub fn is_cracked(&self, b: usize) -> bool {
        self.cracked.get(b).copied().unwrap_or(false)
    }

    /// Cracked bonds still in the pair loop.
    pub fn cracked_count(&self) -> usize {
        (0..self.key.len()).filter(|&b| self.alive[b] && self.is_cracked(b)).count()
    }

    pub fn len(&self) -> usize {
        self.key.len()
    }

    pub fn is_empty(&self) -> bool {
        self.key.is_empty()
    }

    /// Add bonds (their pair slots are set by the next [`attach`](Self::attach)); their cements
    /// must be in [`cements`](Self::cements) already.
    pub fn add(&mut self, bonds: Vec<NewBond>) -> Result<(), String> {
        let existing: std::collections::HashSet<PairKey> = self.key.iter().copied().collect();
        for b in bonds {
            let cement = self
                .cements
                .get(b.geometry.cement as usize)
                .ok_or_else(|| format!("bond {:?}: no cement {}", b.ids, b.geometry.cement))?;
            let screen = contact_laws::yield_check::screening_coefficients(
                &b.points,
                b.geometry.cement_radius,
                &cement.criterion,
            )
            .map(f32_at_least);
            let (key, flipped) = PairKey::oriented(b.ids[0], b.ids[1]);
            if existing.contains(&key) {
                return Err(format!("grains {} and {} are bonded already", key.lo, key.hi));
            }
            let seen_from_lo = |v: DVec3| if flipped { -v } else { v };
            let d = seen_from_lo(b.separation);
            self.key.push(key);
            self.slot.push(u32::MAX);
            self.owner_is_lo.push(true);
            self.alive.push(true);
            self.cracked.resize(self.key.len() - 1, false);
            self.cracked.push(false);
            let state = BondState::at_rest(d.normalize());
            let preload_shear = state.to_frame(seen_from_lo(b.preload_shear));
            self.loop_constants.push(&LoopConstants {
                stiffness: b.stiffness.as_array(),
                damping: b.damping,
                preload: b.preload,
                preload_shear: preload_shear.to_array(),
                formed_distance: d.length(),
                screen,
            });
            self.state.push(&state);
            self.points.push(b.points);
            self.geometry.push(b.geometry);
        }
        Ok(())
    }

    /// The index pairs (owner, partner) that the neighbour list must hold: every intact bond.
    pub fn forced_pairs(&self, ids: &[u64]) -> Vec<(u32, u32)> {
        if self.key.is_empty() {
            return Vec::new();
        }
        let index: HashMap<u64, u32> = ids.iter().enumerate().map(|(i, id)| (*id, i as u32)).collect();
        let n = ids.len();
        let mut pairs: Vec<(u32, u32)> = self
            .key
            .iter()
            .zip(&self.alive)
            .filter(|(_, a)| **a)
            .map(|(k, _)| {
                let (a, b) = (index[&k.lo], index[&k.hi]);
                if owns(n, a as usize, b as usize) {
                    (a, b)
                } else {
                    (b, a)
                }
            })
            .collect();
        pairs.sort_unstable();
        pairs
    }

    /// After a neighbour rebuild: drop broken bonds, find every bond's pair slot, order the
    /// arrays by slot, and point the list's `bond` array at them.
    pub fn attach(&mut self, nl: &mut NeighborList, ids: &[u64]) {
        if self.key.is_empty() {
            nl.bond.clear();
            return;
        }
        let index: HashMap<u64, u32> = ids.iter().enumerate().map(|(i, id)| (*id, i as u32)).collect();
        let n = ids.len();
        self.cracked.resize(self.key.len(), false); // checkpoints from before cracked cement
        let mut placed: Vec<(u32, usize, bool)> = Vec::with_capacity(self.key.len());
        for b in 0..self.key.len() {
            if !self.alive[b] {
                continue;
            }
            let k = self.key[b];
            let (lo, hi) = (index[&k.lo], index[&k.hi]);
            let (owner, partner, owner_is_lo) =
                if owns(n, lo as usize, hi as usize) { (lo, hi, true) } else { (hi, lo, false) };
            let range = nl.first[owner as usize] as usize..nl.first[owner as usize + 1] as usize;
            let at = nl.partner[range.clone()].binary_search(&partner).expect("bonded pairs are forced into the list");
            placed.push(((range.start + at) as u32, b, owner_is_lo));
            if owner_is_lo != self.owner_is_lo[b] {
                let flipped = self.state.get(b).flipped();
                self.state.set(b, &flipped);
                self.set_preload_shear(b, flip_tangent(self.preload_shear_of(b)));
                self.owner_is_lo[b] = owner_is_lo;
            }
        }
        placed.sort_unstable_by_key(|p| p.0);
        let order: Vec<usize> = placed.iter().map(|p| p.1).collect();
        fn take<T: Clone>(v: &[T], order: &[usize]) -> Vec<T> {
            order.iter().map(|&i| v[i].clone()).collect()
        }
        self.key = take(&self.key, &order);
        self.loop_constants = self.loop_constants.take(&order);
        self.state = self.state.take(&order);
        self.points = take(&self.points, &order);
        self.geometry = take(&self.geometry, &order);
        self.cracked = take(&self.cracked, &order);
        self.slot = placed.iter().map(|p| p.0).collect();
        self.owner_is_lo = placed.iter().map(|p| p.2).collect();
        self.alive = vec![true; order.len()];
        nl.bond = vec![NO_BOND; nl.pairs()];
        for (b, &s) in self.slot.iter().enumerate() {
            nl.bond[s as usize] = b as u32;
        }
    }

    /// The range of bonds whose slots lie in `pairs` (bonds are in slot order).
    pub fn range_of_slots(&self, pairs: std::ops::Range<usize>) -> std::ops::Range<usize> {
        let lo = self.slot.partition_point(|&s| (s as usize) < pairs.start);
        let hi = self.slot.partition_point(|&s| (s as usize) < pairs.end);
        lo..hi
    }

    /// Break bond `b`: its record goes to [`broken`](Self::broken); a yielded cement whose
    /// [`AfterFailure`] is `Confined` cracks (the bond stays in its slot with the cracked law,
    /// its tangential preload folded into its shear spring, its moments released); otherwise,
    /// and always for a crushed grain, the bond is detached from its slot (the pair is a
    /// Hertz–Mindlin contact from the next force call). A cracked bond removed by crushing is
    /// not recorded twice.
    pub fn break_bond(&mut self, b: usize, nl: &mut NeighborList, step: u64, time: f64, cause: BreakCause) {
        if !self.alive[b] {
            return;
        }
        let was_cracked = self.is_cracked(b);
        let confined = matches!(
            self.cements.get(self.geometry[b].cement as usize).map(|c| c.after_failure),
            Some(AfterFailure::Confined { .. })
        );
        if matches!(cause, BreakCause::Yield { .. }) && confined {
            if was_cracked {
                return;
            }
            self.cracked.resize(self.key.len(), false);
            self.cracked[b] = true;
            let mut s = self.state.get(b);
            s.shear_force += self.preload_shear_of(b);
            self.set_preload_shear(b, DVec2::ZERO);
            s.twisting_moment = 0.0;
            s.bending_moment = DVec2::ZERO;
            self.state.set(b, &s);
        } else {
            self.alive[b] = false;
            nl.bond[self.slot[b] as usize] = NO_BOND;
            if was_cracked {
                return;
            }
        }
        let k = self.key[b];
        self.broken.push(BondEvent { step, time, ids: [k.lo, k.hi], cause, geometry: self.geometry[b] });
    }

    /// Break every bond (intact or cracked) of the grains for which `gone(id)` holds (they are
    /// crushed or removed), then drop them from the arrays.
    pub fn break_bonds_of(&mut self, gone: impl Fn(u64) -> bool, nl: &mut NeighborList, step: u64, time: f64) {
        for b in 0..self.key.len() {
            let k = self.key[b];
            if self.alive[b] && (gone(k.lo) || gone(k.hi)) {
                self.break_bond(b, nl, step, time, BreakCause::GrainCrushed);
            }
        }
    }

    /// The network for the outputs.
    pub fn network(&self) -> BondNetwork {
        let mut n = BondNetwork::default();
        for b in (0..self.key.len()).filter(|&b| self.is_intact(b)) {
            let (k, g) = (self.key[b], &self.geometry[b]);
            n.ids.extend([k.lo, k.hi]);
            n.state.push(BondStatus::Intact as u8);
            n.contact_radius.push(g.contact_radius);
            n.cement_radius.push(g.cement_radius);
            n.gap.push(g.gap);
            n.stiffness.push(self.stiffness_of(b).as_array());
        }
        for e in &self.broken {
            n.ids.extend(e.ids);
            n.state.push(BondStatus::of(&e.cause) as u8);
            n.contact_radius.push(e.geometry.contact_radius);
            n.cement_radius.push(e.geometry.cement_radius);
            n.gap.push(e.geometry.gap);
            n.stiffness.push([0.0; 4]);
        }
        n
    }

    /// Bytes held per bond (for the memory report).
    pub fn bytes(&self) -> usize {
        use std::mem::size_of;
        self.key.capacity() * (size_of::<PairKey>() + 4 + 1 + 1 + size_of::<YieldPoints>() + size_of::<BondGeometry>())
            + self.loop_constants.bytes()
            + self.state.bytes()
    }
}

#[cfg(test)]
mod tests {
    use super::{f32_at_least, next_up};

    /// The rounded screening coefficient is never below the exact one, and within one f32 ulp.
    #[test]
    fn f32_at_least_rounds_up_by_at_most_one_ulp() {
        for x in [1.0 / 3.0, 2.0f64.sqrt(), 1e-30, 7.123456789e12, 1.0, 0.0, 3e38] {
            let f = f32_at_least(x);
            assert!(f as f64 >= x, "{x}: {f}");
            assert!((f as f64 - x) <= (next_up(f) - f) as f64, "{x}: {f}");
        }
        assert_eq!(f32_at_least(1e300), f32::INFINITY);
        assert!(f32_at_least(f64::NAN).is_nan());
        assert_eq!((next_up(1.0), next_up(-1.0)), (1.0 + f32::EPSILON, -1.0 + f32::EPSILON / 2.0));
    }
}
