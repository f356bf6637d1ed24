//! The cemented-bond law: a bond carries the force its direct contact had when the cement set
//! (the preload) plus incremental forces and moments through the stiffnesses of the
//! Dvorkin–Yin contact laws (`contact-laws`: normal eqn 12, shear eqn 18, torsion B8,
//! bending), accumulated from the relative motion of the two grains.
//!
//! **The split with Hertz.** For precompacted grains the contact law's stiffness already
//! contains the direct-contact zone (the bonded punch of radius a) and the cement annulus, so
//! while a bond is intact the Hertz contact contributes only the force it carried when the
//! cement set, as a constant preload along the current normal; every increment goes through
//! the bond law. Adding Hertz's tangent stiffness on top would count the contact zone twice.
//! When the bond breaks the pair is an ordinary Hertz–Mindlin contact again, from its current
//! overlap (zero shear history) — unless its cement stays as confined, cracked cement
//! (`after_failure = "confined"`, [`Crack`]): then the bond law goes on in compression only,
//! with Coulomb friction on the crack and no moments, and the direct contact is still inside
//! its normal stiffness.
//!
//! **Increments** (over one step, `c_i = R_i − δ/2` the lever arms as for Hertz–Mindlin):
//! * normal: `ΔF_n = k_n (r_0 − r)` from the centre distance `r_0` when the cement set
//!   (compression positive): the sum of the increments `k_n (r_prev − r)` telescoped, so
//!   nothing is accumulated;
//! * shear: `ΔF_s = −k_s v_t dt`, `v_t` the tangential relative velocity of the contact point
//!   (translations, the affine field and `c_i ω_i + c_j ω_j`);
//! * twist: `ΔM_t = −k_t (ω_rel·n) dt` about `n` (kept as a scalar: the twisting moment lies
//!   along the normal and turns with it); bending: `ΔM_b = −k_b (ω_rel − (ω_rel·n) n) dt`.
//!
//! The stiffnesses are the `contact_stiffness` values of `cemdem contact` (two grains in
//! series: force per relative displacement, moment per relative rotation).
//!
//! **Objectivity.** The accumulated tangential vectors (shear force, bending moment, the
//! preload's shear) are kept as two components in a tangent frame that turns with the pair: a
//! unit quaternion (`BondState::frame`, its z axis the normal) carried each step by the minimal
//! rotation taking the previous normal to the current one, then by the rotation about the
//! current normal by the pair's mean spin `½(ω_i + ω_j)·n dt` — the rotation YADE applies to
//! its vectors, applied once to the frame instead (never re-projected and rescaled). A rigid
//! rotation of a loaded pair turns the frame and leaves every component, hence every
//! magnitude, unchanged to rounding.
//!
//! **Damping.** Viscous, normal and shear, from the material's restitution like the Hertz
//! contacts' (`γ = −2β √(k m*)`, not accumulated, not part of the loads the yield check sees).

use glam::{DQuat, DVec2, DVec3};
use serde::{Deserialize, Serialize};

/// The stiffnesses of a bond: normal and shear (N/m of relative displacement), twisting and
/// bending (N·m/rad of relative rotation) — the contact laws' `contact_stiffness`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BondStiffness {
    pub normal: f64,
    pub shear: f64,
    pub twisting: f64,
    pub bending: f64,
}

impl BondStiffness {
    pub fn as_array(&self) -> [f64; 4] {
        [self.normal, self.shear, self.twisting, self.bending]
    }

    /// From `[normal, shear, twisting, bending]` ([`as_array`](Self::as_array)'s order).
    pub fn from_array([normal, shear, twisting, bending]: [f64; 4]) -> Self {
        BondStiffness { normal, shear, twisting, bending }
    }
}

/// What a bond carries between steps, as seen from its owner grain `i`. (Its normal force
/// needs no state: [`normal_increment`].)
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BondState {
    /// the bond's tangent frame at the last step: the rotation from its own axes (x, y
    /// tangent, z the unit normal `(x_i − x_j)/r`) to the world's ([`frame_axes`])
    pub frame: DQuat,
    /// accumulated shear force increment on `i`, N, along the frame's x and y axes
    pub shear_force: DVec2,
    /// accumulated twisting moment on `i` about the normal: the moment is
    /// `twisting_moment · normal`, N·m (a scalar: it stays along the normal as the pair turns)
    pub twisting_moment: f64,
    /// accumulated bending moment on `i`, N·m, along the frame's x and y axes
    pub bending_moment: DVec2,
}

impl BondState {
    /// At rest with the normal `n` (unit).
    pub fn at_rest(n: DVec3) -> Self {
        BondState { frame: frame_for_normal(n), ..Default::default() }
    }

    /// The state as seen from the other grain: the frame turned by π about its x axis (an
    /// exact permutation of the quaternion's components; its normal and y axis negated, to
    /// rounding), so that every vector is negated ([`flip_tangent`]).
    pub fn flipped(&self) -> Self {
        let q = self.frame;
        BondState {
            // q ⊗ (1, 0, 0; 0): a permutation with signs, exact
            frame: DQuat::from_xyzw(q.w, q.z, -q.y, -q.x),
            shear_force: flip_tangent(self.shear_force),
            // the moment vector is negated with the normal it lies along: the scalar is kept
            twisting_moment: self.twisting_moment,
            bending_moment: flip_tangent(self.bending_moment),
        }
    }

    /// The unit normal `(x_i − x_j)/r` at the last step.
    #[inline(always)]
    pub fn normal(&self) -> DVec3 {
        frame_axes(self.frame)[2]
    }

    /// A tangent vector given along the frame's x and y axes, in world coordinates.
    pub fn to_world(&self, v: DVec2) -> DVec3 {
        let [t1, t2, _] = frame_axes(self.frame);
        t1 * v.x + t2 * v.y
    }

    /// A world vector's components along the frame's tangent axes (its normal part dropped).
    pub fn to_frame(&self, v: DVec3) -> DVec2 {
        let [t1, t2, _] = frame_axes(self.frame);
        DVec2::new(v.dot(t1), v.dot(t2))
    }
}

/// The components of a tangent vector in the flipped frame ([`BondState::flipped`]) of its
/// negation: `(−x, y)`.
#[inline(always)]
pub fn flip_tangent(v: DVec2) -> DVec2 {
    DVec2::new(-v.x, v.y)
}

// The law's arithmetic is written with fused multiply–adds (`f64::mul_add`: `a·b + c` rounded
// once, IEEE 754 `fusedMultiplyAdd`, so the same bits on every machine, vector lanes or not —
// the SIMD lanes and the scalar law agree bit for bit): ≈ 25 fewer instructions a bond than
// separate products and sums (cachegrind, `docs/bond-cost-log.md`), and a rounding fewer in each.

/// `a b + c`, rounded once.
#[inline(always)]
fn fma(a: f64, b: f64, c: f64) -> f64 {
    a.mul_add(b, c)
}

/// `a·b`.
#[inline(always)]
fn dot(a: DVec3, b: DVec3) -> f64 {
    fma(a.x, b.x, fma(a.y, b.y, a.z * b.z))
}

/// `s v + w`.
#[inline(always)]
fn scaled_plus(s: f64, v: DVec3, w: DVec3) -> DVec3 {
    DVec3::new(fma(s, v.x, w.x), fma(s, v.y, w.y), fma(s, v.z, w.z))
}

/// `s v + w` in the tangent plane.
#[inline(always)]
fn scaled_plus_2(s: f64, v: DVec2, w: DVec2) -> DVec2 {
    DVec2::new(fma(s, v.x, w.x), fma(s, v.y, w.y))
}

/// `|v|`.
#[inline(always)]
fn length_2(v: DVec2) -> f64 {
    length_squared_2(v).sqrt()
}

/// `|v|²` (whose square root is the length the law reports, bit for bit).
#[inline(always)]
pub fn length_squared_2(v: DVec2) -> f64 {
    fma(v.x, v.x, v.y * v.y)
}

/// An upper bound on `|v|` without a square root: the octagon norm `max(|x|, |y|, (|x| +
/// |y|)/√2)`, which is at least `|v| cos(π/8)`, times 1.0824 (> 1/cos(π/8) = 1.082392…, the
/// margin far above rounding). At most 8.3% above `|v|`.
#[inline(always)]
pub fn length_bound_2(v: DVec2) -> f64 {
    let (x, y) = (v.x.abs(), v.y.abs());
    // plain selects rather than `f64::max` (whose NaN rule costs two more instructions a
    // lane): a NaN component gives a NaN or the other bound, as `max` would
    let larger = |a: f64, b: f64| if a > b { a } else { b };
    1.0824 * larger(larger(x, y), (x + y) * std::f64::consts::FRAC_1_SQRT_2)
}

/// `a ⊗ b` (first `b`, then `a`).
#[inline(always)]
fn quat_mul(a: DQuat, b: DQuat) -> DQuat {
    DQuat::from_xyzw(
        fma(a.w, b.x, fma(a.x, b.w, fma(a.y, b.z, -(a.z * b.y)))),
        fma(a.w, b.y, fma(-a.x, b.z, fma(a.y, b.w, a.z * b.x))),
        fma(a.w, b.z, fma(a.x, b.y, fma(-a.y, b.x, a.z * b.w))),
        fma(a.w, b.w, -fma(a.x, b.x, fma(a.y, b.y, a.z * b.z))),
    )
}

/// The frame's axes in world coordinates: the columns of the rotation matrix of the unit
/// quaternion `q` — two tangent axes, then the normal.
#[inline(always)]
pub fn frame_axes(q: DQuat) -> [DVec3; 3] {
    let (x, y, z, w) = (q.x, q.y, q.z, q.w);
    let one_minus_twice = |a: f64, b: f64| fma(-2.0, fma(a, a, b * b), 1.0);
    let twice = |a: f64, b: f64, c: f64, d: f64| 2.0 * fma(a, b, c * d);
    [
        DVec3::new(one_minus_twice(y, z), twice(x, y, w, z), twice(x, z, -w, y)),
        DVec3::new(twice(x, y, -w, z), one_minus_twice(x, z), twice(y, z, w, x)),
        DVec3::new(twice(x, z, w, y), twice(y, z, -w, x), one_minus_twice(x, y)),
    ]
}

/// The minimal rotation taking the unit vector `a` to `b` as the quaternion
/// `(a × b, 1 + a·b)`, of norm `√(2(1 + a·b))` (ill-conditioned only for `b ≈ −a`).
#[inline(always)]
fn minimal_rotation_unnormalised(a: DVec3, b: DVec3) -> DQuat {
    let axis = a.cross(b); // not fused: a × a is exactly 0, a × b exactly −b × a
    DQuat::from_xyzw(axis.x, axis.y, axis.z, 1.0 + dot(a, b))
}

/// `|q|²`.
#[inline(always)]
fn norm_squared(q: DQuat) -> f64 {
    fma(q.x, q.x, fma(q.y, q.y, fma(q.z, q.z, q.w * q.w)))
}

/// `q / |q|`.
#[inline(always)]
fn normalised(q: DQuat) -> DQuat {
    normalised_by(q, 1.0 / norm_squared(q))
}

/// `q / |q|` given `1/|q|²` (a square root, no division).
#[inline(always)]
fn normalised_by(q: DQuat, inverse_norm_squared: f64) -> DQuat {
    let inv = inverse_norm_squared.sqrt();
    DQuat::from_xyzw(q.x * inv, q.y * inv, q.z * inv, q.w * inv)
}

/// The two tangent axes of the frame of a quaternion `q` of any norm, given `1/|q|²`: the
/// first two columns of its rotation matrix in homogeneous form (`(w² + x² − y² − z², 2(xy +
/// wz), 2(xz − wy)) / |q|²`, …), so with no square root (and the caller's one division).
#[inline(always)]
pub fn tangent_axes(q: DQuat, inverse_norm_squared: f64) -> [DVec3; 2] {
    let (x, y, z, w) = (q.x, q.y, q.z, q.w);
    let inv = inverse_norm_squared;
    let twice = 2.0 * inv;
    let (ww, xx, yy, zz) = (w * w, x * x, y * y, z * z);
    [
        DVec3::new((ww + xx - (yy + zz)) * inv, twice * fma(x, y, w * z), twice * fma(x, z, -(w * y))),
        DVec3::new(twice * fma(x, y, -(w * z)), (ww + yy - (xx + zz)) * inv, twice * fma(y, z, w * x)),
    ]
}

/// The unit quaternion of the minimal rotation taking the unit vector `a` to `b`.
#[inline(always)]
fn minimal_rotation(a: DVec3, b: DVec3) -> DQuat {
    normalised(minimal_rotation_unnormalised(a, b))
}

/// A tangent frame whose normal is the unit vector `n`: the minimal rotation from z (from −z,
/// after a half turn about x, when `n` points down, so that it stays well conditioned).
pub fn frame_for_normal(n: DVec3) -> DQuat {
    if n.z > -0.5 {
        minimal_rotation(DVec3::Z, n)
    } else {
        quat_mul(minimal_rotation(-DVec3::Z, n), DQuat::from_xyzw(1.0, 0.0, 0.0, 0.0))
    }
}

/// A bond whose cement yielded and stays as confined, cracked cement
/// ([`crate::bonds::AfterFailure::Confined`]): `cracked` selects the cracked law, `friction`
/// is the crack's Coulomb coefficient.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Crack {
    pub cracked: bool,
    pub friction: f64,
}

impl Crack {
    pub const INTACT: Crack = Crack { cracked: false, friction: 0.0 };
}

/// What a bond keeps from its formation: its stiffnesses, the direct contact's normal force
/// when the cement set (the preload, N) and its tangential force on `i` then (N, along the
/// bond frame's tangent axes, so constant: it turns with the pair), the centre distance then
/// (`r_0`, m), its viscous damping `(γ_n, γ_s)` (kg/s) and whether its cement cracked.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BondConstants {
    pub stiffness: BondStiffness,
    pub preload: f64,
    pub preload_shear: DVec2,
    pub formed_distance: f64,
    pub damping: [f64; 2],
    pub crack: Crack,
}

/// The normal force the bond's cement carries at centre distance `r`: `k_n (r_0 − r)`, N
/// (compression positive; the increments `k_n (r_prev − r)` of every step since cementation,
/// summed).
#[inline(always)]
pub fn normal_increment(k_normal: f64, formed_distance: f64, r: f64) -> f64 {
    k_normal * (formed_distance - r)
}

/// What the law needs of the pair this step.
#[derive(Clone, Copy, Debug)]
pub struct BondInput {
    /// `x_i − x_j` (minimum image), m
    pub d: DVec3,
    /// `v_i − v_j` including the affine field across the separation, m/s
    pub v_rel: DVec3,
    pub omega_i: DVec3,
    pub omega_j: DVec3,
    pub r_i: f64,
    pub r_j: f64,
}

/// The bond's contribution to the two grains, and the loads its cement carries.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BondOutput {
    pub force_on_i: DVec3,
    pub torque_on_i: DVec3,
    pub torque_on_j: DVec3,
    /// total normal force (preload + increment + damping), N, compression positive
    pub normal_force: f64,
    /// lever arm of grain i, `R_i − δ/2`, m
    pub c_i: f64,
    /// the cement's loads: normal increment (compression positive), |shear|, |twist|, |bending|
    pub loads: [f64; 4],
    /// the shear force increment and the bending moment along the frame's tangent axes (N,
    /// N·m): `loads[1]` and `loads[3]` are their lengths
    pub shear_load: DVec2,
    pub bending_load: DVec2,
}

/// The rotation carrying a bond's tangent frame from the normal `n_old` to `n_new` (the
/// minimal rotation), then about `n_new` by `spin` radians, built once per bond and step and
/// applied to its frame. Both parts are kept unnormalised (the minimal rotation's
/// `(n_old × n_new, 1 + n_old·n_new)`, the spin's half-angle sine and cosine or any common
/// multiple of them): [`carry`] gives the rotated frame with its squared norm, and the law
/// takes the tangent axes from it with one division and normalises the stored frame off its
/// critical path
/// ([`tangent_axes`]; `normalised`).
///
/// The spin turns the frame about its own normal after the minimal rotation: `spin(n_new) ⊗
/// m ⊗ f = m ⊗ f ⊗ spin(z)`, because `m ⊗ f` takes the frame's z axis to `n_new`; the
/// right-hand form is a product with `(0, 0, sin, cos)`, half a general one.
///
/// [`carry`]: Self::carry
#[derive(Clone, Copy, Debug)]
pub struct PairRotation {
    n_new: DVec3,
    minimal: DQuat,
    /// the spin's half-angle sine and cosine up to a common factor (`tan h` and 1 for a small
    /// spin): the spin quaternion `(n sin_half, cos_half)` is normalised where it is used
    sin_half: f64,
    cos_half: f64,
}

/// Below this angle (rad) the spin's rotation is built from the tangent of its half angle as a
/// polynomial ([`PairRotation::small`]; it turns the frame by the spin to within 1e-17 rad).
pub const SMALL_SPIN: f64 = 1e-3;

impl PairRotation {
    #[inline(always)]
    pub fn new(n_old: DVec3, n_new: DVec3, spin: f64) -> Self {
        if Self::is_small(spin) {
            return Self::small(n_old, n_new, spin);
        }
        let (sin, cos) = (0.5 * spin).sin_cos();
        Self::compose(n_old, n_new, sin, cos)
    }

    /// Whether `spin` is small enough for [`small`](Self::small).
    #[inline(always)]
    pub fn is_small(spin: f64) -> bool {
        spin.abs() < SMALL_SPIN
    }

    /// The rotation for a small spin (`|spin| <` [`SMALL_SPIN`]), no branch: the unnormalised
    /// quaternion `(0, 0, tan(h), 1)`, `h = spin/2`, in the frame (norm `1/cos h`, carried by
    /// [`carry`](Self::carry)) — the spin's own rotation with the tangent as a polynomial: no
    /// sine, no cosine, and two of the four products of the spin's quaternion drop out.
    #[inline(always)]
    pub fn small(n_old: DVec3, n_new: DVec3, spin: f64) -> Self {
        // tan(h) = h (1 + h²/3 + 2h⁴/15 + …), h = spin/2: the term left out turns the frame by
        // 4h⁵/15 < 1e-17 rad at |h| < 5e-4, below the frame's rounding
        let h = 0.5 * spin;
        Self::compose(n_old, n_new, h * fma(h * h, 1.0 / 3.0, 1.0), 1.0)
    }

    #[inline(always)]
    fn compose(n_old: DVec3, n_new: DVec3, sin_half: f64, cos_half: f64) -> Self {
        PairRotation { n_new, minimal: minimal_rotation_unnormalised(n_old, n_new), sin_half, cos_half }
    }

    /// The vector `v` rotated.
    pub fn apply(&self, v: DVec3) -> DVec3 {
        let n_new = self.n_new;
        let spin =
            DQuat::from_xyzw(n_new.x * self.sin_half, n_new.y * self.sin_half, n_new.z * self.sin_half, self.cos_half);
        let q = normalised(quat_mul(spin, self.minimal));
        let u = DVec3::new(q.x, q.y, q.z);
        let uv = u.cross(v);
        v + 2.0 * (q.w * uv + u.cross(uv))
    }

    /// The frame `frame` rotated, unnormalised (its norm is the rotation's own, ≈ 2), with its
    /// squared norm as the product of the factors' (the norm is multiplicative: equal to the
    /// product's own to rounding, and known before the product is, which takes a sum of
    /// squares off the law's critical path; the stored frame is normalised with it every
    /// step, so its norm stays 1 to a few ulp without drifting). The minimal rotation's
    /// squared norm is `|n_old × n_new|² + (1 + n_old·n_new)² = 2(1 + n_old·n_new)`, twice its
    /// `w`, for unit normals: one product, ready as soon as `w` is (the normals' own rounding
    /// leaves the frame's norm off 1 by a few ulp, which the next step's `|frame|²` measures,
    /// so it does not accumulate — tested over 200 000 tumbling steps).
    #[inline(always)]
    pub fn carry(&self, frame: DQuat) -> (DQuat, f64) {
        let p = quat_mul(self.minimal, frame);
        let (s, c) = (self.sin_half, self.cos_half);
        // p ⊗ (0, 0, s, c)
        let q = DQuat::from_xyzw(
            fma(p.x, c, p.y * s),
            fma(p.y, c, -(p.x * s)),
            fma(p.z, c, p.w * s),
            fma(p.w, c, -(p.z * s)),
        );
        (q, (2.0 * self.minimal.w) * norm_squared(frame) * fma(s, s, c * c))
    }
}

/// `v` carried from the tangent frame of `n_old` to that of `n_new`, then turned about
/// `n_new` by `spin` radians ([`PairRotation`]).
pub fn rotate_with_pair(v: DVec3, n_old: DVec3, n_new: DVec3, spin: f64) -> DVec3 {
    PairRotation::new(n_old, n_new, spin).apply(v)
}

/// One bond, one force call. With `advance` the state moves on by `dt`; without (set-up or
/// re-computed force calls) it is left as it was and the force is that of the current geometry
/// with the stored increments.
#[inline]
pub fn bond_force(state: &mut BondState, c: &BondConstants, input: &BondInput, dt: f64, advance: bool) -> BondOutput {
    if advance {
        bond_force_with::<true, true>(state, c, input, dt, PairRotation::new)
    } else {
        bond_force_with::<false, true>(state, c, input, dt, PairRotation::new)
    }
}

/// A bound on the square of the pair's mean spin angle about its normal over `dt` (rad²):
/// `(½ |ω_i + ω_j| dt)²`, at least the square of the spin [`bond_force_with`] computes, by
/// Cauchy–Schwarz. No square root, no division: the engine screens a batch with it.
#[inline(always)]
pub fn spin_bound_squared(input: &BondInput, dt: f64) -> f64 {
    let h = 0.5 * dt;
    (input.omega_i + input.omega_j).length_squared() * (h * h)
}

/// [`bond_force`] with the frame rotation built by `rotation` (the engine's SIMD lanes use
/// [`PairRotation::small`], branch-free, on batches whose spins are all small; both give the
/// same bits there), and without the cracked law unless `CRACKS` (for batches of intact bonds;
/// the same bits). Written without branches so that it vectorises.
///
/// A cracked bond (`crack.cracked`) keeps the normal law in compression only: its elastic
/// normal force is `max(0, P + ΔF_n)` — the increment still telescopes from the distance, so
/// the pair opens where the force reaches zero and closes there again — with no damping while
/// open; its shear spring (the preload's shear folded in when it cracked) is capped by
/// Coulomb, `|F_s| ≤ μ F_n`, the excess slipping (the stored spring rescaled, as in
/// Mindlin's sliding); it carries no moments. While open its lever arm is reported as 0 (not
/// touching: it is no contact).
#[inline(always)]
pub fn bond_force_with<const ADVANCE: bool, const CRACKS: bool>(
    state: &mut BondState,
    c: &BondConstants,
    input: &BondInput,
    dt: f64,
    rotation: impl Fn(DVec3, DVec3, f64) -> PairRotation,
) -> BondOutput {
    bond_force_at::<ADVANCE, CRACKS>(state, c, input, centre_distance(input.d), dt, rotation)
}

/// The centre distance `r = |d|` and its inverse (a square root then a division: the head of
/// the law's dependency chain, which the engine's vector loop computes for a whole batch
/// first, so that the lanes' chains overlap).
#[inline(always)]
pub fn centre_distance(d: DVec3) -> (f64, f64) {
    let r = dot(d, d).sqrt();
    (r, 1.0 / r)
}

/// [`bond_force_with`] given the pair's [`centre_distance`] `(r, 1/r)`.
#[inline(always)]
pub fn bond_force_at<const ADVANCE: bool, const CRACKS: bool>(
    state: &mut BondState,
    c: &BondConstants,
    input: &BondInput,
    (r, inv_r): (f64, f64),
    dt: f64,
    rotation: impl Fn(DVec3, DVec3, f64) -> PairRotation,
) -> BondOutput {
    let (k, preload, damping) = (&c.stiffness, c.preload, c.damping);
    // without `CRACKS` the caller guarantees an intact bond: the cracked law folds away
    debug_assert!(CRACKS || !c.crack.cracked);
    let crack = Crack { cracked: CRACKS && c.crack.cracked, friction: c.crack.friction };
    let n = input.d * inv_r;
    let spin = 0.5 * dot(input.omega_i + input.omega_j, input.d) * inv_r * dt;
    let (turned, turned_norm_squared) = rotation(state.normal(), n, spin).carry(state.frame);
    // one division for both the tangent axes and the stored frame's normalisation
    let turned_inverse_norm_squared = 1.0 / turned_norm_squared;
    let [t1, t2] = tangent_axes(turned, turned_inverse_norm_squared);
    // components along the tangent axes (the normal part drops out: the frame's normal is `n`)
    let to_frame = |v: DVec3| DVec2::new(dot(v, t1), dot(v, t2));
    let to_world = |v: DVec2| scaled_plus(v.x, t1, v.y * t2);
    let mut shear = state.shear_force;
    let mut twist = state.twisting_moment;
    let mut bending = state.bending_moment;
    let delta = input.r_i + input.r_j - r;
    let (c_i, c_j) = (input.r_i - 0.5 * delta, input.r_j - 0.5 * delta);
    let v_c = input.v_rel - scaled_plus(c_i, input.omega_i, c_j * input.omega_j).cross(n);
    let v_n = dot(v_c, n);
    let v_t = scaled_plus(-v_n, n, v_c);
    let normal_increment = normal_increment(k.normal, c.formed_distance, r);
    // the cracked law: compression only, Coulomb-capped shear, no moments (selects, no branches)
    let elastic_normal = preload + normal_increment;
    let open = crack.cracked && elastic_normal <= 0.0;
    let elastic_normal = if crack.cracked { elastic_normal.max(0.0) } else { elastic_normal };
    let keep_moments = if crack.cracked { 0.0 } else { 1.0 };
    let damping = if open { [0.0, 0.0] } else { damping };
    let f_n = fma(-damping[0], v_n, elastic_normal);
    if ADVANCE {
        // the tangential motion's components (`to_frame` of `v_t` is that of `v_c`)
        shear = scaled_plus_2(-(k.shear * dt), to_frame(v_c), shear);
        let w = input.omega_i - input.omega_j;
        twist = fma(-(k.twisting * dt), dot(w, n), twist);
        bending = scaled_plus_2(-(k.bending * dt), to_frame(w), bending);
        twist *= keep_moments;
        bending *= keep_moments;
    }
    // Coulomb on the crack, as the engine's Hertz–Mindlin (LIGGGHTS): the elastic part tested
    // against μ|F_n|; sliding, the spring is scaled onto the cone and carries no damping
    let cap = crack.friction * f_n.abs();
    let length = length_2(shear);
    let sliding = crack.cracked && length > cap;
    let shear_sliding = shear * if length > 0.0 { cap / length } else { 0.0 };
    if ADVANCE {
        let stored = if sliding { shear_sliding } else { shear };
        // the stored frame normalised (the rotation's own norm, and rounding, which would
        // otherwise accumulate): off the force's critical path
        let frame = normalised_by(turned, turned_inverse_norm_squared);
        *state = BondState { frame, shear_force: stored, twisting_moment: twist, bending_moment: bending };
    }
    let f_t = if sliding {
        to_world(c.preload_shear + shear_sliding)
    } else {
        scaled_plus(-damping[1], v_t, to_world(c.preload_shear + shear))
    };
    let arm = n.cross(f_t);
    let moment = scaled_plus(twist, n, to_world(bending)) * keep_moments;
    BondOutput {
        force_on_i: scaled_plus(f_n, n, f_t),
        torque_on_i: scaled_plus(-c_i, arm, moment),
        torque_on_j: scaled_plus(-c_j, arm, -moment),
        normal_force: f_n,
        c_i: if open { 0.0 } else { c_i },
        loads: [normal_increment, length, twist.abs(), length_2(bending)],
        shear_load: shear,
        bending_load: bending,
    }
}

/// Elastic energy of a bond at centre distance `r` (J): its springs `F²/2k` per mode, plus the
/// work of the constant preload `P (r_0 − r)` (the Hertz energy stored at cementation is the
/// caller's constant).
///
/// A cracked bond stores `max(0, P + ΔF_n)²/2k_n − P²/2k_n` in its normal spring (equal to the
/// intact `ΔF_n²/2k_n + P(r_0 − r)` while in compression, so cracking changes no energy) and
/// `F_s²/2k_s` in its shear spring.
pub fn bond_energy(state: &BondState, c: &BondConstants, r: f64) -> f64 {
    let (k, preload) = (&c.stiffness, c.preload);
    let spring = |f: f64, k: f64| if k > 0.0 { 0.5 * f * f / k } else { 0.0 };
    let normal = normal_increment(k.normal, c.formed_distance, r);
    if c.crack.cracked {
        return spring((preload + normal).max(0.0), k.normal) - spring(preload, k.normal)
            + spring(state.shear_force.length(), k.shear);
    }
    spring(normal, k.normal)
        + spring(state.shear_force.length(), k.shear)
        + spring(state.twisting_moment.abs(), k.twisting)
        + spring(state.bending_moment.length(), k.bending)
        + preload * (c.formed_distance - r)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stiff() -> BondStiffness {
        BondStiffness { normal: 2e6, shear: 1e6, twisting: 1e-3, bending: 2e-3 }
    }

    fn at_rest(d: DVec3) -> BondState {
        BondState::at_rest(d.normalize())
    }

    fn constants(d: DVec3, preload: f64) -> BondConstants {
        BondConstants { stiffness: stiff(), preload, formed_distance: d.length(), ..Default::default() }
    }

    fn input(d: DVec3) -> BondInput {
        BondInput { d, v_rel: DVec3::ZERO, omega_i: DVec3::ZERO, omega_j: DVec3::ZERO, r_i: 1e-4, r_j: 1e-4 }
    }

    /// Pulling the grains apart by u gives −k_n u: the bond works in tension.
    #[test]
    fn normal_force_is_the_stiffness_times_the_approach() {
        let d0 = DVec3::new(1.99e-4, 0.0, 0.0);
        let mut s = at_rest(d0);
        let o = bond_force(&mut s, &constants(d0, 0.3), &input(d0 + DVec3::new(1e-9, 0.0, 0.0)), 1e-8, true);
        assert!((o.normal_force - (0.3 - 2e6 * 1e-9)).abs() < 1e-12);
        assert!((o.force_on_i.x - o.normal_force).abs() < 1e-15);
        assert!((o.loads[0] + 2e6 * 1e-9).abs() < 1e-12);
    }

    /// A tangential relative velocity v for dt gives F_s = −k_s v dt on i; relative spin
    /// about the normal gives a twisting moment, about an in-plane axis a bending moment.
    #[test]
    fn shear_twist_and_bending_increments_are_the_stiffness_times_the_motion() {
        let d = DVec3::new(2e-4, 0.0, 0.0);
        let mut s = at_rest(d);
        let mut i = input(d);
        i.v_rel = DVec3::new(0.0, 1e-3, 0.0);
        i.omega_i = DVec3::new(10.0, 0.0, 20.0);
        let dt = 1e-8;
        let o = bond_force(&mut s, &constants(d, 0.0), &i, dt, true);
        // the contact point also moves by −c_i ω_i × n: (20 ẑ × x̂) c_i = 20 c_i ŷ
        let v_t = 1e-3 - 20.0 * 1e-4;
        let (shear, bending) = (s.to_world(s.shear_force), s.to_world(s.bending_moment));
        assert!((shear - DVec3::new(0.0, -1e6 * v_t * dt, 0.0)).length() < 1e-18, "{shear}");
        assert!((s.twisting_moment + 1e-3 * 10.0 * dt).abs() < 1e-22);
        assert!((bending - DVec3::new(0.0, 0.0, -2e-3 * 20.0 * dt)).length() < 1e-22, "{bending}");
        let moment = s.twisting_moment * s.normal() + bending;
        assert!((o.torque_on_i - o.torque_on_j - 2.0 * moment).length() < 1e-20);
    }

    /// Carrying a tangent vector by the minimal rotation keeps it tangent and its length.
    #[test]
    fn the_pair_rotation_keeps_vectors_tangent_and_their_length() {
        let a = DVec3::new(1.0, 0.2, -0.3).normalize();
        let b = DVec3::new(0.7, 0.6, 0.1).normalize();
        let v = DVec3::new(0.3, -1.0, 0.0);
        let v = v - v.dot(a) * a;
        for spin in [0.4, 2e-4, 0.0] {
            let w = rotate_with_pair(v, a, b, spin);
            assert!(w.dot(b).abs() < 1e-15);
            assert!((w.length() - v.length()).abs() < 1e-15);
        }
        assert_eq!(rotate_with_pair(v, a, a, 0.0), v);
        // a small spin (the tangent of its half angle a polynomial, error < 1e-17 rad) and a
        // large one (sine and cosine) turn by the spin itself: what is left is rounding (a few
        // ulp of the vector; measured 1.6e-16 on a vector of length 1.05)
        let turned_by = |v1: DVec3, angle: f64| {
            let (s, c) = angle.sin_cos();
            v1 * c + b.cross(v1) * s + b * (b.dot(v1) * (1.0 - c))
        };
        let v1 = rotate_with_pair(v, a, b, 0.0);
        for spin in [9.99e-4, 5e-4, -9e-4, 1e-7, 0.4] {
            let w = rotate_with_pair(v, a, b, spin);
            assert!((w - turned_by(v1, spin)).length() < 4.0 * f64::EPSILON * v.length(), "{spin}");
        }
    }

    /// A bond carried through 200 000 steps of tumbling (the pair turning and spinning by up to
    /// 5e-4 rad a step) keeps a unit frame whose normal is the pair's: the frame is normalised
    /// each step by the product of its factors' norms (not its own), which must not let the
    /// norm drift; and its tangent axes, taken from the unnormalised turn, stay orthonormal.
    #[test]
    fn a_tumbling_bond_keeps_a_unit_frame_around_its_normal() {
        let mut d = DVec3::new(2e-4, 0.0, 0.0);
        let mut s = at_rest(d);
        let c = constants(d, 0.0);
        let dt = 1e-8;
        let mut worst: f64 = 0.0;
        for step in 0..200_000 {
            let t = step as f64 * 1e-3;
            // turn d by ≈ 3e-4 rad about a wandering axis, spin the pair about its normal
            let axis = DVec3::new(t.sin(), (1.3 * t).cos(), 0.5).normalize();
            d = DQuat::from_axis_angle(axis, 3e-4).mul_vec3(d);
            let mut i = input(d);
            i.omega_i = d.normalize() * (5e-4 / dt) * (0.7 * t).sin();
            i.omega_j = i.omega_i;
            bond_force(&mut s, &c, &i, dt, true);
            let n = d.normalize();
            let (turned, norm_squared) = PairRotation::new(s.normal(), n, 0.0).carry(s.frame);
            let [t1, t2] = tangent_axes(turned, 1.0 / norm_squared);
            worst = worst
                .max((s.frame.length() - 1.0).abs())
                .max((s.normal() - n).length())
                .max((t1.length() - 1.0).abs())
                .max((t2.length() - 1.0).abs())
                .max(t1.dot(t2).abs())
                .max(t1.dot(n).abs());
        }
        assert!(worst < 1e-14, "{worst}");
    }

    /// The octagon bound on a tangent vector's length is never below the length and at most
    /// 8.3% above it, in every direction and at every scale: tightest π/8 off the axes and
    /// diagonals (where the octagon norm is `cos(π/8)` of the length), loosest on them.
    #[test]
    fn the_octagon_bound_is_within_8_3_percent_above_the_length() {
        let (mut low, mut high): (f64, f64) = (f64::INFINITY, 0.0);
        for k in 0..=3200 {
            let angle = k as f64 * std::f64::consts::TAU / 3200.0;
            for scale in [1e-30, 1.0, 3e7] {
                let v = DVec2::new(angle.cos(), angle.sin()) * scale;
                let ratio = length_bound_2(v) / v.length();
                (low, high) = (low.min(ratio), high.max(ratio));
            }
        }
        assert!(low >= 1.0, "{low}");
        assert!(high <= 1.083, "{high}");
        // tight at π/8 (the margin over 1/cos(π/8) is 8e-6), 1.0824 on the axes
        assert!(low < 1.0001, "{low}");
        assert!(high > 1.0823, "{high}");
        assert_eq!(length_bound_2(DVec2::ZERO), 0.0);
    }

    /// A frame made for a normal has that normal and orthonormal axes, whichever way it
    /// points (down included, where the minimal rotation from z degenerates).
    #[test]
    fn a_frame_for_a_normal_is_orthonormal_around_it() {
        for n in [DVec3::Z, -DVec3::Z, DVec3::X, DVec3::new(1e-9, 0.0, -1.0), DVec3::new(0.3, -0.8, -0.45)] {
            let n = n.normalize();
            let [t1, t2, z] = frame_axes(frame_for_normal(n));
            assert!((z - n).length() < 1e-15, "{n}: {z}");
            for (a, b) in [(t1, t2), (t1, z), (t2, z)] {
                assert!(a.dot(b).abs() < 1e-15);
            }
            assert!((t1.length() - 1.0).abs() < 1e-15 && (t2.length() - 1.0).abs() < 1e-15);
            assert!((t1.cross(t2) - z).length() < 1e-15, "right-handed");
        }
    }

    /// Seen from the other grain every vector of a state is negated (the frame turned by π
    /// exactly, its axes then negated to rounding), and flipping twice gives the components
    /// and the axes back exactly.
    #[test]
    fn a_flipped_state_negates_every_vector() {
        let s = BondState {
            frame: frame_for_normal(DVec3::new(0.2, 0.5, -0.6).normalize()),
            shear_force: DVec2::new(0.3, -1.2),
            twisting_moment: 2e-3,
            bending_moment: DVec2::new(-4e-4, 7e-4),
        };
        let f = s.flipped();
        let close = |a: DVec3, b: DVec3| (a - b).length() <= 4.0 * f64::EPSILON * b.length();
        assert!(close(f.normal(), -s.normal()));
        assert!(close(f.to_world(f.shear_force), -s.to_world(s.shear_force)));
        assert!(close(f.to_world(f.bending_moment), -s.to_world(s.bending_moment)));
        assert!(close(f.twisting_moment * f.normal(), -(s.twisting_moment * s.normal())));
        let back = f.flipped();
        assert_eq!((back.shear_force, back.bending_moment), (s.shear_force, s.bending_moment));
        assert_eq!(back.frame.to_array().map(|x| x.abs()), s.frame.to_array().map(|x| x.abs()));
        assert_eq!(frame_axes(back.frame), frame_axes(s.frame));
    }
}
