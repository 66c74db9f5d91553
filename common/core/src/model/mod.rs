//! The 6-DOF fixed-wing plant (model.md §2): state, Table-1 parameters, aerodynamics, the
//! equations of motion (P1–P12), RK4 with zero-order-hold inputs, and disturbances.

mod aero;
mod disturbance;
mod dynamics;
mod params;
mod state;

pub use aero::{Aerodynamics, AirData};
pub use disturbance::{Disturbance, DisturbanceLayer};
pub use dynamics::{derivative, rk4_step, RigidBody, RollPitchTrig};
pub use params::FixedWingParams;
pub use state::{Controls, StateDerivative, UavState};
