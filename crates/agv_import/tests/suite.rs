//! The crate's one integration-test binary: a simulated run written raw
//! and imported back (`roundtrip`), hand-damaged and bad directories
//! (`damage`).

mod damage;
mod roundtrip;
