//! Checking any plan (or execution) against its scenario: the validator (`validate`), the
//! metrics of a pair of tracks (`metrics`) and swept-footprint coverage (`coverage`).

pub mod coverage;
pub mod metrics;
pub mod validate;
