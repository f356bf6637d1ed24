//! Per-bond values stored in groups of [`GROUP`] consecutive bonds (lane `n` of group `g` is
//! bond `GROUP·g + n`), each group one contiguous block of memory: the layout of the bond
//! constants ([`crate::bond_constants`]) and states ([`crate::bond_states`]) that the pair
//! loop reads every step.

use serde::{Deserialize, Serialize};

/// Bonds per group: the pair loop's bond lanes.
pub const GROUP: usize = 16;

/// A group of [`GROUP`] bonds' values.
pub trait Group: Copy {
    /// One bond's values.
    type Entry;
    /// A group whose lanes are harmless padding (finite values a loop can compute and ignore).
    fn padding() -> Self;
    fn entry(&self, lane: usize) -> Self::Entry;
    fn set_entry(&mut self, lane: usize, e: &Self::Entry);
}

/// The values of all bonds, indexed by bond, in groups (the last one may be partly filled;
/// its other lanes hold [`Group::padding`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Grouped<G> {
    groups: Vec<G>,
    len: usize,
}

impl<G> Default for Grouped<G> {
    fn default() -> Self {
        Grouped { groups: Vec::new(), len: 0 }
    }
}

impl<G: Group> Grouped<G> {
    /// The number of bonds.
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The groups.
    pub fn groups(&self) -> &[G] {
        &self.groups
    }

    /// The groups, mutably.
    pub fn groups_mut(&mut self) -> &mut [G] {
        &mut self.groups
    }

    /// Bond `b`'s values.
    pub fn get(&self, b: usize) -> G::Entry {
        assert!(b < self.len, "bond {b} of {}", self.len);
        self.groups[b / GROUP].entry(b % GROUP)
    }

    /// Replace bond `b`'s values.
    pub fn set(&mut self, b: usize, e: &G::Entry) {
        assert!(b < self.len, "bond {b} of {}", self.len);
        self.groups[b / GROUP].set_entry(b % GROUP, e)
    }

    /// Append a bond.
    pub fn push(&mut self, e: &G::Entry) {
        if self.len % GROUP == 0 {
            self.groups.push(G::padding());
        }
        self.len += 1;
        self.set(self.len - 1, e);
    }

    /// Bonds re-ordered: bond `k` of the result is bond `order[k]`.
    pub fn take(&self, order: &[usize]) -> Self {
        let mut t = Grouped { groups: Vec::with_capacity(order.len().div_ceil(GROUP)), len: 0 };
        for &b in order {
            t.push(&self.get(b));
        }
        t
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        self.groups.capacity() * std::mem::size_of::<G>()
    }
}
