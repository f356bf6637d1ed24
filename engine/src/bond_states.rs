//! The dynamic state of every bond ([`BondState`]), stored one array per component (structure
//! of arrays), so that the pair loop reads and writes the states of a run of consecutive bonds
//! by contiguous copies ([`StateColumns`] over `Vec`s, slices or fixed arrays).

use crate::contact::bond::BondState;
use glam::{DQuat, DVec2};
use serde::{Deserialize, Serialize};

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
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StateColumns<T> {
    pub frame: [T; 4],
    pub shear_force: [T; 2],
    pub twisting_moment: T,
    pub bending_moment: [T; 2],
}

/// The states of all bonds, indexed by bond.
pub type BondStates = StateColumns<Vec<f64>>;

/// The states of a contiguous run of bonds (a block's), borrowed.
pub type BondStatesMut<'a> = StateColumns<&'a mut [f64]>;

impl<T> StateColumns<T> {
    /// Apply `f` to every column (the same order each time).
    pub fn map<U>(self, mut f: impl FnMut(T) -> U) -> StateColumns<U> {
        let [qx, qy, qz, qw] = self.frame;
        let [sx, sy] = self.shear_force;
        let [bx, by] = self.bending_moment;
        StateColumns {
            frame: [f(qx), f(qy), f(qz), f(qw)],
            shear_force: [f(sx), f(sy)],
            twisting_moment: f(self.twisting_moment),
            bending_moment: [f(bx), f(by)],
        }
    }

    /// Every column borrowed.
    pub fn by_mut(&mut self) -> StateColumns<&mut T> {
        let [qx, qy, qz, qw] = &mut self.frame;
        let [sx, sy] = &mut self.shear_force;
        let [bx, by] = &mut self.bending_moment;
        StateColumns {
            frame: [qx, qy, qz, qw],
            shear_force: [sx, sy],
            twisting_moment: &mut self.twisting_moment,
            bending_moment: [bx, by],
        }
    }

    /// The columns in [`map`](Self::map)'s order.
    #[inline(always)]
    pub fn columns(&self) -> [&T; COLUMNS] {
        let ([qx, qy, qz, qw], [sx, sy], [bx, by]) = (&self.frame, &self.shear_force, &self.bending_moment);
        [qx, qy, qz, qw, sx, sy, &self.twisting_moment, bx, by]
    }

    /// The columns in [`map`](Self::map)'s order, mutably.
    #[inline(always)]
    pub fn columns_mut(&mut self) -> [&mut T; COLUMNS] {
        let ([qx, qy, qz, qw], [sx, sy], [bx, by]) = (&mut self.frame, &mut self.shear_force, &mut self.bending_moment);
        [qx, qy, qz, qw, sx, sy, &mut self.twisting_moment, bx, by]
    }
}

impl<A, B> StateColumns<(A, B)> {
    /// Columns of pairs into a pair of columns.
    pub fn unzip(self) -> (StateColumns<A>, StateColumns<B>) {
        let mut second = Vec::with_capacity(COLUMNS);
        let first = self.map(|(a, b)| {
            second.push(b);
            a
        });
        let mut second = second.into_iter();
        (first, StateColumns::default_from(|| second.next().expect("every column")))
    }
}

impl<T> StateColumns<T> {
    /// Columns made by `f`, in [`map`](Self::map)'s order.
    fn default_from(mut f: impl FnMut() -> T) -> Self {
        StateColumns {
            frame: [f(), f(), f(), f()],
            shear_force: [f(), f()],
            twisting_moment: f(),
            bending_moment: [f(), f()],
        }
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

impl BondStates {
    pub fn len(&self) -> usize {
        self.twisting_moment.len()
    }

    pub fn is_empty(&self) -> bool {
        self.twisting_moment.is_empty()
    }

    pub fn push(&mut self, s: &BondState) {
        self.by_mut().map(|c| c.push(0.0));
        let last = self.len() - 1;
        self.set(last, s);
    }

    /// Entries re-ordered: entry `k` of the result is entry `order[k]`.
    pub fn take(&self, order: &[usize]) -> Self {
        self.clone().map(|c| order.iter().map(|&i| c[i]).collect())
    }

    /// All entries, borrowed.
    pub fn as_mut(&mut self) -> BondStatesMut<'_> {
        self.by_mut().map(|c| c.as_mut_slice())
    }
}

impl<'a> BondStatesMut<'a> {
    pub fn len(&self) -> usize {
        self.twisting_moment.len()
    }

    pub fn is_empty(&self) -> bool {
        self.twisting_moment.is_empty()
    }

    /// Entries `..mid` and `mid..`.
    pub fn split_at(self, mid: usize) -> (BondStatesMut<'a>, BondStatesMut<'a>) {
        self.map(|c| c.split_at_mut(mid)).unzip()
    }

    /// An empty run.
    pub fn empty() -> BondStatesMut<'a> {
        StateColumns::default_from(<&mut [f64]>::default)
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

    /// Every component goes to its own column and comes back, through pushes, re-ordering,
    /// splitting and the column list.
    #[test]
    fn states_round_trip_through_columns_and_runs() {
        let mut s = BondStates::default();
        for i in 0..20 {
            s.push(&state(100.0 * i as f64));
        }
        assert_eq!(s.len(), 20);
        assert_eq!(s.get(7), state(700.0));
        let order: Vec<usize> = (0..20).rev().collect();
        let r = s.take(&order);
        assert_eq!(r.get(0), state(1900.0));
        let mut r = r;
        let (a, mut b) = r.as_mut().split_at(5);
        assert_eq!((a.len(), b.len()), (5, 15));
        assert_eq!(a.get(4), state(1500.0));
        assert_eq!(b.get(0), state(1400.0));
        b.set(3, &state(-1.0));
        assert_eq!(r.get(8), state(-1.0));
        let columns = r.columns();
        assert_eq!((columns[0][8], columns[6][8], columns[COLUMNS - 1][8]), (-1.0, 5.0, 7.0));
    }
}
