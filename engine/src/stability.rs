//! Whether a run is still sound: the cell wide enough for its pair list, finite and bounded
//! motion, overlaps within Hertz's range, and the crushed grains' fines inside the pores. Each
//! check returns the diagnosis a run stops with — what went wrong and the setting to change —
//! instead of letting it write garbage.

use crate::Simulation;

impl Simulation {
    /// The run's health: the cell wide enough ([`check_cell_width`](Self::check_cell_width)),
    /// then [`check_dynamics`](Self::check_dynamics).
    pub fn check_finite(&self) -> Result<(), String> {
        self.check_cell_width().map_err(|e| format!("at step {}: {e}", self.step_count))?;
        self.check_dynamics()
    }

    /// A sound cell shape, and no non-finite position or velocity, runaway motion or excessive
    /// overlap: the run has not gone unstable.
    pub fn check_dynamics(&self) -> Result<(), String> {
        let p = &self.particles;
        let (lengths, tilts) = (self.cell.lengths(), self.cell.tilts());
        if !(lengths.is_finite() && tilts.is_finite()) {
            return Err(format!(
                "the periodic cell became non-finite at step {} (lengths {lengths} m, tilts {tilts} m): the stress servo's strain rate was not finite, or the run blew up",
                self.step_count
            ));
        }
        self.cell.validate().map_err(|e| {
            let (r_min, r_max) = p.radius.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), r| (lo.min(*r), hi.max(*r)));
            format!(
                "at step {}: {e} — a shear stage strained the cell too far, or the stress servo tilted it chasing a shear stress the pack cannot hold: too few grains across the cell ({} grains), or sizes too unequal (largest/smallest radius {:.1}; a unit slip in pack.radius_max?)",
                self.step_count,
                p.len(),
                r_max / r_min
            )
        })?;
        if let Some(i) = (0..p.len()).find(|&i| !(p.position[i].is_finite() && p.velocity[i].is_finite())) {
            return Err(format!(
                "particle {} has a non-finite position or velocity at step {} (t = {:e} s): the time step {:e} s is too large for the contact stiffness, or the loading too fast",
                p.id[i], self.step_count, self.time, self.dt
            ));
        }
        // a grain that moves a tenth of its radius in one step is in a numerical blow-up
        // (quasi-static loading moves grains by far less), long before values overflow
        if let Some(i) = (0..p.len()).find(|&i| p.velocity[i].length() * self.dt > MAX_STEP_MOTION * p.radius[i]) {
            return Err(format!(
                "particle {} moves {:.2} of its radius in one step at step {} (speed {:.3e} m/s): the run is blowing up — the time step {:e} s is too large for the stiffest contact or bond (lower time.safety), or the loading is too fast (loading.max_strain_rate)",
                p.id[i],
                p.velocity[i].length() * self.dt / p.radius[i],
                self.step_count,
                p.velocity[i].length(),
                self.dt
            ));
        }
        // Hertz (and the contact laws' thin-layer bonds) hold for overlaps of a few per cent;
        // read from the last recorded force call (lever arm c_i = R_i − δ/2), no distances
        if self.records_step != Some(self.step_count) {
            return Ok(());
        }
        let nl = &self.neighbors;
        let worst = self
            .records
            .iter()
            .enumerate()
            .filter(|(_, r)| r.touching())
            .map(|(k, r)| {
                let (i, j) = (nl.owner[k] as usize, nl.partner[k] as usize);
                (2.0 * (p.radius[i] - r.lever_i) / p.radius[i].min(p.radius[j]), k)
            })
            .fold((0.0f64, 0usize), |a, b| if b.0 > a.0 { b } else { a });
        if worst.0 > MAX_OVERLAP {
            let k = worst.1;
            let (i, j) = (nl.owner[k] as usize, nl.partner[k] as usize);
            return Err(format!(
                "grains {} and {} overlap by {:.2} of the smaller radius at step {} (limit {MAX_OVERLAP}): far outside Hertz's small-strain range — the pressure is too high for these grains (a unit slip? pressures are Pa), or the time step is too large (time.safety)",
                p.id[i], p.id[j], worst.0, self.step_count
            ));
        }
        Ok(())
    }

    /// The fines of crushed grains ([`fines_volume`](Self::fines_volume): solid volume that
    /// carries no load and takes no room, [`crate::crushing`]) must fit in the pore space the
    /// grains leave. Once they fill it, the porosity counting them as solid is ≤ 0 and the
    /// model no longer describes the pack: an error naming the settings to change.
    pub fn check_fines(&self) -> Result<(), String> {
        if self.fines_volume == 0.0 {
            return Ok(());
        }
        let (cell, grains) = (self.cell.volume(), self.particles.solid_volume());
        let pore = cell - grains;
        if self.fines_volume < pore {
            return Ok(());
        }
        Err(format!(
            "at step {}: the fines of the crushed grains ({:.3e} m³, {:.0}% of the solid volume) no longer fit in the pore space between the grains ({:.3e} m³): counted as solid, they would make the porosity {:.2e}. The model keeps the fines as solid that carries no load and takes no room, so it does not hold past this point; the grains are too weak for this pressure (raise crushing.characteristic_strength or crushing.min_radius, or lower the target pressure)",
            self.step_count,
            self.fines_volume,
            100.0 * self.fines_volume / (self.fines_volume + grains),
            pore,
            1.0 - (grains + self.fines_volume) / cell,
        ))
    }

    /// The periodic cell must be at least twice the pair cutoff `2R_max + skin` across each
    /// pair of faces: the pair list keeps one (the minimum) image per pair, so in a narrower
    /// cell a grain could touch two images of one neighbour (or its own image), and the
    /// contacts it misses would let grains pass through each other.
    pub fn check_cell_width(&self) -> Result<(), String> {
        let r_max = self.particles.radius.iter().cloned().fold(0.0, f64::max);
        let needed = 2.0 * (2.0 * r_max + self.neighbors.skin);
        let width = self.cell.perpendicular_heights().min_element();
        // a non-finite cell is no narrow one: `check_dynamics` diagnoses it
        if width >= needed || !width.is_finite() {
            return Ok(());
        }
        // grains needed for the cell to stay `needed` wide when compacted to a dense packing
        // (the width scales as the cube root of the volume)
        let solids = self.particles.solid_volume();
        let dense_width = width * (solids / self.cell.volume() / DENSE_SOLID_FRACTION).cbrt().min(1.0);
        let grains = (self.particles.len() as f64 * (needed / dense_width).powi(3)).ceil();
        Err(format!(
            "the periodic cell is {width:.3e} m across, less than twice the pair cutoff 2(2R_max + skin) = {needed:.3e} m: a grain could touch two images of one neighbour, which the pair list cannot represent — the pack has too few grains for its cell (use at least ≈ {grains} grains, enough for a dense packing)"
        ))
    }
}

/// A solid fraction beyond what compaction reaches (glass beads: 0.63 at 100 MPa), for the
/// advice of [`Simulation::check_cell_width`].
const DENSE_SOLID_FRACTION: f64 = 0.70;

/// [`Simulation::check_finite`] stops a run where a grain moves more than this fraction of its
/// radius in one step.
pub const MAX_STEP_MOTION: f64 = 0.1;

/// [`Simulation::check_finite`] stops a run where two grains overlap by more than this
/// fraction of the smaller radius (glass at 500 MPa overlaps ≈ 0.1).
pub const MAX_OVERLAP: f64 = 0.3;
