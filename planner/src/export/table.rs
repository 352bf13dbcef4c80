//! `t, x, y, mode` per track point, map-frame metres, for plotting.

use agcvg_shared::Vehicle;
use std::fmt::Write;

/// The track of `v` as CSV.
pub fn write(v: &Vehicle) -> String {
    let mut s = String::from("t,x,y,mode\n");
    for p in &v.track {
        let _ = writeln!(s, "{:.6},{:.6},{:.6},{}", p.t, p.x, p.y, p.mode.name());
    }
    s
}
