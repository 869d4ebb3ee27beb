//! Clearpath Puma motor drivers (TI RDK-BDC24 "Jaguar" CAN protocol).
//!
//! * [`codec`]: pure frame encoding/decoding (ids, fixed point, status decoding).
//! * [`sim`]: a simulated Puma device, a bank of them, and the in-memory bus [`sim::MemBus`].

pub mod codec;
pub mod sim;
