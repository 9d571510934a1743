//! Positions and geodesy, the one definition that the executor and its SITL stub share.
//!
//! - [`Enu`]: a position (metres) or velocity (m/s) in a local east-north-up frame, on
//!   nalgebra's `Vector3`. Every position of a mission, a plan, a flight and the stub is one.
//!   Which vertical datum `up` counts from is the frame's: the mission's ground at its origin,
//!   a vehicle's home (PX4's `relative_alt`), or the stub's depot; each user says which.
//!   NED appears only at the MAVLink edge ([`Enu::from_ned`], [`Enu::to_ned`]).
//! - [`Geodetic`]: WGS-84 latitude and longitude in degrees, altitude in metres.
//! - [`LocalFrame`]: the executor's conversion between the two, exact on the WGS-84 ellipsoid
//!   (through Earth-centred Earth-fixed coordinates, by the `map_3d` crate).
//! - [`MapProjection`]: PX4's own projection (`lib/geo`), a sphere tangent at a reference
//!   point, which the stub uses because it stands for PX4. Same types, same methods.

mod enu;
mod frame;
mod px4;

pub use enu::Enu;
pub use frame::{Geodetic, LocalFrame};
pub use px4::MapProjection;
