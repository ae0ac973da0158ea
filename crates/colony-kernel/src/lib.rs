//! Pure numerical kernels of colony, written once for 2-D and 3-D over plain slices.
//!
//! Nothing here knows of an ECS: every function takes explicit containers, as rapier's
//! `PhysicsPipeline::step` does, so the kernels are unit-tested in isolation and the ECS layer
//! only gathers, calls one kernel and scatters back.
//!
//! | module | owns |
//! |---|---|
//! | [`math`] | the vector types and the [`math::Vector`] trait every kernel is generic over; a ball's mass and a set of grains' centre of mass |
//! | [`growth`] | the growth law (seed Eq. 5) and the nutrient layer that pauses it |
//! | [`cancel`] | the cancellation token the long loops poll, and the budget that carries it |
//! | [`geometry`] | overlap, normals, contact detection, the per-grain incidence table |
//! | [`relaxation`] | the implicit overlap relaxation (seed Eqs. 9–12), parallel and deterministic |
//! | [`dual`] | the least-displacement problem linearised, and its accelerated solvers |
//! | [`multilevel`] | rigid-cluster coarse levels (experimental) |
//! | [`interior_point`] | the same problem by interior-point steps, each a sparse Cholesky factorisation |
//! | [`fire`] | the same relaxation by damped inertial motion (FIRE), for heavy overlaps |
//! | [`forces`] | the linear spring-dashpot baseline |
//! | [`integrate`] | explicit integrators |
//! | [`reference`](mod@reference) | closed-form references |

pub mod budding;
pub mod cancel;
pub mod dual;
pub mod fire;
pub mod forces;
pub mod geometry;
pub mod growth;
pub mod integrate;
pub mod interior_point;
pub mod math;
pub mod multilevel;
pub mod reference;
pub mod relaxation;

pub use math::{DVec2, DVec3, Vector, ball_mass, mass_and_centre};
