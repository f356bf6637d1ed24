//! The dynamic state of every bond ([`BondState`]), stored in groups of [`GROUP`] consecutive
//! bonds, each group one array of `GROUP` values per component ([`StateGroup`], a
//! [`StateColumns`] of fixed arrays), so that the pair loop reads and writes the states of a
//! run aligned with a group as one contiguous block: two memory streams (in and out) instead
//! of nine each, as [`crate::bond_constants`] does for the constants.
//!
//! The pair loop's blocks own disjoint bond ranges whose ends need not fall on group
//! boundaries: two blocks may share a group, each writing only its own lanes
//! ([`BondStatesMut`], a view of one range).

use crate::bond_groups::{Group, Grouped, GROUP};
use crate::contact::bond::BondState;
use glam::{DQuat, DVec2};
use serde::{Deserialize, Serialize};
use std::marker::PhantomData;
use std::ops::Range;

/// The number of columns of a [`BondState`] (9 `f64`).
pub const COLUMNS: usize = 9;

/// One column of [`StateColumns`]: a `Vec`, a slice or an array of `f64`.
pub trait Column {
    fn at(&self, i: usize) -> f64;
    fn put(&mut self, i: usize, v: f64);
}

impl<T: AsRef<[f64]> + AsMut<[f64]>> Column for T {
    #[inline(always)]
    fn at(&self, i: usize) -> f64 {
        self.as_ref()[i]
    }
    #[inline(always)]
    fn put(&mut self, i: usize, v: f64) {
        self.as_mut()[i] = v
    }
}

/// The components of [`BondState`], one column each (the frame as x, y, z, w; tangent
/// vectors as their two frame components).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StateColumns<T> {
    pub frame: [T; 4],
    pub shear_force: [T; 2],
    pub twisting_moment: T,
    pub bending_moment: [T; 2],
}

/// The states of [`GROUP`] consecutive bonds (1152 bytes).
pub type StateGroup = StateColumns<[f64; GROUP]>;

impl<T> StateColumns<T> {
    /// The columns: the frame x, y, z, w, the shear force x, y, the twisting moment, the
    /// bending moment x, y.
    #[inline(always)]
    pub fn columns(&self) -> [&T; COLUMNS] {
        let ([qx, qy, qz, qw], [sx, sy], [bx, by]) = (&self.frame, &self.shear_force, &self.bending_moment);
        [qx, qy, qz, qw, sx, sy, &self.twisting_moment, bx, by]
    }

    /// The columns in [`columns`](Self::columns)' order, mutably.
    #[inline(always)]
    pub fn columns_mut(&mut self) -> [&mut T; COLUMNS] {
        let ([qx, qy, qz, qw], [sx, sy], [bx, by]) = (&mut self.frame, &mut self.shear_force, &mut self.bending_moment);
        [qx, qy, qz, qw, sx, sy, &mut self.twisting_moment, bx, by]
    }
}

impl<T: Column> StateColumns<T> {
    /// The state of entry `i`.
    #[inline(always)]
    pub fn get(&self, i: usize) -> BondState {
        let q = &self.frame;
        BondState {
            frame: DQuat::from_xyzw(q[0].at(i), q[1].at(i), q[2].at(i), q[3].at(i)),
            shear_force: DVec2::new(self.shear_force[0].at(i), self.shear_force[1].at(i)),
            twisting_moment: self.twisting_moment.at(i),
            bending_moment: DVec2::new(self.bending_moment[0].at(i), self.bending_moment[1].at(i)),
        }
    }

    /// Store `s` as entry `i`.
    #[inline(always)]
    pub fn set(&mut self, i: usize, s: &BondState) {
        for (column, v) in self.frame.iter_mut().zip(s.frame.to_array()) {
            column.put(i, v);
        }
        self.shear_force[0].put(i, s.shear_force.x);
        self.shear_force[1].put(i, s.shear_force.y);
        self.twisting_moment.put(i, s.twisting_moment);
        self.bending_moment[0].put(i, s.bending_moment.x);
        self.bending_moment[1].put(i, s.bending_moment.y);
    }
}

impl Group for StateGroup {
    type Entry = BondState;

    fn padding() -> Self {
        StateGroup::default()
    }

    fn entry(&self, lane: usize) -> BondState {
        self.get(lane)
    }

    fn set_entry(&mut self, lane: usize, s: &BondState) {
        self.set(lane, s)
    }
}

/// The states of all bonds, indexed by bond, in [`StateGroup`]s (lanes past the last bond hold
/// zeros).
pub type BondStates = Grouped<StateGroup>;

impl Grouped<StateGroup> {
    /// All entries, borrowed as one view.
    pub fn as_mut(&mut self) -> BondStatesMut<'_> {
        let len = self.len();
        self.split_mut(std::iter::once(0..len)).pop().expect("one view")
    }

    /// Views of the bond ranges `ranges` (in increasing order, disjoint, inside the bonds),
    /// which may be used from different threads at once: each reads and writes only the lanes
    /// of its own range.
    pub fn split_mut(&mut self, ranges: impl IntoIterator<Item = Range<usize>>) -> Vec<BondStatesMut<'_>> {
        let len = self.len();
        let groups = self.groups_mut().as_mut_ptr();
        let mut end = 0;
        ranges
            .into_iter()
            .map(|range| {
                assert!(range.start >= end && range.start <= range.end && range.end <= len, "{range:?}");
                end = range.end;
                BondStatesMut { groups, range, _borrow: PhantomData }
            })
            .collect()
    }
}

/// The states of one range of bonds, borrowed; indices are relative to the range's start.
/// Made by [`BondStates::split_mut`]: views of disjoint ranges may share the group at their
/// common end, so a view touches a group as a whole only where the group lies inside its range,
/// and lane by lane (through raw pointers to its own lanes, never a reference to the group)
/// elsewhere.
pub struct BondStatesMut<'a> {
    groups: *mut StateGroup,
    range: Range<usize>,
    _borrow: PhantomData<&'a mut [StateGroup]>,
}

// SAFETY: a view reads and writes only the lanes of its own range, and the views made together
// have disjoint ranges (`split_mut`); the borrow of the states outlives them.
unsafe impl Send for BondStatesMut<'_> {}

/// Pointers to the nine columns of a group, in [`StateColumns::columns`]' order, made without a
/// reference to the group.
///
/// # Safety
/// `g` points to a live group.
#[inline(always)]
unsafe fn column_pointers(g: *mut StateGroup) -> [*mut f64; COLUMNS] {
    use std::ptr::addr_of_mut;
    // SAFETY: field projections of a valid pointer (caller's contract)
    unsafe {
        [
            addr_of_mut!((*g).frame[0]) as *mut f64,
            addr_of_mut!((*g).frame[1]) as *mut f64,
            addr_of_mut!((*g).frame[2]) as *mut f64,
            addr_of_mut!((*g).frame[3]) as *mut f64,
            addr_of_mut!((*g).shear_force[0]) as *mut f64,
            addr_of_mut!((*g).shear_force[1]) as *mut f64,
            addr_of_mut!((*g).twisting_moment) as *mut f64,
            addr_of_mut!((*g).bending_moment[0]) as *mut f64,
            addr_of_mut!((*g).bending_moment[1]) as *mut f64,
        ]
    }
}

impl<'a> BondStatesMut<'a> {
    pub fn len(&self) -> usize {
        self.range.len()
    }

    pub fn is_empty(&self) -> bool {
        self.range.is_empty()
    }

    /// A view of no bonds.
    pub fn empty() -> BondStatesMut<'a> {
        BondStatesMut { groups: std::ptr::NonNull::dangling().as_ptr(), range: 0..0, _borrow: PhantomData }
    }

    /// The bonds of the view (absolute indices).
    pub fn range(&self) -> Range<usize> {
        self.range.clone()
    }

    /// The lanes of group `group` that belong to the view.
    #[inline(always)]
    fn lanes(&self, group: usize) -> Range<usize> {
        let first = group * GROUP;
        let lo = self.range.start.clamp(first, first + GROUP) - first;
        let hi = self.range.end.clamp(first, first + GROUP) - first;
        lo..hi.max(lo)
    }

    /// The state of entry `i` (bond `range.start + i`).
    pub fn get(&self, i: usize) -> BondState {
        assert!(i < self.len(), "entry {i} of {}", self.len());
        let b = self.range.start + i;
        let mut lane = StateColumns::<[f64; 1]>::default(); // one lane
                                                            // SAFETY: the bond is the view's own, inside the states
        unsafe {
            let columns = column_pointers(self.groups.add(b / GROUP));
            for (to, from) in lane.columns_mut().into_iter().zip(columns) {
                to[0] = from.add(b % GROUP).read();
            }
        }
        lane.get(0)
    }

    /// Store `s` as entry `i` (bond `range.start + i`).
    pub fn set(&mut self, i: usize, s: &BondState) {
        assert!(i < self.len(), "entry {i} of {}", self.len());
        let b = self.range.start + i;
        let mut lane = StateColumns::<[f64; 1]>::default(); // one lane
        lane.set(0, s);
        // SAFETY: the bond is the view's own, inside the states
        unsafe {
            let columns = column_pointers(self.groups.add(b / GROUP));
            for (from, to) in lane.columns().into_iter().zip(columns) {
                to.add(b % GROUP).write(from[0]);
            }
        }
    }

    /// Copy the view's lanes of group `group` into the same lanes of `to`; the other lanes of
    /// `to` are left as they are. A group inside the view is one contiguous copy.
    #[inline(always)]
    pub fn load(&self, group: usize, to: &mut StateGroup) {
        let lanes = self.lanes(group);
        if lanes.len() == GROUP {
            // SAFETY: the whole group is the view's; a fixed-size copy per column (vector
            // moves: one copy of the group became a call to memcpy)
            unsafe {
                let columns = column_pointers(self.groups.add(group));
                for (to, from) in to.columns_mut().into_iter().zip(columns) {
                    *to = (from as *const [f64; GROUP]).read();
                }
            }
            return;
        }
        // SAFETY: only the view's own lanes are read
        unsafe {
            let columns = column_pointers(self.groups.add(group));
            for (to, from) in to.columns_mut().into_iter().zip(columns) {
                for n in lanes.clone() {
                    to[n] = from.add(n).read();
                }
            }
        }
    }

    /// Copy the view's lanes of `from` into group `group`.
    #[inline(always)]
    pub fn store(&mut self, group: usize, from: &StateGroup) {
        let lanes = self.lanes(group);
        if lanes.len() == GROUP {
            // SAFETY: the whole group is the view's (a copy per column, as in `load`)
            unsafe {
                let columns = column_pointers(self.groups.add(group));
                for (from, to) in from.columns().into_iter().zip(columns) {
                    (to as *mut [f64; GROUP]).write(*from);
                }
            }
            return;
        }
        // SAFETY: only the view's own lanes are written
        unsafe {
            let columns = column_pointers(self.groups.add(group));
            for (from, to) in from.columns().into_iter().zip(columns) {
                for n in lanes.clone() {
                    to.add(n).write(from[n]);
                }
            }
        }
    }

    /// The address of group `group` (for prefetching; not dereferenced).
    pub fn group_address(&self, group: usize) -> *const StateGroup {
        self.groups.wrapping_add(group)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(x: f64) -> BondState {
        BondState {
            frame: DQuat::from_xyzw(x, x + 1.0, x + 2.0, x + 3.0),
            shear_force: DVec2::new(x + 4.0, x + 5.0),
            twisting_moment: x + 6.0,
            bending_moment: DVec2::new(x + 7.0, x + 8.0),
        }
    }

    /// Every component goes to its own column and comes back, through pushes across groups,
    /// re-ordering and views.
    #[test]
    fn states_round_trip_through_groups_and_views() {
        let n = 2 * GROUP + 4;
        let mut s = BondStates::default();
        for i in 0..n {
            s.push(&state(100.0 * i as f64));
        }
        assert_eq!(s.len(), n);
        assert_eq!(s.get(GROUP + 7), state(100.0 * (GROUP + 7) as f64));
        let order: Vec<usize> = (0..n).rev().collect();
        let mut r = s.take(&order);
        assert_eq!(r.get(0), state(100.0 * (n - 1) as f64));
        let mut views = r.split_mut([0..5, 5..n]);
        let (a, b) = (&views[0], &views[1]);
        assert_eq!((a.len(), b.len()), (5, n - 5));
        assert_eq!(a.get(4), state(100.0 * (n - 5) as f64));
        assert_eq!(b.get(0), state(100.0 * (n - 6) as f64));
        views[1].set(3, &state(-1.0));
        drop(views);
        assert_eq!(r.get(8), state(-1.0));
        let g = &r.groups()[0];
        assert_eq!((g.frame[0][8], g.twisting_moment[8], g.bending_moment[1][8]), (-1.0, 5.0, 7.0));
    }

    /// Two views sharing a group load and store only their own lanes: a group inside a view
    /// moves whole, a shared one lane by lane, and the other view's lanes are untouched.
    #[test]
    fn views_sharing_a_group_touch_only_their_own_lanes() {
        let n = 3 * GROUP;
        let mut s = BondStates::default();
        for i in 0..n {
            s.push(&state(i as f64));
        }
        let split = GROUP + 5;
        let mut views = s.split_mut([0..split, split..n]);
        let mut lanes = StateGroup::default();
        lanes.set(0, &state(-7.0));
        views[0].load(1, &mut lanes); // lanes 0..5 of group 1 are the first view's
        for k in 0..5 {
            assert_eq!(lanes.get(k), state((GROUP + k) as f64));
        }
        assert_eq!(lanes.get(5), StateGroup::default().get(5), "a lane of the other view is not read");
        let mut all = StateGroup::default();
        views[1].load(2, &mut all); // group 2 lies inside the second view
        assert_eq!(all.get(GROUP - 1), state((n - 1) as f64));
        let mut written = StateGroup::default();
        for k in 0..GROUP {
            written.set(k, &state(-(k as f64) - 1.0));
        }
        views[1].store(1, &written);
        drop(views);
        for k in 0..GROUP {
            let want = if k < 5 { state((GROUP + k) as f64) } else { state(-(k as f64) - 1.0) };
            assert_eq!(s.get(GROUP + k), want, "lane {k}");
        }
    }
}
