//! Stress servo of the periodic cell (as YADE's PeriTriaxController, PFC's periodic servo),
//! on the whole stress tensor: each stress-controlled component strains the cell at
//! `ε̇ = clamp(gain · (σ − σ*)/s, ±max_strain_rate)` — `s = |σ*|` for a diagonal component
//! with a non-zero target, the stage's stress scale otherwise (off-diagonal components, whose
//! targets are usually zero) — and each strain-controlled component at its prescribed rate.
//! Diagonal components drive the stretching rates `L_xx, L_yy, L_zz`, off-diagonal ones the
//! shear rates `L_yz, L_xz, L_xy` of the upper-triangular velocity gradient
//! ([`VelocityGradient`]). Stress is compression positive: a component above its target
//! makes the cell expand (or shear) to relieve it.

use crate::cell::VelocityGradient;
use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};

/// How one component of the cell's deformation is set.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Control {
    /// servo the stress component to this target, Pa (compression positive)
    Stress(f64),
    /// strain at this rate, 1/s (negative: shortening)
    Rate(f64),
}

/// The stress scale, Pa, of a servo whose targets are all zero: relative errors need one, and
/// a zero mean target gives none.
pub const ZERO_TARGET_SCALE: f64 = 1.0;

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StressServo {
    /// `xx, yy, zz`
    pub diagonal: [Control; 3],
    /// `yz, xz, xy` (Voigt order)
    pub shear: [Control; 3],
    /// strain rate per unit relative stress error, 1/s
    pub gain: f64,
    /// largest servo strain rate, 1/s
    pub max_strain_rate: f64,
    /// stress scale of the relative error where the target gives none, Pa (> 0)
    pub scale: f64,
}

/// The servo's loop gain `λ`: the fraction of a relative stress error that one servo check
/// removes, for a pack of bulk modulus `bulk_modulus` (Pa) held at the stress scale `scale`
/// (`|p*|`, Pa), at gain `gain` (1/s) and a check every `check_seconds`. Hydrostatic control
/// strains each of the three axes at `g e` for a relative error `e`, a volumetric strain rate of
/// `3 g e`, so one check moves the pressure by `3 K g e Δt`:
///
/// `λ = 3 g Δt K / |p*|`.
///
/// Control of fewer axes moves a stress by `C11 + C12` (two axes, as in triaxial lateral control)
/// or `C11` (one axis) times the strain. Both are below `3K` in an isotropic pack whose shear
/// modulus is below `1.5 K`, so `λ` bounds their loop gain too. Below 1 the error shrinks
/// monotonically. Between 1 and 2 it changes sign at every check and still shrinks. Above 2
/// each correction overshoots by more than the error it removes, and the servo swings ever wider
/// (while the pack's stiffness allows).
pub fn loop_gain(gain: f64, check_seconds: f64, bulk_modulus: f64, scale: f64) -> f64 {
    3.0 * gain * check_seconds * bulk_modulus / scale
}

/// The gain, 1/s, at which the loop gain ([`loop_gain`]) is `lambda`.
pub fn gain_for_loop_gain(lambda: f64, check_seconds: f64, bulk_modulus: f64, scale: f64) -> f64 {
    lambda * scale / (3.0 * check_seconds * bulk_modulus)
}

/// The largest loop gain ([`loop_gain`]) the stiffness limit lets the servo run at
/// ([`StressServo::limited_by_stiffness`]): each check removes at most half of the error, so the
/// stress approaches its target without crossing it even where the contacts' viscous damping adds
/// its immediate response to the elastic one.
pub const MAX_LOOP_GAIN: f64 = 0.5;

/// Off-diagonal index pairs in Voigt order: yz, xz, xy.
const SHEAR_AXES: [(usize, usize); 3] = [(1, 2), (0, 2), (0, 1)];

/// `σ_ab` of a stress tensor given as rows.
fn component(stress: &[[f64; 3]; 3], a: usize, b: usize) -> f64 {
    if a == b {
        stress[a][a]
    } else {
        0.5 * (stress[a][b] + stress[b][a])
    }
}

/// Rows of a glam matrix (column-major).
pub fn rows(m: &DMat3) -> [[f64; 3]; 3] {
    crate::measures::mat_to_array(*m)
}

impl StressServo {
    /// Hydrostatic `p` with zero shear stress.
    pub fn hydrostatic(pressure: f64, gain: f64, max_strain_rate: f64) -> Self {
        Self::stress(DVec3::splat(pressure), gain, max_strain_rate)
    }

    /// Diagonal stress targets with zero shear stress.
    pub fn stress(target: DVec3, gain: f64, max_strain_rate: f64) -> Self {
        // errors are relative to the mean target; a zero target has none to be relative to,
        // and holds zero stress to ZERO_TARGET_SCALE instead (never a 0/0)
        let mean = target.abs().element_sum() / 3.0;
        let scale = if mean > 0.0 { mean } else { ZERO_TARGET_SCALE };
        StressServo {
            diagonal: [Control::Stress(target.x), Control::Stress(target.y), Control::Stress(target.z)],
            shear: [Control::Stress(0.0); 3],
            gain,
            max_strain_rate,
            scale,
        }
    }

    /// The smallest stress scale of the stress-controlled components, Pa: `|σ*|` of a diagonal
    /// component with a non-zero target, [`StressServo::scale`] of the others (None: every
    /// component is strain controlled).
    pub fn smallest_scale(&self) -> Option<f64> {
        let diagonal = self.diagonal.iter().filter_map(|c| match c {
            Control::Stress(t) if *t != 0.0 => Some(t.abs()),
            Control::Stress(_) => Some(self.scale),
            Control::Rate(_) => None,
        });
        let shear = self.shear.iter().filter_map(|c| matches!(c, Control::Stress(_)).then_some(self.scale));
        diagonal.chain(shear).reduce(f64::min)
    }

    /// This servo with its gain held to what the pack's stiffness allows: at most the gain at
    /// which one servo check (every `check_seconds`) would remove [`MAX_LOOP_GAIN`] of the
    /// relative error of the component with the smallest stress scale, for a pack of bulk
    /// modulus `bulk_modulus` ([`gain_for_loop_gain`]). A fixed relative gain corrects harder the
    /// lower the target (a pack's stiffness falls more slowly than its pressure); this limit keeps
    /// a low target or an unloading from overshooting while a target the gain suits runs as set
    /// (the same gain, bit for bit). No stiffness (a gas) or no stress control: as it is.
    pub fn limited_by_stiffness(&self, check_seconds: f64, bulk_modulus: f64) -> StressServo {
        let limit = self
            .smallest_scale()
            .map(|s| gain_for_loop_gain(MAX_LOOP_GAIN, check_seconds, bulk_modulus, s))
            .filter(|g| g.is_finite() && *g > 0.0);
        match limit {
            Some(g) if g < self.gain => StressServo { gain: g, ..*self },
            _ => *self,
        }
    }

    /// The relative error of a stress-controlled component (`None`: strain controlled).
    fn relative_error(&self, control: Control, measured: f64, diagonal: bool) -> Option<f64> {
        match control {
            Control::Stress(t) if diagonal && t != 0.0 => Some((measured - t) / t.abs()),
            Control::Stress(t) => Some((measured - t) / self.scale),
            Control::Rate(_) => None,
        }
    }

    /// The velocity gradient for the measured stress (rows, compression positive).
    pub fn velocity_gradient(&self, stress: &[[f64; 3]; 3]) -> VelocityGradient {
        let rate =
            |control: Control, measured: f64, diagonal: bool| match self.relative_error(control, measured, diagonal) {
                Some(rel) => (self.gain * rel).clamp(-self.max_strain_rate, self.max_strain_rate),
                None => match control {
                    Control::Rate(r) => r,
                    Control::Stress(_) => unreachable!(),
                },
            };
        let mut l = VelocityGradient::ZERO;
        for k in 0..3 {
            l.diagonal[k] = rate(self.diagonal[k], stress[k][k], true);
            let (a, b) = SHEAR_AXES[k];
            l.shear[k] = rate(self.shear[k], component(stress, a, b), false);
        }
        l
    }

    /// The largest relative error over the stress-controlled components (0 when none is).
    pub fn max_relative_error(&self, stress: &[[f64; 3]; 3]) -> f64 {
        let mut e: f64 = 0.0;
        for k in 0..3 {
            if let Some(r) = self.relative_error(self.diagonal[k], stress[k][k], true) {
                e = e.max(r.abs());
            }
            let (a, b) = SHEAR_AXES[k];
            if let Some(r) = self.relative_error(self.shear[k], component(stress, a, b), false) {
                e = e.max(r.abs());
            }
        }
        e
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A zero target (a stage holding an unloaded pack's stress) gives finite rates: none while
    /// the pack carries no stress, and expansion at the capped rate as soon as it carries any.
    #[test]
    fn a_zero_target_gives_finite_rates() {
        let servo = StressServo::stress(DVec3::ZERO, 500.0, 2000.0);
        assert_eq!(servo.scale, ZERO_TARGET_SCALE);
        let at_rest = servo.velocity_gradient(&diag(0.0));
        assert_eq!(at_rest.diagonal, DVec3::ZERO);
        let loaded = servo.velocity_gradient(&diag(1e3));
        assert_eq!(loaded.diagonal, DVec3::splat(2000.0), "expands, capped");
        assert!(servo.max_relative_error(&diag(0.0)).is_finite());
    }

    /// The limit lowers only a gain that would correct more than half the error per check, to
    /// exactly the gain that corrects half of it; a gain below leaves the servo as it was.
    #[test]
    fn the_stiffness_limit_lowers_only_a_gain_that_would_overshoot() {
        let servo = StressServo::hydrostatic(45.0, 10.0, 2000.0);
        let (dt, k) = (2e-7, 5.7e9);
        assert!(loop_gain(10.0, dt, k, 45.0) > 700.0);
        let limited = servo.limited_by_stiffness(dt, k);
        assert!((loop_gain(limited.gain, dt, k, 45.0) - MAX_LOOP_GAIN).abs() < 1e-12, "{}", limited.gain);
        assert_eq!(StressServo { gain: servo.gain, ..limited }, servo, "only the gain changes");
        let high = StressServo::hydrostatic(20e6, 500.0, 2000.0);
        assert!(loop_gain(500.0, dt, k, 20e6) < MAX_LOOP_GAIN);
        assert_eq!(high.limited_by_stiffness(dt, k), high);
        // a gas, and a servo with nothing to servo, stay as they are
        assert_eq!(servo.limited_by_stiffness(dt, 0.0), servo);
        let mut strained = servo;
        strained.diagonal = [Control::Rate(-1.0); 3];
        strained.shear = [Control::Rate(0.0); 3];
        assert_eq!(strained.smallest_scale(), None);
        assert_eq!(strained.limited_by_stiffness(dt, k), strained);
        // triaxial lateral control: the lateral targets set the scale
        let mut triaxial = StressServo::stress(DVec3::new(20e6, 20e6, 0.0), 500.0, 2000.0);
        triaxial.diagonal[2] = Control::Rate(-1.0);
        assert_eq!(triaxial.smallest_scale(), Some(triaxial.scale.min(20e6)));
    }

    fn diag(s: f64) -> [[f64; 3]; 3] {
        [[s, 0.0, 0.0], [0.0, s, 0.0], [0.0, 0.0, s]]
    }

    #[test]
    fn servo_compresses_below_target_and_expands_above() {
        let s = StressServo::hydrostatic(1e6, 10.0, 1.0);
        assert!(s.velocity_gradient(&diag(0.5e6)).diagonal.cmplt(DVec3::ZERO).all());
        assert!(s.velocity_gradient(&diag(2e6)).diagonal.cmpgt(DVec3::ZERO).all());
        assert_eq!(s.velocity_gradient(&diag(-1e9)).diagonal, DVec3::splat(-1.0));
        assert_eq!(s.velocity_gradient(&diag(1e6)), VelocityGradient::ZERO);
        assert!((s.max_relative_error(&diag(0.99e6)) - 0.01).abs() < 1e-12);
    }

    /// A positive (compressive-convention) shear stress above its zero target shears the
    /// cell positively, which relieves it; prescribed rates pass through.
    #[test]
    fn shear_stress_drives_the_shear_rate_and_rates_pass_through() {
        let mut s = StressServo::hydrostatic(1e6, 10.0, 1.0);
        let mut st = diag(1e6);
        st[0][1] = 0.02e6;
        st[1][0] = 0.02e6;
        let l = s.velocity_gradient(&st);
        assert!((l.shear.z - 10.0 * 0.02).abs() < 1e-12 && l.shear.x == 0.0 && l.shear.y == 0.0);
        assert!((s.max_relative_error(&st) - 0.02).abs() < 1e-12);
        s.diagonal[2] = Control::Rate(-0.5);
        assert_eq!(s.velocity_gradient(&st).diagonal.z, -0.5);
    }
}
