//! Set-ups shared by the engine's integration tests.

use engine::{Pack, PeriodicCell};
use glam::DVec3;

/// `n × n × n` grains of radius `radius` on a lattice of the given spacing per axis, filling
/// a periodic cell of `n · spacing`; ids from 1.
pub fn lattice_pack(n: usize, spacing: DVec3, radius: f64) -> Pack {
    let mut positions = Vec::new();
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                positions.push(DVec3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * spacing);
            }
        }
    }
    Pack {
        cell: PeriodicCell::new(DVec3::ZERO, n as f64 * spacing),
        ids: (1..=positions.len() as u64).collect(),
        radii: vec![radius; positions.len()],
        positions,
    }
}
