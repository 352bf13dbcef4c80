//! AG-Cvg step 1, the coverage paths `pi_a` and `pi_g`: Boustrophedon Cell Decomposition and
//! its Reeb graph (`decomposition`), the cell order by a Chinese Postman walk (`postman`),
//! lanes, transits and the sweep direction (`coverage_path`, with `grid_path` for routes on the
//! grid, `path` for polylines and `hull` for suggested angles), and the entry point
//! `cell_paths::coverage_path` that chooses among one direction, a direction per cell and
//! `ribbon` (strips swept along or across their skeleton), with `touch_up` for patches still
//! missed.

pub mod cell_paths;
pub mod coverage_path;
pub mod decomposition;
pub mod grid_path;
pub mod hull;
pub mod path;
pub mod postman;
pub mod ribbon;
pub mod touch_up;
