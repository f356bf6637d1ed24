//! # contact-laws
//!
//! Contact laws for two identical elastic spheres bonded by a thin elastic cement layer,
//! after Dvorkin & Yin (1995), "Contact laws for cemented grains: implications for grain and
//! cement failure", Int. J. Solids Struct. 32(17), 2497–2510.
//!
//! The grain is an elastic half-space (eqns 9, 17, B1), the cement a Winkler foundation
//! (eqns 8, 16, B4). For each deformation mode — normal (eqn 12), shear (eqn 18), torsion
//! (B6, B8) and bending (derived in `contact-laws/README.md`) — the traction in the contact
//! plane solves a Fredholm integral equation; [`solve`] discretises it on a graded panel mesh
//! with product integration of the logarithmic kernel singularity and solves the dense system
//! by LU (faer). The result gives the stiffness per grain, the contact stiffness, the stress
//! profile and where it peaks.
//!
//! ```
//! use contact_laws::{solve, CementedContact, Elastic, Geometry, Mode, SolverOptions};
//! let contact = CementedContact {
//!     grain: Elastic::glass(),
//!     cement: Elastic::epoxy(),
//!     grain_radius: 1e-4,
//!     cement_radius: 0.7e-4,
//!     geometry: Geometry::Precompacted { contact_radius: 0.105e-4 },
//! };
//! let normal = solve(&contact, Mode::Normal, &SolverOptions::default()).unwrap();
//! assert!(normal.stiffness > 0.0);
//! ```

pub mod analytic;
pub mod atomic_file;
pub mod effective_medium;
pub mod elliptic;
pub mod error;
pub mod fidelity;
pub mod geometry;
pub mod kernel;
pub mod mesh;
pub mod params;
pub mod properties;
pub mod quadrature;
pub mod solver;
pub mod surface_stress;
pub mod table;
pub mod yield_check;

pub use error::{ContactError, Parameter};
pub use geometry::Geometry;
pub use kernel::Mode;
pub use params::{CementedContact, Elastic};
pub use solver::{solve, solve_cylinders, ModeSolution, Peak, PeakLocation, Profile, SolverOptions};
