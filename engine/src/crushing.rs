//! Grain crushing: one failure criterion for cemented and uncemented grains, Weibull strengths
//! fixed per grain id, and fragmentation into an inscribed set of spheres.
//!
//! **Criterion.** A grain fails when the largest tensile stress its contacts put on its
//! surface reaches its strength. The stress is the Boussinesq radial surface stress of the
//! contact's pressure ([`contact_laws::surface_stress`]): `(1−2ν)p0/3` at the edge of an
//! uncemented Hertz contact (where glass fails by ring cracks), and for a cemented contact the
//! larger of its values at the direct-contact edge `a⁺` — the Hertz pressure of the force the
//! contact carried when the cement set, plus the bond's incremental traction `ΔN t_n`, the
//! cement's support outside `a` lowering it — and at the cement edge `b⁺`. Evaluated on the
//! recorded force calls the runner measures (every servo check), from the forces the force
//! loop computed: a scene without crushing pays nothing.
//!
//! **Strength.** `σ_f = σ0(d) (−ln U)^{1/m}`, Weibull with modulus `m` and characteristic
//! strength `σ0(d) = σ0(d0) (d/d0)^{−3/m}` (size effect of the weakest link in the volume);
//! `U ∈ (0, 1)` is a hash of the seed and the grain's id (SplitMix64), so a grain's strength
//! does not depend on anything else in the run, and fragments draw their own.
//!
//! **Fragments.** A failed grain of radius R is replaced by 8 spheres inscribed in it,
//! touching but not overlapping: two of radius R/2 along an axis normal to its most loaded
//! contact (the crack plane contains the load, as in diametral splitting), and the six of
//! radius R/3 of Soddy's hexlet in the ring around them (centres 2R/3 from the centre; each
//! touches both halves, its two neighbours and the parent's surface). They keep 47.2% of the
//! parent's volume; the rest is counted as *fines*: it stays in the solid volume of the
//! porosity but carries no load (reported: `Simulation::fines_volume`). Fragments move with
//! the parent's velocity field (`v + ω × r`), spin with it, get new ids (above every id used)
//! and record the parent and their generation. Grains smaller than `min_radius` do not break.
//! The parent's bonds break, logged as `grain_crushed`.

use crate::particles::NewGrain;
use crate::simulation::Simulation;
use contact_laws::surface_stress::{bond_ring_stress, hertz_ring_stress, SurfacePoint};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// The crushing model of a scene.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CrushingModel {
    /// Weibull modulus m
    pub weibull_modulus: f64,
    /// characteristic strength σ0 at the reference diameter, Pa
    pub characteristic_strength: f64,
    /// reference diameter d0, m
    pub reference_diameter: f64,
    /// grains below this radius do not break, m
    pub min_radius: f64,
    /// seed of the strength draws
    pub seed: u64,
    /// Poisson's ratio of the grains
    pub poisson: f64,
}

/// SplitMix64: a well-mixed hash of a 64-bit value (also the tests' deterministic mutation
/// stream: `splitmix64(seed + k·0x9E3779B97F4A7C15)` for k = 0, 1, …).
pub fn splitmix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E3779B97F4A7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D049BB133111EB);
    x ^ (x >> 31)
}

impl CrushingModel {
    /// `U ∈ (0, 1)` of grain `id`.
    fn uniform(&self, id: u64) -> f64 {
        let h = splitmix64(splitmix64(self.seed) ^ id);
        ((h >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// The strength of grain `id` of radius `radius` (Pa; infinite below `min_radius`).
    pub fn strength(&self, id: u64, radius: f64) -> f64 {
        if radius < self.min_radius {
            return f64::INFINITY;
        }
        let m = self.weibull_modulus;
        let sigma0 = self.characteristic_strength * (2.0 * radius / self.reference_diameter).powf(-3.0 / m);
        sigma0 * (-self.uniform(id).ln()).powf(1.0 / m)
    }
}

/// The largest tensile surface stress on a grain at the last recorded force call.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceLoad {
    /// Pa (tension positive); 0 for a grain without compressive contacts
    pub stress: f64,
    pub point: SurfacePoint,
    /// unit normal of that contact (toward the grain)
    pub direction: DVec3,
}

/// Every grain's largest tensile surface stress, from the last recorded force call's pair
/// forces (Hertz contacts) and bond states (cemented contacts).
pub fn surface_loads(sim: &Simulation, poisson: f64) -> Vec<SurfaceLoad> {
    let p = &sim.particles;
    let none = SurfaceLoad { stress: 0.0, point: SurfacePoint::HertzContact, direction: DVec3::X };
    let mut out = vec![none; p.len()];
    let nl = &sim.neighbors;
    let records = sim.pair_records();
    let bonds = &sim.bonds;
    for (k, o) in records[..nl.pairs()].iter().enumerate() {
        if !o.touching() {
            continue;
        }
        let (i, j) = (nl.owner[k] as usize, nl.partner[k] as usize);
        let d = sim.cell.minimum_image(p.position[i] - p.position[j]);
        let r = d.length();
        let n = d / r;
        let (point, stress) = match nl.bond.get(k).copied().filter(|b| *b != crate::bonds::NO_BOND) {
            Some(b) => {
                let (b, g) = (b as usize, &bonds.geometry[b as usize]);
                bond_ring_stress(
                    poisson,
                    bonds.preload_of(b),
                    g.contact_radius,
                    g.cement_radius,
                    // cracked cement carries no tension: its total normal load is ≥ 0
                    if bonds.is_cracked(b) {
                        bonds.normal_increment(b, r).max(-bonds.preload_of(b))
                    } else {
                        bonds.normal_increment(b, r)
                    },
                    g.inner_load_fraction,
                    g.contact_edge_traction,
                )
            }
            None => {
                let f_n = o.force_on_i.dot(n);
                let (ri, rj) = (p.radius[i], p.radius[j]);
                let delta = ri + rj - r;
                if f_n <= 0.0 || delta <= 0.0 {
                    continue;
                }
                let a = (ri * rj / (ri + rj) * delta).sqrt();
                (SurfacePoint::HertzContact, hertz_ring_stress(poisson, f_n, a))
            }
        };
        if stress > out[i].stress {
            out[i] = SurfaceLoad { stress, point, direction: n };
        }
        if stress > out[j].stress {
            out[j] = SurfaceLoad { stress, point, direction: -n };
        }
    }
    out
}

/// The 8 fragments of a grain of radius `radius` at `x` (offsets and radii), split along an
/// axis normal to `load` (see the module doc), shrunk by 1e-6 so that rounding never makes
/// them overlap.
pub fn fragment_pattern(radius: f64, load: DVec3) -> Vec<(DVec3, f64)> {
    let n = load.normalize();
    // the coordinate axis least aligned with the load
    let e =
        [DVec3::X, DVec3::Y, DVec3::Z].into_iter().min_by(|a, b| n.dot(*a).abs().total_cmp(&n.dot(*b).abs())).unwrap();
    let u = n.cross(e).normalize();
    let (v, w) = (n, u.cross(n).normalize());
    let shrink = 1.0 - 1e-6;
    let mut out = vec![(u * 0.5 * radius, 0.5 * radius * shrink), (-u * 0.5 * radius, 0.5 * radius * shrink)];
    for k in 0..6 {
        let t = std::f64::consts::FRAC_PI_3 * k as f64;
        out.push(((v * t.cos() + w * t.sin()) * (2.0 * radius / 3.0), radius / 3.0 * shrink));
    }
    out
}

/// A grain that broke.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CrushEvent {
    pub step: u64,
    /// s
    pub time: f64,
    pub id: u64,
    pub generation: u8,
    /// m
    pub radius: f64,
    /// the surface stress that broke it, and its strength, Pa
    pub stress: f64,
    pub strength: f64,
    pub point: SurfacePoint,
    pub fragments: Vec<u64>,
    /// volume passed to the fines, m³
    pub fines_volume: f64,
}

/// Find the grains whose surface stress reached their strength (at the last recorded force
/// call) and replace them by their fragments; returns the events, in id order, and the
/// elastic energy of the pack before and after (J).
pub fn crush(sim: &mut Simulation, model: &CrushingModel, density: f64) -> Result<(Vec<CrushEvent>, f64, f64), String> {
    let loads = surface_loads(sim, model.poisson);
    let p = &sim.particles;
    let mut failed: Vec<usize> = (0..p.len())
        .filter(|&i| loads[i].stress > 0.0 && loads[i].stress >= model.strength(p.id[i], p.radius[i]))
        .collect();
    if failed.is_empty() {
        return Ok((Vec::new(), 0.0, 0.0));
    }
    failed.sort_by_key(|&i| p.id[i]);
    let before = sim.measures().elastic_energy;
    let mut next_id = sim.particles.max_id().max(sim.max_id_issued) + 1;
    let mut events = Vec::with_capacity(failed.len());
    let mut grains = Vec::new();
    let p = &sim.particles;
    for &i in &failed {
        let (x, v, w, r) = (p.position[i], p.velocity[i], p.angular_velocity[i], p.radius[i]);
        let generation = p.state[i].generation.saturating_add(1);
        let mut ids = Vec::with_capacity(8);
        let mut kept = 0.0;
        for (offset, radius) in fragment_pattern(r, loads[i].direction) {
            ids.push(next_id);
            kept += radius.powi(3);
            grains.push(NewGrain {
                id: next_id,
                parent: p.id[i],
                generation,
                position: x + offset,
                velocity: v + w.cross(offset),
                angular_velocity: w,
                radius,
                density,
            });
            next_id += 1;
        }
        let fines = 4.0 / 3.0 * std::f64::consts::PI * (r.powi(3) - kept);
        events.push(CrushEvent {
            step: sim.step_count,
            time: sim.time,
            id: p.id[i],
            generation: p.state[i].generation,
            radius: r,
            stress: loads[i].stress,
            strength: model.strength(p.id[i], r),
            point: loads[i].point,
            fragments: ids,
            fines_volume: fines,
        });
    }
    let gone: Vec<u64> = failed.iter().map(|&i| sim.particles.id[i]).collect();
    sim.max_id_issued = next_id - 1;
    sim.fines_volume += events.iter().map(|e| e.fines_volume).sum::<f64>();
    sim.crushed_original_grains += events.iter().filter(|e| e.generation == 0).count() as u64;
    sim.replace_grains(&gone, &grains)?;
    let after = sim.measures().elastic_energy;
    Ok((events, before, after))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fragments_are_inscribed_and_do_not_overlap() {
        let r = 1.3e-4;
        let f = fragment_pattern(r, DVec3::new(0.3, -0.2, 0.9));
        assert_eq!(f.len(), 8);
        for (k, (x, a)) in f.iter().enumerate() {
            assert!(x.length() + a <= r * (1.0 + 1e-12), "fragment {k} leaves the parent");
            for (y, b) in &f[k + 1..] {
                assert!((*x - *y).length() >= a + b, "fragments overlap");
            }
        }
        let kept: f64 = f.iter().map(|(_, a)| a.powi(3)).sum::<f64>() / r.powi(3);
        assert!((kept - (2.0 / 8.0 + 6.0 / 27.0)).abs() < 1e-5, "{kept}");
    }

    /// The draws are Weibull: the median of many grains' strengths at the reference size is
    /// σ0 (ln 2)^{1/m}, and smaller grains are stronger by (d/d0)^{−3/m}.
    #[test]
    fn strengths_follow_the_weibull_law_with_its_size_effect() {
        let m = CrushingModel {
            weibull_modulus: 4.0,
            characteristic_strength: 1e9,
            reference_diameter: 2e-4,
            min_radius: 1e-5,
            seed: 7,
            poisson: 0.28,
        };
        let mut s: Vec<f64> = (1..=20_001).map(|id| m.strength(id, 1e-4)).collect();
        s.sort_by(f64::total_cmp);
        let median = s[10_000];
        let expected = 1e9 * 2f64.ln().powf(0.25);
        assert!((median / expected - 1.0).abs() < 0.01, "{median} vs {expected}");
        assert!((m.strength(5, 0.5e-4) / m.strength(5, 1e-4) - 2f64.powf(0.75)).abs() < 1e-12);
        assert_eq!(m.strength(5, 0.5e-5), f64::INFINITY);
        assert_eq!(m.strength(9, 1e-4), m.strength(9, 1e-4));
    }
}
