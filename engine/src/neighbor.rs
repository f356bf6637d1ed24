//! Cell grid + Verlet half neighbour list with a skin, rebuilt on a displacement criterion,
//! over the periodic (orthorhombic or triclinic) cell. Pairs are stored once, in CSR order,
//! with their tangential history. Across a rebuild the histories travel keyed by grain ids
//! ([`crate::pair_state`]): [`NeighborList::detach`] takes them out, [`NeighborList::build`]
//! puts them back into the new slots, so they survive re-sorting, insertion and removal of
//! other grains bit for bit.
//!
//! A pair is stored under the particle that precedes the other *cyclically* in index order
//! ([`owns`]): the particle store is in spatial order, so a pair across the periodic boundary
//! between the first and last slab belongs to the last slab, and every pair's owner lies at or
//! just before its partner, cyclically — which lets the [`BlockSchedule`](crate::schedule)
//! run its blocks in a few balanced phases.

use crate::cell::PeriodicCell;
use crate::pair_state::{CarriedHistory, PairKey};
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Which periodic image of j a pair uses: `(s_x, s_y, s_z)` cell lengths per axis, each −1, 0
/// or 1, packed in one byte as `(s_x+1) + 3(s_y+1) + 9(s_z+1)` (the force loop streams one
/// per pair and looks its shift up in [`PeriodicShifts`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PeriodicImage(pub u8);

impl PeriodicImage {
    pub fn new(s: [i8; 3]) -> Self {
        debug_assert!(s.iter().all(|c| (-1..=1).contains(c)));
        PeriodicImage(((s[0] + 1) + 3 * (s[1] + 1) + 9 * (s[2] + 1)) as u8)
    }

    /// The shift in cell lengths per axis.
    pub fn cells(&self) -> [i8; 3] {
        let c = self.0 as i8;
        [c % 3 - 1, (c / 3) % 3 - 1, c / 9 - 1]
    }

    /// The shift `H n` to subtract from `x_i − x_j`.
    #[inline(always)]
    pub fn shift(&self, cell: &PeriodicCell) -> DVec3 {
        let [x, y, z] = self.cells();
        cell.shift(DVec3::new(x as f64, y as f64, z as f64))
    }
}

/// The 27 image shifts of the current cell, indexed by [`PeriodicImage`].
pub struct PeriodicShifts([DVec3; 27]);

impl PeriodicShifts {
    pub fn new(cell: &PeriodicCell) -> Self {
        PeriodicShifts(std::array::from_fn(|c| PeriodicImage(c as u8).shift(cell)))
    }

    #[inline(always)]
    pub fn of(&self, image: PeriodicImage) -> DVec3 {
        self.0[image.0 as usize]
    }
}

/// Whether the pair `{i, j}` of `n` particles is stored under `i`: `j` follows `i` cyclically
/// by at most half the particles, `0 < (j − i) mod n ≤ n/2`, ties (`= n/2`) to the lower index.
#[inline]
pub fn owns(n: usize, i: usize, j: usize) -> bool {
    let ahead = (j + n - i) % n;
    ahead != 0 && (2 * ahead < n || (2 * ahead == n && i < j))
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct NeighborList {
    /// extra distance beyond contact kept in the list, m
    pub skin: f64,
    /// CSR: pairs of particle i are `first[i]..first[i+1]`
    pub first: Vec<u32>,
    /// owner `i` of each pair (for pair-parallel loops)
    pub owner: Vec<u32>,
    /// partner `j` of each pair ([`owns`]`(n, i, j)`), increasing within an owner's range
    pub partner: Vec<u32>,
    /// shear history ξ of each pair, m
    pub history: Vec<DVec3>,
    /// the bond of each pair slot ([`crate::bonds::NO_BOND`]: none); empty without bonds
    #[serde(default)]
    pub bond: Vec<u32>,
    /// periodic image of each pair at the build: `x_i − x_j − image ⊙ L` is the separation
    /// (valid until the next build, as positions are only wrapped at builds)
    pub image: Vec<PeriodicImage>,
    /// positions at the last build
    reference: Vec<DVec3>,
    /// the cell at the last build (a deforming cell also moves pairs relative to their images)
    reference_cell: Option<PeriodicCell>,
    pub builds: u64,
}

impl NeighborList {
    pub fn new(skin: f64) -> Self {
        Self { skin, ..Default::default() }
    }

    pub fn pairs(&self) -> usize {
        self.partner.len()
    }

    /// True when some particle moved more than half the skin since the last build (or the
    /// cell deformed by as much), so that a pair may have come into contact unseen.
    pub fn needs_rebuild(&self, cell: &PeriodicCell, positions: &[DVec3]) -> bool {
        if self.reference.len() != positions.len() {
            return true;
        }
        let half = 0.5 * self.skin;
        let Some(reference_cell) = &self.reference_cell else { return true };
        let strain = cell.max_shift_change(reference_cell);
        if strain > half {
            return true;
        }
        let limit = (half - strain).powi(2);
        // positions are wrapped only at builds, so p − q is the true displacement
        positions
            .par_iter()
            .zip(&self.reference)
            .with_min_len(crate::simulation::PARTICLES_PER_TASK)
            .any(|(p, q)| (*p - *q).length_squared() > limit)
    }

    /// The shear histories of the current list in id-keyed form (`ids`: the grain ids of the
    /// current indices, which must be those of the last build). Pairs with zero history are
    /// left out (a pair that is not carried starts from zero anyway).
    pub fn detach(&self, ids: &[u64]) -> CarriedHistory {
        let entries: Vec<(PairKey, DVec3)> = (0..self.pairs())
            .into_par_iter()
            .filter(|&k| self.history[k] != DVec3::ZERO)
            .map(|k| {
                let (key, flipped) = PairKey::oriented(ids[self.owner[k] as usize], ids[self.partner[k] as usize]);
                let h = self.history[k];
                (key, if flipped { -h } else { h })
            })
            .collect();
        CarriedHistory::from_entries(entries)
    }

    /// Rebuild for the current positions (wrapped into the cell), radii and grain ids; the
    /// shear history of every new pair is taken from `carried` (by id), and the index pairs
    /// `forced` (owner, partner — e.g. bonds) are listed whatever their distance.
    pub fn build(
        &mut self,
        cell: &PeriodicCell,
        positions: &[DVec3],
        radii: &[f64],
        ids: &[u64],
        carried: &CarriedHistory,
        forced: &[(u32, u32)],
    ) {
        let n = positions.len();
        let r_max = radii.iter().cloned().fold(0.0, f64::max);
        let reach = 2.0 * r_max + self.skin;
        let [nx, ny, nz] = bins(cell.perpendicular_heights(), reach, n);
        let cell_of = |p: DVec3| {
            let s = cell.fractional(p - cell.lo);
            let c = |v: f64, m: usize| ((v * m as f64) as usize).min(m - 1);
            (c(s.x, nx), c(s.y, ny), c(s.z, nz))
        };
        // counting sort of particles into cells (deterministic order)
        let index = |c: (usize, usize, usize)| (c.2 * ny + c.1) * nx + c.0;
        let ncell = nx * ny * nz;
        let mut start = vec![0u32; ncell + 1];
        let cells: Vec<usize> = positions.iter().map(|p| index(cell_of(*p))).collect();
        for &c in &cells {
            start[c + 1] += 1;
        }
        for c in 0..ncell {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut sorted = vec![0u32; n];
        for (i, &c) in cells.iter().enumerate() {
            sorted[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
        let wrap = |v: isize, m: usize| v.rem_euclid(m as isize) as usize;
        let skin = self.skin;
        let lists: Vec<Vec<u32>> = (0..n)
            .into_par_iter()
            .map(|i| {
                let (cx, cy, cz) = cell_of(positions[i]);
                let mut neigh_cells: Vec<usize> = Vec::with_capacity(27);
                for dz in -1..=1isize {
                    for dy in -1..=1isize {
                        for dx in -1..=1isize {
                            neigh_cells.push(index((
                                wrap(cx as isize + dx, nx),
                                wrap(cy as isize + dy, ny),
                                wrap(cz as isize + dz, nz),
                            )));
                        }
                    }
                }
                neigh_cells.sort_unstable();
                neigh_cells.dedup();
                let mut js = Vec::new();
                for c in neigh_cells {
                    for &j in &sorted[start[c] as usize..start[c + 1] as usize] {
                        if !owns(n, i, j as usize) {
                            continue;
                        }
                        let cut = radii[i] + radii[j as usize] + skin;
                        if cell.minimum_image(positions[i] - positions[j as usize]).length_squared() < cut * cut {
                            js.push(j);
                        }
                    }
                }
                js.sort_unstable();
                js
            })
            .collect();
        let mut lists = lists;
        for &(i, j) in forced {
            debug_assert!(owns(n, i as usize, j as usize));
            let l = &mut lists[i as usize];
            if let Err(at) = l.binary_search(&j) {
                l.insert(at, j);
            }
        }
        // new CSR, carrying the history of surviving pairs
        let mut first = vec![0u32; n + 1];
        for i in 0..n {
            first[i + 1] = first[i] + lists[i].len() as u32;
        }
        let total = first[n] as usize;
        let mut partner = Vec::with_capacity(total);
        let mut owner = Vec::with_capacity(total);
        for (i, l) in lists.iter().enumerate() {
            partner.extend_from_slice(l);
            owner.extend(std::iter::repeat_n(i as u32, l.len()));
        }
        let image: Vec<PeriodicImage> = owner
            .par_iter()
            .zip(partner.par_iter())
            .map(|(&i, &j)| {
                let s = cell.image_of(positions[i as usize] - positions[j as usize]);
                PeriodicImage::new([s.x as i8, s.y as i8, s.z as i8])
            })
            .collect();
        let history: Vec<DVec3> = if carried.is_empty() {
            vec![DVec3::ZERO; total]
        } else {
            owner
                .par_iter()
                .zip(partner.par_iter())
                .map(|(&i, &j)| carried.get(ids[i as usize], ids[j as usize]))
                .collect()
        };
        *self = NeighborList {
            skin,
            first,
            owner,
            partner,
            history,
            bond: Vec::new(),
            image,
            reference: positions.to_vec(),
            reference_cell: Some(*cell),
            builds: self.builds + 1,
        };
    }

    /// Bytes held by the lists.
    pub fn bytes(&self) -> usize {
        use std::mem::size_of;
        (self.first.capacity() + self.owner.capacity() + self.partner.capacity()) * size_of::<u32>()
            + self.history.capacity() * size_of::<DVec3>()
            + self.image.capacity() * size_of::<PeriodicImage>()
            + self.reference.capacity() * size_of::<DVec3>()
    }
}

/// The most bins per grain of a build (see [`bins`]).
const BINS_PER_GRAIN: usize = 8;

/// Bins per cell axis for a pair reach `reach` (m) and `n` grains: as many as fit across each
/// perpendicular height (a bin must be at least the reach wide, so that a grain's pairs lie in
/// its 27 bins), but no more than `BINS_PER_GRAIN` per grain (+ 64) in all — a dilute gas's
/// cell would otherwise allocate bins by its volume at every build (100 grains at a packing
/// fraction of 3.5e-7: 1.5e8 bins, 2 GB and 27 ms a step; LAMMPS stops there with "Too many
/// neighbor bins"). Wider bins only hold more grains; the list, sorted per owner, is the same.
pub fn bins(heights: DVec3, reach: f64, n: usize) -> [usize; 3] {
    let fit = (heights / reach).floor().max(DVec3::ONE);
    let most = (BINS_PER_GRAIN * n + 64) as f64;
    let shrink = (fit.element_product() / most).cbrt().max(1.0);
    let per_axis = |f: f64| ((f / shrink).floor() as usize).max(1);
    [per_axis(fit.x), per_axis(fit.y), per_axis(fit.z)]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Uniform numbers in [0, 1) from a xorshift generator.
    fn xorshift(mut s: u64) -> impl FnMut() -> f64 {
        move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s % 1_000_000) as f64 / 1e6
        }
    }

    /// Builds the list (skin 1e-5 m) and asserts it holds exactly the pairs a brute-force
    /// search of every pair finds; returns their count.
    fn build_and_compare_with_brute_force(cell: &PeriodicCell, pos: &[DVec3], rad: &[f64]) -> usize {
        let n = pos.len();
        let mut nl = NeighborList::new(1e-5);
        let ids: Vec<u64> = (1..=n as u64).collect();
        nl.build(cell, pos, rad, &ids, &CarriedHistory::default(), &[]);
        let mut brute = 0;
        for i in 0..n {
            for j in i + 1..n {
                let cut = rad[i] + rad[j] + 1e-5;
                if cell.minimum_image(pos[i] - pos[j]).length_squared() < cut * cut {
                    brute += 1;
                    let (o, p) = if owns(n, i, j) { (i, j) } else { (j, i) };
                    let range = nl.first[o] as usize..nl.first[o + 1] as usize;
                    assert!(nl.partner[range].contains(&(p as u32)), "missing pair {i} {j}");
                }
            }
        }
        assert_eq!(nl.pairs(), brute);
        brute
    }

    /// A dense pack's bins are as fine as the reach allows (bins of its size were what the
    /// list was built with before the bound); a dilute one's stay within the bound, and the
    /// bound keeps bins no narrower than the reach.
    #[test]
    fn bins_are_bounded_by_the_grain_count_and_never_narrower_than_the_reach() {
        assert_eq!(bins(DVec3::splat(4.5e-3), 3.1e-4, 4000), [14, 14, 14]);
        let h = DVec3::new(0.133, 0.12, 0.14);
        let b = bins(h, 3.1e-4, 100);
        assert!(b.iter().product::<usize>() <= 8 * 100 + 64, "{b:?}");
        for k in 0..3 {
            assert!(h[k] / b[k] as f64 >= 3.1e-4 && b[k] >= 1);
        }
        assert_eq!(bins(DVec3::splat(1e-4), 3.1e-4, 2), [1, 1, 1]);
    }

    /// In a dilute pack, whose bins the bound widens, the list still holds exactly the pairs of
    /// a brute-force search.
    #[test]
    fn a_dilute_packs_list_matches_brute_force() {
        let cell = PeriodicCell::new(DVec3::ZERO, DVec3::splat(0.05));
        let mut rnd = xorshift(777);
        let n = 60;
        // clusters of grains near a few points, so that pairs exist at all
        let centres: Vec<DVec3> = (0..4).map(|_| DVec3::new(rnd(), rnd(), rnd()) * 0.05).collect();
        let pos: Vec<DVec3> = (0..n).map(|i| centres[i % 4] + (DVec3::new(rnd(), rnd(), rnd()) - 0.5) * 1e-3).collect();
        let rad: Vec<f64> = (0..n).map(|_| 1e-4 + 5e-5 * rnd()).collect();
        let b = bins(cell.perpendicular_heights(), 2.0 * 1.5e-4 + 1e-5, n);
        assert!(b.iter().product::<usize>() < (0.05f64 / 3.1e-4).powi(3) as usize / 1000, "{b:?}");
        let brute = build_and_compare_with_brute_force(&cell, &pos, &rad);
        assert!(brute > 20, "{brute}");
    }

    /// The list holds exactly the pairs a brute-force search finds, across periodic faces.
    #[test]
    fn list_matches_brute_force_with_periodic_images() {
        let cell = PeriodicCell::new(DVec3::ZERO, DVec3::splat(1e-3));
        let mut rnd = xorshift(12345);
        let n = 400;
        let pos: Vec<DVec3> = (0..n).map(|_| DVec3::new(rnd(), rnd(), rnd()) * 1e-3).collect();
        let rad: Vec<f64> = (0..n).map(|_| 3e-5 + 2e-5 * rnd()).collect();
        build_and_compare_with_brute_force(&cell, &pos, &rad);
    }

    /// Every image code round-trips, and its shift is the image times the lengths.
    #[test]
    fn periodic_image_codes_round_trip() {
        let cell = PeriodicCell::new(DVec3::ZERO, DVec3::new(1.0, 2.0, 3.0));
        let shifts = PeriodicShifts::new(&cell);
        for z in -1..=1i8 {
            for y in -1..=1i8 {
                for x in -1..=1i8 {
                    let im = PeriodicImage::new([x, y, z]);
                    assert_eq!(im.cells(), [x, y, z]);
                    assert_eq!(shifts.of(im), DVec3::new(x as f64, 2.0 * y as f64, 3.0 * z as f64));
                }
            }
        }
    }

    /// Every unordered pair has exactly one owner, for odd and even counts.
    #[test]
    fn each_pair_has_exactly_one_owner() {
        for n in [1usize, 2, 3, 4, 7, 10] {
            for i in 0..n {
                assert!(!owns(n, i, i));
                for j in 0..n {
                    if i != j {
                        assert!(owns(n, i, j) ^ owns(n, j, i), "n={n} {i} {j}");
                    }
                }
            }
        }
        assert!(owns(100, 99, 0) && !owns(100, 0, 99) && owns(100, 0, 1));
    }
}
