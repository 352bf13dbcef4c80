//! The MAVLink text mission format `QGC WPL 110`: a header line, then one tab-separated line per
//! item: index, current, frame, command, param1..4, latitude, longitude, altitude, autocontinue.

use super::mission::Item;
use std::fmt::Write;

/// The mission as a WPL file; item 0 is home.
pub fn write(items: &[Item]) -> String {
    let mut s = String::from("QGC WPL 110\n");
    for (i, it) in items.iter().enumerate() {
        let _ = writeln!(
            s,
            "{i}\t{}\t{}\t{}\t{}\t{}\t{}\t{}\t{:.8}\t{:.8}\t{:.3}\t1",
            u8::from(i == 0),
            it.frame,
            it.command,
            it.params[0],
            it.params[1],
            it.params[2],
            it.params[3],
            it.lat,
            it.lon,
            it.alt
        );
    }
    s
}
