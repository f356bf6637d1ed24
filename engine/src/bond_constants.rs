//! The constants of every bond that the pair loop reads every step — stiffnesses, damping,
//! the direct contact's preload, the distance at formation and the yield screen — stored in
//! groups of [`GROUP`] consecutive bonds, each group one contiguous block of memory
//! ([`ConstantGroup`]: one array of `GROUP` values per component).
//!
//! Why groups: the bond loop reads fourteen constant components per bond. Stored one array per
//! component (as they were until checkpoint format 6), they are fourteen memory streams at
//! once beside the nine of the states; on pack_50000 the bonded step waits on them
//! (`docs/bond-cost-log.md`: removing ten of the fourteen streams made the contacts-only bonded bench ≈ 16%
//! faster, measured once). In groups, they are one stream, and a run of the loop's lanes
//! aligned with a group copies each component with vector moves, as the columns did.

pub use crate::bond_groups::GROUP;
use crate::bond_groups::{Group, Grouped};
use glam::DVec2;
use serde::{Deserialize, Serialize};

/// The constants of one bond (the entries of one lane of a [`ConstantGroup`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LoopConstants {
    /// normal, shear (N/m), twisting and bending (N·m/rad) stiffness
    pub stiffness: [f64; 4],
    /// viscous `γ_n`, `γ_s`, kg/s
    pub damping: [f64; 2],
    /// direct-contact normal force when the cement set, N
    pub preload: f64,
    /// the direct contact's tangential force on the owner when the cement set, N, along the
    /// bond frame's tangent axes (x, y)
    pub preload_shear: [f64; 2],
    /// centre distance when the cement set, m
    pub formed_distance: f64,
    /// the yield screen's bound coefficients (normal, shear, twist, bending), each rounded up
    /// to an `f32` ([`crate::bonds::f32_at_least`])
    pub screen: [f32; 4],
}

/// The constants of [`GROUP`] consecutive bonds, one array per component (lane `n` is bond
/// `GROUP·g + n` of group `g`); 1.5 kB, cache-line aligned. Lanes past the last bond hold
/// zeros (a unit distance at formation): a loop computes them harmlessly and ignores them.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[repr(C, align(64))]
pub struct ConstantGroup {
    pub stiffness: [[f64; GROUP]; 4],
    pub damping: [[f64; GROUP]; 2],
    pub preload: [f64; GROUP],
    pub preload_shear: [[f64; GROUP]; 2],
    pub formed_distance: [f64; GROUP],
    pub screen: [[f32; GROUP]; 4],
}

impl ConstantGroup {
    /// A group of padding lanes.
    pub const EMPTY: ConstantGroup = ConstantGroup {
        stiffness: [[0.0; GROUP]; 4],
        damping: [[0.0; GROUP]; 2],
        preload: [0.0; GROUP],
        preload_shear: [[0.0; GROUP]; 2],
        formed_distance: [1.0; GROUP],
        screen: [[0.0; GROUP]; 4],
    };
}

impl Group for ConstantGroup {
    type Entry = LoopConstants;

    fn padding() -> Self {
        ConstantGroup::EMPTY
    }

    fn entry(&self, n: usize) -> LoopConstants {
        LoopConstants {
            stiffness: self.stiffness.map(|c| c[n]),
            damping: self.damping.map(|c| c[n]),
            preload: self.preload[n],
            preload_shear: self.preload_shear.map(|c| c[n]),
            formed_distance: self.formed_distance[n],
            screen: self.screen.map(|c| c[n]),
        }
    }

    fn set_entry(&mut self, n: usize, c: &LoopConstants) {
        for (column, v) in self.stiffness.iter_mut().zip(c.stiffness) {
            column[n] = v;
        }
        for (column, v) in self.damping.iter_mut().zip(c.damping) {
            column[n] = v;
        }
        self.preload[n] = c.preload;
        for (column, v) in self.preload_shear.iter_mut().zip(c.preload_shear) {
            column[n] = v;
        }
        self.formed_distance[n] = c.formed_distance;
        for (column, v) in self.screen.iter_mut().zip(c.screen) {
            column[n] = v;
        }
    }
}

/// The constants of all bonds, indexed by bond, in [`ConstantGroup`]s.
pub type BondConstantGroups = Grouped<ConstantGroup>;

impl Grouped<ConstantGroup> {
    /// Bond `b`'s tangential preload.
    pub fn preload_shear(&self, b: usize) -> DVec2 {
        let [x, y] = self.get(b).preload_shear;
        DVec2::new(x, y)
    }

    /// Set bond `b`'s tangential preload.
    pub fn set_preload_shear(&mut self, b: usize, f: DVec2) {
        let mut c = self.get(b);
        c.preload_shear = [f.x, f.y];
        self.set(b, &c);
    }

    /// Set bond `b`'s damping.
    pub fn set_damping(&mut self, b: usize, damping: [f64; 2]) {
        let mut c = self.get(b);
        c.damping = damping;
        self.set(b, &c);
    }

    /// Every bond's damping set to zero.
    pub fn clear_damping(&mut self) {
        for g in self.groups_mut() {
            g.damping = [[0.0; GROUP]; 2];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn constants(x: f64) -> LoopConstants {
        LoopConstants {
            stiffness: [x, x + 1.0, x + 2.0, x + 3.0],
            damping: [x + 4.0, x + 5.0],
            preload: x + 6.0,
            preload_shear: [x + 7.0, x + 8.0],
            formed_distance: x + 9.0,
            screen: [x as f32 + 10.0, x as f32 + 11.0, x as f32 + 12.0, x as f32 + 13.0],
        }
    }

    /// Every component of every bond comes back as pushed, across group boundaries, through
    /// re-ordering and single-component updates; the padding lanes of a partial group stay
    /// harmless (finite, unit distance).
    #[test]
    fn constants_come_back_through_groups_and_reordering() {
        let mut c = BondConstantGroups::default();
        let n = 2 * GROUP + 5;
        for b in 0..n {
            c.push(&constants(100.0 * b as f64));
        }
        assert_eq!((c.len(), c.groups().len()), (n, 3));
        for b in 0..n {
            assert_eq!(c.get(b), constants(100.0 * b as f64), "bond {b}");
        }
        let last = &c.groups()[2];
        assert!((5..GROUP).all(|k| last.formed_distance[k] == 1.0 && last.stiffness[0][k] == 0.0));
        let order: Vec<usize> = (0..n).rev().collect();
        let t = c.take(&order);
        for (k, &b) in order.iter().enumerate() {
            assert_eq!(t.get(k), c.get(b));
        }
        let mut u = t.clone();
        u.set_preload_shear(GROUP + 1, DVec2::new(-1.0, -2.0));
        u.set_damping(GROUP + 2, [-3.0, -4.0]);
        assert_eq!(u.preload_shear(GROUP + 1), DVec2::new(-1.0, -2.0));
        assert_eq!(u.get(GROUP + 2).damping, [-3.0, -4.0]);
        assert_eq!(u.get(GROUP + 1).stiffness, t.get(GROUP + 1).stiffness);
        u.clear_damping();
        assert!((0..n).all(|b| u.get(b).damping == [0.0; 2]));
    }

    #[test]
    #[should_panic(expected = "bond 3 of 3")]
    fn a_bond_past_the_end_is_refused() {
        let mut c = BondConstantGroups::default();
        for b in 0..3 {
            c.push(&constants(b as f64));
        }
        c.get(3);
    }
}
