//! A stage that does not settle: how its stress swung about its target ([`TargetSwings`]) and
//! the diagnosis that names the likely cause and the setting to change ([`not_equilibrated`]).

use super::RunError;
use crate::scene::{Loading, TimeSpec};
use crate::stage::{Hold, Stage};
use engine::measures::StateMeasures;
use serde::{Deserialize, Serialize};

/// The servo's overshoots in a stage: each time the mean stress goes from more than the
/// tolerance band below its target to more than the band above it, or back, is a crossing.
/// A servo that keeps crossing is overshooting (its gain is too high for how stiff the pack is
/// relative to the target), not settling slowly: the two want opposite advice.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TargetSwings {
    /// the side of the band the stress was last seen outside of: −1 below, +1 above, 0 not yet
    pub side: i8,
    /// servo checks recorded
    pub checks: u64,
    /// crossings from one side of the band to the other
    pub crossings: u64,
    /// the lowest and the highest relative error `(p − p*)/|p*|` seen
    pub lowest: f64,
    pub highest: f64,
}

/// A stage that never settles is diagnosed as an overshooting servo when its stress crossed
/// its target at least this many times, and at one servo check in a hundred or more (an
/// overshooting servo crosses at nearly every check; a stage that overshot a few times on its
/// way and then settled too slowly did not overshoot for want of a lower gain).
const OVERSHOOTING: u64 = 4;

impl TargetSwings {
    /// Whether the servo kept overshooting its target (see [`OVERSHOOTING`]).
    pub(super) fn overshooting(&self) -> bool {
        self.crossings >= OVERSHOOTING && 100 * self.crossings >= self.checks
    }

    /// Record one servo check's relative error of the mean stress; true where the stress
    /// crossed from one side of the band to the other since the last check outside it.
    pub(super) fn record(&mut self, relative_error: f64, band: f64) -> bool {
        if !relative_error.is_finite() {
            return false;
        }
        self.checks += 1;
        // the swing is measured from the first crossing on: the stage's approach to its target
        // (from a loose pack, or from a much higher pressure) is no overshoot
        if self.crossings > 0 {
            self.lowest = self.lowest.min(relative_error);
            self.highest = self.highest.max(relative_error);
        }
        let side = if relative_error > band {
            1
        } else if relative_error < -band {
            -1
        } else {
            return false;
        };
        let crossed = self.side != 0 && side != self.side;
        if crossed {
            if self.crossings == 0 {
                (self.lowest, self.highest) = (relative_error, relative_error);
            }
            self.crossings += 1;
        }
        self.side = side;
        crossed
    }
}

/// What a stage's equilibrium was judged against, for the diagnosis of one that never got there.
pub(super) struct EquilibriumLimits {
    /// relative stress tolerance
    pub(super) band: f64,
    /// unbalanced-force ratio limit
    pub(super) unbalanced_force: f64,
    /// the scene's time-step safety factor (`time.safety`)
    pub(super) safety: f64,
    /// the stage's servo gain, 1/s
    pub(super) servo_gain: f64,
    /// the gain the servo ran at in the last check: the stage's, or lower where the pack's
    /// stiffness held it ([`StressServo::limited_by_stiffness`](engine::servo::StressServo::limited_by_stiffness)), 1/s
    pub(super) effective_gain: f64,
    /// the settings the stage sets itself (the others are `[loading]`'s)
    pub(super) stage_sets: crate::stage::Equilibrium,
}

impl EquilibriumLimits {
    /// The key that sets the stage's `setting` (`servo_gain`, `max_steps`, `unbalanced_force`):
    /// the stage's own where it sets one, else `[loading]`'s.
    fn key(&self, number: usize, setting: &str) -> String {
        let s = &self.stage_sets;
        let own = match setting {
            "servo_gain" => s.servo_gain.is_some(),
            "max_steps" => s.max_steps.is_some(),
            "unbalanced_force" => s.unbalanced_force.is_some(),
            _ => unreachable!("not an equilibrium setting: {setting}"),
        };
        match (own, setting) {
            (true, _) => format!("stage[{number}].{setting}"),
            (false, "max_steps") => "loading.max_steps_per_stage".into(),
            (false, _) => format!("loading.{setting}"),
        }
    }
}

/// The pack as a stage that never settled left it, for the diagnosis.
pub(super) struct PackAtStop {
    /// the largest relative error of the servoed stress components
    pub(super) stress_error: f64,
    /// bulk stiffness by the uniform-strain sum, Pa ([`engine::probe::uniform_strain_bulk_modulus`])
    pub(super) bulk_stiffness: f64,
    /// bonds that broke in this stage
    pub(super) bonds_broken_in_stage: usize,
}

/// `g` rounded down to one significant digit, as a user would write it (0.3, not
/// 0.30000000000000004); None for a gain that is not finite and positive.
fn one_digit_below(g: f64) -> Option<f64> {
    (g.is_finite() && g > 0.0).then(|| {
        // the leading digit over a power of ten, so that 0.3 prints as 0.3
        let k = g.log10().floor() as i32;
        let digit = (g / 10f64.powi(k)).floor().clamp(1.0, 9.0);
        if k < 0 {
            digit / 10f64.powi(-k)
        } else {
            digit * 10f64.powi(k)
        }
    })
}

/// Above this multiple of its limit, an unbalanced-force ratio at the end of a stage means the
/// pack never came to rest (rather than settling slowly).
const NEVER_AT_REST: f64 = 10.0;

/// The largest `time.safety` at which damped compactions were measured to settle (README,
/// "time step": bisected on a 300-grain compaction, 0.25 settles and 0.28 does not).
const MEASURED_STABLE_SAFETY: f64 = 0.25;

pub(super) fn not_equilibrated(
    number: usize,
    stage: &Stage,
    steps: u64,
    m: &StateMeasures,
    limits: &EquilibriumLimits,
    pack: &PackAtStop,
    swings: &TargetSwings,
) -> RunError {
    let error = pack.stress_error;
    let target = match (stage.target_pressure(), stage) {
        (Some(p), _) => format!("{p:e} Pa"),
        (None, Stage::Relax(r)) if r.hold == Hold::Strain => "the cell held fixed".into(),
        (None, Stage::Relax(_)) => "the stress it started at".into(),
        (None, _) => stage.kind().to_string(),
    };
    let default_safety = TimeSpec::default().safety;
    let restless = m.unbalanced_force_ratio >= NEVER_AT_REST * limits.unbalanced_force;
    // the servo ran below the stage's gain: the pack's stiffness held it (`limited_by_stiffness`)
    let held = limits.effective_gain < limits.servo_gain;
    let held_at = || {
        format!(
            "{:.2e}/s, held there by the pack's bulk stiffness (now {:.2e} Pa by the uniform-strain sum): at most half the stress error corrected per servo check",
            limits.effective_gain, pack.bulk_stiffness
        )
    };
    let advice = if swings.overshooting() {
        let key = limits.key(number, "servo_gain");
        let gain = one_digit_below(limits.effective_gain / 5.0).unwrap_or(limits.effective_gain / 5.0);
        let cause = if held {
            format!(
                "even at {} — the pack's own motion carries it past the target (grains losing and regaining contact at a target this low)",
                held_at()
            )
        } else {
            "— its gain is too high for how the pack responds at a target this low".to_string()
        };
        format!(
            "the servo overshoots: the stress crossed its target {} times in this stage, swinging between {:.0}% below and {:.0}% above it {cause}; lower the gain for this stage (stage[{number}].servo_gain; {key} is {}), e.g. to {gain}",
            swings.crossings,
            -100.0 * swings.lowest,
            100.0 * swings.highest,
            limits.servo_gain,
        )
    } else if m.coordination < 1.0 && limits.servo_gain < 0.1 * Loading::default().servo_gain {
        let key = limits.key(number, "servo_gain");
        format!(
            "the pack is still a gas (coordination {:.2}): at {key} = {} the servo compacts the cell at only {} per second for a stress error of 100% (default gain {}) — raise it",
            m.coordination,
            limits.servo_gain,
            limits.servo_gain,
            Loading::default().servo_gain
        )
    } else if m.coordination < 1.0 {
        format!(
            "the pack is a gas at this pressure (no load-bearing contact network: coordination {:.2}); a target this low may be a unit slip (pressures are Pa: 100 MPa is 100e6 or \"100 MPa\"), or start from a denser pack",
            m.coordination
        )
    } else if restless && limits.safety > default_safety {
        format!(
            "the pack never came to rest (unbalanced-force ratio {:.2}, limit {:.2}) with a time step larger than the default: time.safety = {} (default {default_safety}; damped compactions were measured to settle only up to ≈ {MEASURED_STABLE_SAFETY}) — the step may be past this pack's stable range: lower time.safety",
            m.unbalanced_force_ratio, limits.unbalanced_force, limits.safety
        )
    } else if error > limits.band && held {
        format!(
            "the stress is {:.2}% from its target (band {:.2}%), the servo at {} (a higher {} would not be used); raise {}",
            100.0 * error,
            100.0 * limits.band,
            held_at(),
            limits.key(number, "servo_gain"),
            limits.key(number, "max_steps"),
        )
    } else if error > limits.band {
        format!(
            "the stress is {:.2}% from its target (band {:.2}%); raise {} or {}",
            100.0 * error,
            100.0 * limits.band,
            limits.key(number, "max_steps"),
            limits.key(number, "servo_gain")
        )
    } else {
        let moving = if matches!(stage, Stage::Relax(r) if r.hold == Hold::Strain) {
            "the pack keeps moving in its fixed cell"
        } else {
            "the stress is on target but the pack keeps moving"
        };
        format!(
            "{moving}: raise {} or loosen {}",
            limits.key(number, "max_steps"),
            limits.key(number, "unbalanced_force")
        )
    };
    let advice = match pack.bonds_broken_in_stage {
        0 => advice,
        n => format!("{n} bonds broke in this stage ({} left intact); {advice}", m.bonds),
    };
    RunError::NotEquilibrated {
        stage: number,
        kind: stage.kind().into(),
        target,
        steps,
        pressure: m.pressure,
        ufr: m.unbalanced_force_ratio,
        coordination: m.coordination,
        advice,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pack at stress error `error` whose stiffness the diagnosis does not know (the advice
    /// without it).
    fn unknown_pack(error: f64) -> PackAtStop {
        PackAtStop { stress_error: error, bulk_stiffness: f64::NAN, bonds_broken_in_stage: 0 }
    }

    fn advice_for(ufr: f64, coordination: f64, safety: f64, error: f64) -> String {
        advice_with_swings(ufr, coordination, safety, error, &TargetSwings::default())
    }

    fn advice_with_swings(ufr: f64, coordination: f64, safety: f64, error: f64, swings: &TargetSwings) -> String {
        let m = StateMeasures { unbalanced_force_ratio: ufr, coordination, pressure: 1e7, ..Default::default() };
        let limits = EquilibriumLimits {
            band: 0.01,
            unbalanced_force: 0.01,
            safety,
            servo_gain: 500.0,
            effective_gain: 500.0,
            stage_sets: Default::default(),
        };
        not_equilibrated(4, &Stage::hydrostatic(1e7), 2_000_000, &m, &limits, &unknown_pack(error), swings).to_string()
    }

    /// The advice names the key that sets each setting in this stage: the stage's own where it
    /// sets one, else `[loading]`'s.
    #[test]
    fn the_advice_names_the_stages_own_keys_where_it_sets_them() {
        let m = StateMeasures { unbalanced_force_ratio: 0.02, coordination: 5.0, pressure: 1e7, ..Default::default() };
        let advice = |stage_sets: crate::stage::Equilibrium, error: f64| {
            let limits = EquilibriumLimits {
                band: 0.01,
                unbalanced_force: 0.01,
                safety: 0.15,
                servo_gain: 500.0,
                effective_gain: 500.0,
                stage_sets,
            };
            not_equilibrated(
                4,
                &Stage::hydrostatic(1e7),
                2_000_000,
                &m,
                &limits,
                &unknown_pack(error),
                &TargetSwings::default(),
            )
            .to_string()
        };
        let own = crate::stage::Equilibrium {
            unbalanced_force: Some(0.01),
            max_steps: Some(1000),
            servo_gain: Some(100.0),
            ..Default::default()
        };
        let moving = advice(Default::default(), 0.0);
        assert!(moving.contains("raise loading.max_steps_per_stage or loosen loading.unbalanced_force"), "{moving}");
        let moving = advice(own, 0.0);
        assert!(moving.contains("raise stage[4].max_steps or loosen stage[4].unbalanced_force"), "{moving}");
        let off = advice(Default::default(), 0.05);
        assert!(off.contains("raise loading.max_steps_per_stage or loading.servo_gain"), "{off}");
        let off = advice(own, 0.05);
        assert!(off.contains("raise stage[4].max_steps or stage[4].servo_gain"), "{off}");
    }

    fn swings_of(errors: &[f64]) -> TargetSwings {
        let mut s = TargetSwings::default();
        errors.iter().for_each(|e| {
            s.record(*e, 0.01);
        });
        s
    }

    /// A crossing is a move from outside the band on one side to outside it on the other:
    /// the approach to the target and the wiggles inside the band are none, and the swing's
    /// extremes are taken from the first crossing on (not the stage's start, far from target).
    #[test]
    fn target_swings_count_crossings_of_the_band_only() {
        // from a loose pack: up to the target, a little past it inside the band, settled
        let settling = swings_of(&[-1.0, -0.6, -0.2, -0.03, 0.005, -0.004, 0.002, 0.0]);
        assert_eq!((settling.crossings, settling.checks), (0, 8));
        assert!(!settling.overshooting());
        // unloading from 600 times the target, then swinging across it at every check
        let mut errors = vec![600.0, 40.0];
        errors.extend((0..50).map(|k| if k % 2 == 0 { -1.1 } else { 2.3 }));
        let chattering = swings_of(&errors);
        assert_eq!(chattering.crossings, 50);
        assert_eq!((chattering.lowest, chattering.highest), (-1.1, 2.3));
        assert!(chattering.overshooting());
        // a few overshoots early in a long stage that then settles slowly: not the servo
        let mut errors: Vec<f64> = [-1.0, 0.5, -0.3, 0.2, -0.1, 0.05].into();
        errors.extend(std::iter::repeat_n(0.02, 1000));
        let early = swings_of(&errors);
        assert_eq!(early.crossings, 5);
        assert!(!early.overshooting());
        // non-finite errors (no contacts) are skipped
        assert_eq!(swings_of(&[f64::NAN, f64::INFINITY]).checks, 0);
        // `record` says at which checks the stress crossed (what re-judges the servo's gain)
        let mut s = TargetSwings::default();
        let crossed: Vec<bool> = [-1.0, 0.005, 0.5, -0.5, -0.2, 0.3].map(|e| s.record(e, 0.01)).into();
        assert_eq!(crossed, [false, false, true, true, false, true]);
    }

    /// A servo that keeps crossing its target is told to lower its gain, naming the stage's
    /// key and a value, whatever the last state looks like (even a momentary gas).
    #[test]
    fn an_overshooting_servo_is_told_to_lower_its_gain() {
        let chattering = swings_of(&(0..40).map(|k| if k % 2 == 0 { -1.0 } else { 1.5 }).collect::<Vec<_>>());
        for coordination in [0.1, 5.2] {
            let advice = advice_with_swings(0.5, coordination, 0.15, 0.8, &chattering);
            assert!(advice.contains("servo overshoots") && advice.contains("39 times"), "{advice}");
            assert!(advice.contains("stage[4].servo_gain") && advice.contains("e.g. to 100"), "{advice}");
            assert!(!advice.contains("gas") && !advice.contains("raise"), "{advice}");
        }
        // a stiff pack and a low target: a cemented pack (K ≈ 5.7 GPa by the uniform-strain
        // sum) unloaded to 45 Pa at gain 10, a check every 20 steps of 1e-8 s: the loop gain
        // 3·10·2e-7·5.7e9/45 = 760 held the servo to 0.5·45/(3·5.7e9·2e-7) = 6.58e-3/s; if it
        // overshoots even so, the advice is a fifth of the gain it ran at, 1.3e-3: 0.001 at one digit
        let m = StateMeasures {
            unbalanced_force_ratio: 0.5,
            coordination: 3.4,
            pressure: 2e5,
            bonds: 27,
            ..Default::default()
        };
        let check_seconds = 20.0 * 1e-8;
        let held =
            engine::servo::StressServo::hydrostatic(45.0, 10.0, 2000.0).limited_by_stiffness(check_seconds, 5.7e9);
        assert!((held.gain - 0.5 * 45.0 / (3.0 * 5.7e9 * check_seconds)).abs() < 1e-15, "{}", held.gain);
        let mut limits = EquilibriumLimits {
            band: 0.01,
            unbalanced_force: 0.01,
            safety: 0.15,
            servo_gain: 10.0,
            effective_gain: held.gain,
            stage_sets: crate::stage::Equilibrium { servo_gain: Some(10.0), ..Default::default() },
        };
        let stiff = PackAtStop { stress_error: 0.8, bulk_stiffness: 5.7e9, bonds_broken_in_stage: 1068 };
        let advice =
            not_equilibrated(7, &Stage::hydrostatic(45.0), 2_000_000, &m, &limits, &stiff, &chattering).to_string();
        assert!(advice.contains("e.g. to 0.001") && advice.contains("even at 6.58e-3/s"), "{advice}");
        assert!(advice.contains("stage[7].servo_gain is 10"), "{advice}");
        assert!(advice.contains("1068 bonds broke in this stage (27 left intact)"), "{advice}");
        // held and not overshooting, only slow: a higher gain would not be used
        let slow =
            not_equilibrated(7, &Stage::hydrostatic(45.0), 2_000_000, &m, &limits, &stiff, &TargetSwings::default())
                .to_string();
        assert!(slow.contains("would not be used") && slow.ends_with("raise loading.max_steps_per_stage"), "{slow}");
        // not held: a fifth of the stage's gain
        limits.effective_gain = limits.servo_gain;
        let soft = PackAtStop { stress_error: 0.8, bulk_stiffness: 1e6, bonds_broken_in_stage: 0 };
        let advice =
            not_equilibrated(7, &Stage::hydrostatic(45.0), 2_000_000, &m, &limits, &soft, &chattering).to_string();
        assert!(advice.contains("e.g. to 2") && !advice.contains("stiffness") && !advice.contains("broke"), "{advice}");
        // the gain is rounded down to one digit, printed as the user would write it
        let digit = |g: f64| one_digit_below(g).map(|g| g.to_string());
        assert_eq!(
            [0.35, 25.0, 0.0197, 1.0, 7e-4].map(digit).map(Option::unwrap),
            ["0.3", "20", "0.01", "1", "0.0007"]
        );
        assert_eq!((digit(0.0), digit(f64::NAN), digit(f64::INFINITY)), (None, None, None));
        let undefined = advice_with_swings(f64::NAN, 0.0, 0.15, 1.0, &TargetSwings::default());
        assert!(undefined.contains("undefined (no contact forces)") && !undefined.contains("NaN"), "{undefined}");
    }

    /// A stage that never equilibrates is diagnosed by what its last state shows: a pack that
    /// never came to rest with a time step above the default points at `time.safety` (the
    /// tradeoff's 2× setting, 0.3, ended at a ratio of 0.9999 and was told to raise the servo
    /// gain); at the default step the servo and the step budget; no network, a unit slip.
    #[test]
    fn a_stage_that_never_settles_is_diagnosed_by_its_last_state() {
        let restless_large_step = advice_for(0.9999, 6.5, 0.3, 0.031);
        assert!(restless_large_step.contains("lower time.safety"), "{restless_large_step}");
        assert!(restless_large_step.contains("time.safety = 0.3 (default 0.15"), "{restless_large_step}");
        let restless_default_step = advice_for(0.9999, 6.5, 0.15, 0.031);
        assert!(!restless_default_step.contains("time.safety"), "{restless_default_step}");
        assert!(restless_default_step.contains("loading.servo_gain"), "{restless_default_step}");
        // settling, only slowly: not the time step
        let slow = advice_for(0.05, 6.5, 0.3, 0.0);
        assert!(slow.contains("keeps moving") && !slow.contains("time.safety"), "{slow}");
        let gas = advice_for(0.9999, 0.2, 0.3, 0.5);
        assert!(gas.contains("gas") && gas.contains("unit slip"), "{gas}");
        // a gas because the servo barely moves (found by fuzzing: servo_gain = 0.0005 was told
        // its target might be a unit slip)
        let m = StateMeasures { unbalanced_force_ratio: f64::NAN, coordination: 0.0, ..Default::default() };
        let limits = EquilibriumLimits {
            band: 0.01,
            unbalanced_force: 0.01,
            safety: 0.15,
            servo_gain: 5e-4,
            effective_gain: 5e-4,
            stage_sets: Default::default(),
        };
        let slow = not_equilibrated(
            1,
            &Stage::hydrostatic(1e6),
            2_000_000,
            &m,
            &limits,
            &unknown_pack(1.0),
            &TargetSwings::default(),
        )
        .to_string();
        assert!(slow.contains("loading.servo_gain = 0.0005") && slow.contains("raise it"), "{slow}");
        assert!(!slow.contains("unit slip"), "{slow}");
    }
}
