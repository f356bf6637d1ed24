//! Rigid walls from parry3d shapes (planes, boxes, cylinders, triangle meshes) for container
//! scenes. The sphere–sphere narrow phase stays hand-written; parry3d answers sphere–wall
//! contact queries. A wall acts on a sphere with the same Hertz–Mindlin law as a grain of
//! infinite radius and mass (`R* = R_i`, `m* = m_i`), with its own shear history per sphere.

use crate::contact::{damping, HertzMindlin, PairConstants, PairInput};
use glam::DVec3;
use parry3d_f64::math::Pose;
use parry3d_f64::query;
use parry3d_f64::shape::{Ball, HalfSpace, SharedShape, TriMesh};

/// One static wall.
#[derive(Clone)]
pub struct Wall {
    pub shape: SharedShape,
    pub pose: Pose,
}

impl std::fmt::Debug for Wall {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Wall({:?} at {:?})", self.shape.shape_type(), self.pose.translation)
    }
}

impl Wall {
    /// The half-space `{x : (x − point)·normal ≤ 0}` is solid; spheres live on the `normal` side.
    pub fn plane(point: DVec3, normal: DVec3) -> Self {
        let n = normal.normalize();
        Wall { shape: SharedShape::new(HalfSpace::new(n)), pose: Pose::from_translation(point) }
    }

    /// The six inward-facing planes of an axis-aligned box container `[lo, hi]`.
    pub fn box_container(lo: DVec3, hi: DVec3) -> Vec<Self> {
        vec![
            Wall::plane(lo, DVec3::X),
            Wall::plane(lo, DVec3::Y),
            Wall::plane(lo, DVec3::Z),
            Wall::plane(hi, -DVec3::X),
            Wall::plane(hi, -DVec3::Y),
            Wall::plane(hi, -DVec3::Z),
        ]
    }

    /// A triangle mesh wall (vertices in m, triangles as vertex indices). Triangles act from
    /// both sides, so an open surface (a funnel, a silo's lateral wall) works as a container;
    /// a sphere touching several triangles feels the deepest contact only, so facets should
    /// be small against the grains where the surface curves.
    pub fn mesh(vertices: Vec<DVec3>, triangles: Vec<[u32; 3]>) -> Result<Self, String> {
        let n = vertices.len();
        if let Some(t) = triangles.iter().find(|t| t.iter().any(|&v| v as usize >= n)) {
            return Err(format!("triangle {t:?} names a vertex beyond the {n} given"));
        }
        let mesh = TriMesh::new(vertices, triangles).map_err(|e| format!("invalid triangle mesh: {e:?}"))?;
        Ok(Wall { shape: SharedShape::new(mesh), pose: Pose::IDENTITY })
    }

    /// A cylindrical container about the z axis: the lateral surface of radius `radius` from
    /// `bottom_center` up by `height`, as `segments` flat facets, plus the bottom disc. The
    /// facets' inscribed radius is `radius · cos(π / segments)`.
    pub fn cylinder_container(bottom_center: DVec3, radius: f64, height: f64, segments: u32) -> Result<Self, String> {
        if segments < 3 || !(radius > 0.0 && height > 0.0) {
            return Err(format!(
                "cylinder container: radius {radius} and height {height} must be > 0, segments {segments} ≥ 3"
            ));
        }
        let mut vertices = Vec::with_capacity(2 * segments as usize + 1);
        for k in 0..segments {
            let phi = std::f64::consts::TAU * f64::from(k) / f64::from(segments);
            let rim = bottom_center + radius * DVec3::new(phi.cos(), phi.sin(), 0.0);
            vertices.push(rim);
            vertices.push(rim + DVec3::new(0.0, 0.0, height));
        }
        vertices.push(bottom_center);
        let center = 2 * segments;
        let mut triangles = Vec::with_capacity(3 * segments as usize);
        for k in 0..segments {
            let (a, b) = (2 * k, 2 * ((k + 1) % segments));
            triangles.push([a, b, a + 1]);
            triangles.push([b, b + 1, a + 1]);
            triangles.push([center, b, a]);
        }
        Wall::mesh(vertices, triangles)
    }

    /// Overlap and outward normal (from the wall toward the sphere) of a sphere, if touching.
    #[inline]
    pub fn contact(&self, center: DVec3, radius: f64) -> Option<(f64, DVec3)> {
        let ball = Ball::new(radius);
        let c = query::contact(&self.pose, self.shape.as_ref(), &Pose::from_translation(center), &ball, 0.0).ok()??;
        if c.dist < 0.0 {
            Some((-c.dist, c.normal1))
        } else {
            None
        }
    }
}

/// Force and torque of a wall on a sphere, updating its shear history `xi`.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn wall_force(
    law: &HertzMindlin,
    overlap: f64,
    normal: DVec3,
    radius: f64,
    mass: f64,
    velocity: DVec3,
    omega: DVec3,
    xi: &mut DVec3,
    dt: f64,
    update_history: bool,
) -> (DVec3, DVec3) {
    let k = PairConstants {
        radius_sum: radius,
        r_eff: radius,
        damping_n: damping::coefficient(law.beta, 2.0 * law.e_eff, mass),
        damping_t: damping::coefficient(law.beta, 8.0 * law.g_eff, mass),
    };
    let input = PairInput {
        d: normal * (radius - overlap),
        v_rel: velocity,
        omega_i: omega,
        omega_j: DVec3::ZERO,
        r_i: radius,
        r_j: 0.0,
    };
    let o = law.contact(&input, &k, xi, dt, update_history);
    (o.force_on_i, -o.c_i * o.n_cross_ft)
}
