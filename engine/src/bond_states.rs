//! The dynamic state of every bond ([`BondState`]), stored one array per component (structure
//! of arrays), so that the pair loop reads and writes the states of a run of consecutive bonds
//! by contiguous copies ([`StateColumns`] over `Vec`s, slices or fixed arrays).

use crate::contact::bond::BondState;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// The number of columns of a [`BondState`] (13 `f64`).
pub const COLUMNS: usize = 13;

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

/// The components of [`BondState`], one column each (vectors as three columns x, y, z).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StateColumns<T> {
    pub shear_force: [T; 3],
    pub twisting_moment: T,
    pub bending_moment: [T; 3],
    pub preload_shear: [T; 3],
    pub normal: [T; 3],
}

/// The states of all bonds, indexed by bond.
pub type BondStates = StateColumns<Vec<f64>>;

/// The states of a contiguous run of bonds (a block's), borrowed.
pub type BondStatesMut<'a> = StateColumns<&'a mut [f64]>;

impl<T> StateColumns<T> {
    /// Apply `f` to every column (the same order each time).
    pub fn map<U>(self, mut f: impl FnMut(T) -> U) -> StateColumns<U> {
        let [sx, sy, sz] = self.shear_force;
        let [bx, by, bz] = self.bending_moment;
        let [px, py, pz] = self.preload_shear;
        let [nx, ny, nz] = self.normal;
        StateColumns {
            shear_force: [f(sx), f(sy), f(sz)],
            twisting_moment: f(self.twisting_moment),
            bending_moment: [f(bx), f(by), f(bz)],
            preload_shear: [f(px), f(py), f(pz)],
            normal: [f(nx), f(ny), f(nz)],
        }
    }

    /// Every column borrowed.
    pub fn by_mut(&mut self) -> StateColumns<&mut T> {
        let [sx, sy, sz] = &mut self.shear_force;
        let [bx, by, bz] = &mut self.bending_moment;
        let [px, py, pz] = &mut self.preload_shear;
        let [nx, ny, nz] = &mut self.normal;
        StateColumns {
            shear_force: [sx, sy, sz],
            twisting_moment: &mut self.twisting_moment,
            bending_moment: [bx, by, bz],
            preload_shear: [px, py, pz],
            normal: [nx, ny, nz],
        }
    }
}

impl<T> StateColumns<T> {
    /// The columns in [`map`](Self::map)'s order.
    pub fn columns(&self) -> [&T; COLUMNS] {
        let (s, b, p, n) = (&self.shear_force, &self.bending_moment, &self.preload_shear, &self.normal);
        [&s[0], &s[1], &s[2], &self.twisting_moment, &b[0], &b[1], &b[2], &p[0], &p[1], &p[2], &n[0], &n[1], &n[2]]
    }

    /// The columns in [`map`](Self::map)'s order, mutably.
    pub fn columns_mut(&mut self) -> [&mut T; COLUMNS] {
        let [sx, sy, sz] = &mut self.shear_force;
        let [bx, by, bz] = &mut self.bending_moment;
        let [px, py, pz] = &mut self.preload_shear;
        let [nx, ny, nz] = &mut self.normal;
        [sx, sy, sz, &mut self.twisting_moment, bx, by, bz, px, py, pz, nx, ny, nz]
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
            shear_force: [f(), f(), f()],
            twisting_moment: f(),
            bending_moment: [f(), f(), f()],
            preload_shear: [f(), f(), f()],
            normal: [f(), f(), f()],
        }
    }
}

impl<T: Column> StateColumns<T> {
    /// The state of entry `i`.
    #[inline(always)]
    pub fn get(&self, i: usize) -> BondState {
        let v = |c: &[T; 3]| DVec3::new(c[0].at(i), c[1].at(i), c[2].at(i));
        BondState {
            shear_force: v(&self.shear_force),
            twisting_moment: self.twisting_moment.at(i),
            bending_moment: v(&self.bending_moment),
            preload_shear: v(&self.preload_shear),
            normal: v(&self.normal),
        }
    }

    /// Store `s` as entry `i`.
    #[inline(always)]
    pub fn set(&mut self, i: usize, s: &BondState) {
        fn put3<T: Column>(c: &mut [T; 3], i: usize, v: DVec3) {
            c[0].put(i, v.x);
            c[1].put(i, v.y);
            c[2].put(i, v.z);
        }
        put3(&mut self.shear_force, i, s.shear_force);
        self.twisting_moment.put(i, s.twisting_moment);
        put3(&mut self.bending_moment, i, s.bending_moment);
        put3(&mut self.preload_shear, i, s.preload_shear);
        put3(&mut self.normal, i, s.normal);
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
            shear_force: DVec3::new(x + 1.0, x + 2.0, x + 3.0),
            twisting_moment: x + 4.0,
            bending_moment: DVec3::new(x + 5.0, x + 6.0, x + 7.0),
            preload_shear: DVec3::new(x + 8.0, x + 9.0, x + 10.0),
            normal: DVec3::new(x + 11.0, x + 12.0, x + 13.0),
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
        assert_eq!((columns[0][8], columns[3][8], columns[COLUMNS - 1][8]), (0.0, 3.0, 12.0));
    }
}
