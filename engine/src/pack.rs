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
            ids.push(id);
            positions.push(DVec3::new(v[0], v[1], v[2]));
            radii.push(v[3]);
        }
        let cell = cell.ok_or_else(|| bad(1, "missing '# box xlo xhi ylo yhi zlo zhi' line".into()))?;
        if positions.is_empty() {
            return Err(bad(1, "no particles".into()));
        }
        Ok(Pack { cell, ids, positions, radii })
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
        let m = ((edge / (2.0 * r_max)).floor() as usize).max(1);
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
