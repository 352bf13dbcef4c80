//! AG-Cvg steps 2 to 4, the parts every method shares: the worst-case rendezvous cost `t_max`
//! (`bottleneck`, with `kdtree`), cutting paths into clusters and legs (`cluster`), assigning
//! them (`hungarian`), and playing sorties against the UGV's path under the time and energy
//! model (`schedule`).

pub mod bottleneck;
pub mod cluster;
pub mod hungarian;
pub mod kdtree;
pub mod schedule;
