//! Sphere packs: the plain pack file of `../shared/bench/` and random loose packs.
//!
//! File format: a `# box xlo xhi ylo yhi zlo zhi` line, optionally a `# tilt xy xz yz` line
//! (a triclinic cell, LAMMPS' convention), then rows `id x y z radius` (SI); other `#` lines
//! are comments.

use crate::cell::PeriodicCell;
use glam::DVec3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

#[derive(Clone, Debug, PartialEq)]
pub struct Pack {
    pub cell: PeriodicCell,
    pub ids: Vec<u64>,
    pub positions: Vec<DVec3>,
    pub radii: Vec<f64>,
}

#[derive(Debug, thiserror::Error)]
pub enum PackError {
    #[error("cannot read pack file {0}: {1}")]
    Io(String, std::io::Error),
    #[error("pack file {path}, line {line}: {reason}")]
    Format { path: String, line: usize, reason: String },
    #[error("random pack: {0}")]
    Generation(String),
}

impl Pack {
    pub fn read(path: &Path) -> Result<Self, PackError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| PackError::Io(p.clone(), e))?;
        let bad = |line: usize, reason: String| PackError::Format { path: p.clone(), line, reason };
        let mut cell = None;
        let (mut ids, mut positions, mut radii) = (Vec::new(), Vec::new(), Vec::new());
        // each grain's line, and the line of each id (ids are the grains' identity: pair
        // state is keyed by them, so two rows with one id are refused)
        let (mut lines, mut line_of_id) = (Vec::new(), std::collections::HashMap::new());
        for (k, raw) in text.lines().enumerate() {
            let line = k + 1;
            let t = raw.trim();
            if t.is_empty() {
                continue;
            }
            if let Some(rest) = t.strip_prefix('#') {
                let w: Vec<&str> = rest.split_whitespace().collect();
                if w.first() == Some(&"box") && cell.is_none() {
                    if w.len() != 7 {
                        return Err(bad(line, "'# box' needs xlo xhi ylo yhi zlo zhi".into()));
                    }
                    let v: Vec<f64> = w[1..]
                        .iter()
                        .map(|s| s.parse::<f64>())
                        .collect::<Result<_, _>>()
                        .map_err(|e| bad(line, format!("box: {e}")))?;
                    let (lo, hi) = (DVec3::new(v[0], v[2], v[4]), DVec3::new(v[1], v[3], v[5]));
                    if !(hi.cmpgt(lo).all() && lo.is_finite() && hi.is_finite()) {
                        return Err(bad(line, "box: need finite lo < hi on every axis".into()));
                    }
                    cell = Some(PeriodicCell::new(lo, hi));
                }
                if w.first() == Some(&"tilt") {
                    let c = cell.as_mut().ok_or_else(|| bad(line, "'# tilt' must follow the '# box' line".into()))?;
                    let v: Vec<f64> = w[1..]
                        .iter()
                        .map(|s| s.parse::<f64>())
                        .collect::<Result<_, _>>()
                        .map_err(|e| bad(line, format!("tilt: {e}")))?;
                    if v.len() != 3 {
                        return Err(bad(line, "'# tilt' needs xy xz yz".into()));
                    }
                    *c = PeriodicCell::triclinic(c.lo, c.lengths(), DVec3::new(v[0], v[1], v[2]));
                    c.validate().map_err(|e| bad(line, e))?;
                }
                continue;
            }
            let w: Vec<&str> = t.split_whitespace().collect();
            if w.len() != 5 {
                return Err(bad(line, format!("expected 'id x y z radius', got {} fields", w.len())));
            }
            let id: u64 = w[0].parse().map_err(|e| bad(line, format!("id: {e}")))?;
            let v: Vec<f64> = w[1..]
                .iter()
                .map(|s| s.parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|e| bad(line, format!("{e}")))?;
            if !(v[3].is_finite() && v[3] > 0.0 && v[..3].iter().all(|x| x.is_finite())) {
                return Err(bad(line, "coordinates must be finite and radius > 0".into()));
            }
            if let Some(first) = line_of_id.insert(id, line) {
                return Err(bad(line, format!("id {id} is already the grain of line {first}: ids must be unique")));
            }
            ids.push(id);
            positions.push(DVec3::new(v[0], v[1], v[2]));
            radii.push(v[3]);
            lines.push(line);
        }
        let cell = cell.ok_or_else(|| bad(1, "missing '# box xlo xhi ylo yhi zlo zhi' line".into()))?;
        if positions.is_empty() {
            return Err(bad(1, "no particles".into()));
        }
        let pack = Pack { cell, ids, positions, radii };
        if let Some((i, j, distance)) = pack.centre_inside_another() {
            let (a, b) = if lines[i] < lines[j] { (i, j) } else { (j, i) };
            return Err(bad(
                lines[b],
                format!(
                    "grain {} has its centre inside grain {} (line {}): centre distance {distance:.3e} m, radii {:.3e} and {:.3e} m — not a sphere pack (a duplicated or mistyped row?)",
                    pack.ids[b], pack.ids[a], lines[a], pack.radii[b], pack.radii[a]
                ),
            ));
        }
        Ok(pack)
    }

    /// The first pair of grains (in index order of the first) of which one has its centre
    /// inside the other — `|x_i − x_j| < max(R_i, R_j)`, minimum image, an overlap larger than
    /// the smaller radius — with their distance; None for a sphere pack. Binned in the cell's
    /// fractional coordinates (bins at least `2 R_max` wide, as many as the neighbour search
    /// would take: [`crate::neighbor::bins`]), so O(N).
    pub fn centre_inside_another(&self) -> Option<(usize, usize, f64)> {
        let r_max = self.radii.iter().copied().fold(0.0, f64::max);
        let m = crate::neighbor::bins(self.cell.perpendicular_heights(), 2.0 * r_max, self.positions.len());
        let bin_of = |p: DVec3| {
            let f = self.cell.fractional(self.cell.wrap(p) - self.cell.lo);
            let c = |v: f64, n: usize| ((v * n as f64).floor().max(0.0) as usize).min(n - 1);
            [c(f.x, m[0]), c(f.y, m[1]), c(f.z, m[2])]
        };
        let index = |b: [usize; 3]| (b[0] * m[1] + b[1]) * m[2] + b[2];
        let mut grid: Vec<Vec<usize>> = vec![Vec::new(); m[0] * m[1] * m[2]];
        let bin: Vec<[usize; 3]> = self.positions.iter().map(|p| bin_of(*p)).collect();
        for (i, b) in bin.iter().enumerate() {
            grid[index(*b)].push(i);
        }
        for (i, b) in bin.iter().enumerate() {
            let mut seen = Vec::with_capacity(27);
            for dx in -1i64..=1 {
                for dy in -1i64..=1 {
                    for dz in -1i64..=1 {
                        let w = |c: usize, d: i64, n: usize| (c as i64 + d).rem_euclid(n as i64) as usize;
                        let k = index([w(b[0], dx, m[0]), w(b[1], dy, m[1]), w(b[2], dz, m[2])]);
                        if seen.contains(&k) {
                            continue;
                        }
                        seen.push(k);
                        for &j in &grid[k] {
                            if j <= i {
                                continue;
                            }
                            let d = self.cell.minimum_image(self.positions[i] - self.positions[j]).length();
                            if d < self.radii[i].max(self.radii[j]) {
                                return Some((i, j, d));
                            }
                        }
                    }
                }
            }
        }
        None
    }

    pub fn write(&self, path: &Path, comment: &str) -> std::io::Result<()> {
        contact_laws::atomic_file::write_with(path, false, |w| {
            let (lo, hi) = (self.cell.lo, self.cell.lo + self.cell.lengths());
            writeln!(w, "# box {:.17e} {:.17e} {:.17e} {:.17e} {:.17e} {:.17e}", lo.x, hi.x, lo.y, hi.y, lo.z, hi.z)?;
            if !self.cell.is_orthorhombic() {
                let t = self.cell.tilts();
                writeln!(w, "# tilt {:.17e} {:.17e} {:.17e}", t.x, t.y, t.z)?;
            }
            writeln!(w, "# {comment}")?;
            writeln!(w, "# id x y z radius   (SI, metres)")?;
            for i in 0..self.positions.len() {
                let p = self.positions[i];
                writeln!(w, "{} {:.17e} {:.17e} {:.17e} {:.17e}", self.ids[i], p.x, p.y, p.z, self.radii[i])?;
            }
            Ok(())
        })
    }

    /// Random loose pack of `n` spheres with radii uniform in `[r_min, r_max]` at packing
    /// fraction `fraction` in a cubic periodic cell, by random sequential addition without
    /// overlap (reproducible from `seed`).
    pub fn random_loose(n: usize, r_min: f64, r_max: f64, fraction: f64, seed: u64) -> Result<Self, PackError> {
        if !(n > 0 && r_min > 0.0 && r_max >= r_min && fraction > 0.0 && fraction <= 0.4) {
            return Err(PackError::Generation(format!(
                "need n > 0, 0 < r_min ≤ r_max, 0 < fraction ≤ 0.4 (got n={n}, r=[{r_min}, {r_max}], fraction={fraction})"
            )));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut radii: Vec<f64> = (0..n).map(|_| rng.random_range(r_min..=r_max)).collect();
        radii.sort_by(|a, b| b.total_cmp(a)); // place the big ones first
        let volume: f64 = radii.iter().map(|r| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3)).sum();
        let edge = (volume / fraction).cbrt();
        let cell = PeriodicCell::new(DVec3::ZERO, DVec3::splat(edge));
        // bins at least 2 r_max wide, and at most ≈ 8 per grain (a dilute pack's cell is large)
        let m = crate::neighbor::bins(DVec3::splat(edge), 2.0 * r_max, n)[0];
        let mut grid: Vec<Vec<u32>> = vec![Vec::new(); m * m * m];
        let cid = |p: DVec3| {
            let c = |v: f64| ((v / edge * m as f64) as usize).min(m - 1);
            (c(p.x), c(p.y), c(p.z))
        };
        let mut positions: Vec<DVec3> = Vec::with_capacity(n);
        for (i, &r) in radii.iter().enumerate() {
            let mut placed = false;
            for _ in 0..100_000 {
                let p =
                    DVec3::new(rng.random_range(0.0..edge), rng.random_range(0.0..edge), rng.random_range(0.0..edge));
                let (cx, cy, cz) = cid(p);
                let mut ok = true;
                'scan: for dz in -1..=1isize {
                    for dy in -1..=1isize {
                        for dx in -1..=1isize {
                            let w = |c: usize, d: isize| (c as isize + d).rem_euclid(m as isize) as usize;
                            for &j in &grid[(w(cz, dz) * m + w(cy, dy)) * m + w(cx, dx)] {
                                let rr = r + radii[j as usize];
                                if cell.minimum_image(p - positions[j as usize]).length_squared() < rr * rr {
                                    ok = false;
                                    break 'scan;
                                }
                            }
                        }
                    }
                }
                if ok {
                    grid[(cz * m + cy) * m + cx].push(i as u32);
                    positions.push(p);
                    placed = true;
                    break;
                }
            }
            if !placed {
                return Err(PackError::Generation(format!("could not place particle {i} at fraction {fraction}")));
            }
        }
        Ok(Pack { cell, ids: (1..=n as u64).collect(), positions, radii })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn random_pack_is_reproducible_and_overlap_free() {
        let a = Pack::random_loose(300, 1e-4, 1.5e-4, 0.3, 7).unwrap();
        let b = Pack::random_loose(300, 1e-4, 1.5e-4, 0.3, 7).unwrap();
        assert_eq!(a, b);
        for i in 0..300 {
            for j in i + 1..300 {
                let d = a.cell.minimum_image(a.positions[i] - a.positions[j]).length();
                assert!(d >= a.radii[i] + a.radii[j]);
            }
        }
    }

    fn read_text(name: &str, text: &str) -> Result<Pack, PackError> {
        let path = std::env::temp_dir().join(format!("cemdem-pack-{name}-{}.txt", std::process::id()));
        std::fs::write(&path, text).unwrap();
        let pack = Pack::read(&path);
        std::fs::remove_file(&path).ok();
        pack
    }

    /// Ids are the grains' identity (pair state is keyed by them): a repeated id is refused,
    /// naming both lines; so is a row whose grain has its centre inside another's (found as
    /// two coincident rows, which ran and blew up at the fifth step), across the periodic
    /// boundary too — while touching and moderately overlapping grains are a pack.
    #[test]
    fn a_pack_file_with_a_repeated_id_or_a_grain_inside_another_is_refused() {
        let head = "# box 0 1e-3 0 1e-3 0 1e-3\n";
        let err = read_text("dup", &format!("{head}1 5e-4 5e-4 5e-4 1e-4\n1 1e-4 1e-4 1e-4 1e-4\n")).unwrap_err();
        assert!(err.to_string().contains("line 3: id 1 is already the grain of line 2"), "{err}");
        let err = read_text("same", &format!("{head}1 5e-4 5e-4 5e-4 1e-4\n2 5e-4 5e-4 5e-4 1e-4\n")).unwrap_err();
        assert!(err.to_string().contains("line 3: grain 2 has its centre inside grain 1 (line 2)"), "{err}");
        // across the boundary: x = 0.02 mm and x = 0.96 mm are 0.06 mm apart, inside r = 0.1 mm
        let err = read_text("wrap", &format!("{head}7 2e-5 5e-4 5e-4 1e-4\n9 9.6e-4 5e-4 5e-4 0.5e-4\n")).unwrap_err();
        assert!(err.to_string().contains("grain 9 has its centre inside grain 7"), "{err}");
        // touching (2R apart) and overlapping by half the radius: accepted
        let ok =
            read_text("ok", &format!("{head}1 2e-4 5e-4 5e-4 1e-4\n2 4e-4 5e-4 5e-4 1e-4\n3 2e-4 5e-4 3.5e-4 1e-4\n"));
        assert_eq!(ok.unwrap().ids, vec![1, 2, 3]);
        // every pair checked: a random pack against all pairs
        let a = Pack::random_loose(300, 1e-4, 1.5e-4, 0.35, 3).unwrap();
        assert_eq!(a.centre_inside_another(), None);
        let mut b = a.clone();
        b.positions[211] = b.positions[17] + DVec3::new(0.0, 0.5e-4, 0.0);
        assert_eq!(b.centre_inside_another().map(|(i, j, _)| (i, j)), Some((17, 211)));
    }

    #[test]
    fn pack_file_round_trips_every_bit() {
        let a = Pack::random_loose(50, 1e-4, 1.5e-4, 0.3, 1).unwrap();
        let path = std::env::temp_dir().join(format!("cemdem-pack-{}.txt", std::process::id()));
        a.write(&path, "test").unwrap();
        let b = Pack::read(&path).unwrap();
        std::fs::remove_file(&path).ok();
        assert_eq!(a.positions, b.positions);
        assert_eq!(a.radii, b.radii);
        assert_eq!(a.cell, b.cell);
    }
}
