//! The serial transport (`serial:DEVICE:BAUD`, as rust-mavlink and pymavlink name it): the
//! simulator on one end of a serial line and the agent's MAVLink backend on the other, as a
//! companion computer on a flight controller's TELEM port. The line is two pseudo-terminals
//! joined by this test (each master's bytes copied to the other), so both ends open a real
//! tty device and set its speed as they would a USB or UART adapter's.

use agcvg_agent::mavlink::{Autopilot, Landed};
use agcvg_shared::autopilot::{Behaviour, Firmware};
use std::fs::File;
use std::io::{Read, Write};
use std::os::fd::{FromRawFd, OwnedFd};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

const SIM: &str = env!("CARGO_BIN_EXE_agcvg-vehicle-sim");
const WAIT: Duration = Duration::from_secs(20);

/// One pseudo-terminal: its master, and its slave's device path.
fn pty() -> (File, String) {
    let (mut master, mut slave) = (-1, -1);
    let mut name = [0 as libc::c_char; 128];
    // SAFETY: openpty writes the two descriptors and at most the name's size (128 bytes is
    // above the kernel's /dev/pts/N); the null pointers ask for the default settings.
    let r = unsafe {
        libc::openpty(
            &mut master,
            &mut slave,
            name.as_mut_ptr(),
            std::ptr::null(),
            std::ptr::null(),
        )
    };
    assert_eq!(r, 0, "openpty: {}", std::io::Error::last_os_error());
    // SAFETY: both descriptors were just opened by openpty and are owned here alone; the
    // slave is closed (each end reopens it by name), the master kept.
    let (master, _slave) = unsafe { (File::from_raw_fd(master), OwnedFd::from_raw_fd(slave)) };
    // SAFETY: openpty wrote a NUL-terminated path into `name`.
    let path = unsafe { std::ffi::CStr::from_ptr(name.as_ptr()) }
        .to_string_lossy()
        .into_owned();
    (master, path)
}

/// Copies one master's bytes to the other's for as long as both stay open.
fn join(mut from: File, mut to: File) {
    std::thread::spawn(move || {
        let mut buf = [0u8; 4096];
        loop {
            match from.read(&mut buf) {
                Ok(0) => return,
                Ok(n) => {
                    if to.write_all(&buf[..n]).is_err() {
                        return;
                    }
                }
                // EIO while no one has the slave open yet (or any more): wait.
                Err(_) => std::thread::sleep(Duration::from_millis(5)),
            }
        }
    });
}

/// A serial line: the two device paths at its ends.
fn line() -> (String, String) {
    let (a, a_path) = pty();
    let (b, b_path) = pty();
    join(a.try_clone().unwrap(), b.try_clone().unwrap());
    join(b, a);
    (a_path, b_path)
}

struct Sim(Child);

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn the_backend_flies_a_copter_over_a_serial_line() {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .unwrap();
    for firmware in [Firmware::Px4, Firmware::Ardupilot] {
        let (autopilot_end, companion_end) = line();
        let _sim = Sim(Command::new(SIM)
            .args(["--firmware", firmware.name(), "--kind", "copter"])
            .args(["--fix-after", "1", "--time-scale", "4"])
            .args(["--link", &format!("serial:{autopilot_end}:921600")])
            .stderr(Stdio::null())
            .spawn()
            .unwrap());
        rt.block_on(async {
            let link = format!("serial:{companion_end}:921600");
            let mut ap = Autopilot::connect(&link, Some(firmware), WAIT)
                .await
                .unwrap_or_else(|e| panic!("{}: {e}", firmware.name()));
            ap.ready(WAIT).await.unwrap();
            if firmware == Firmware::Ardupilot {
                ap.set_mode(Behaviour::Guided).await.unwrap();
            }
            ap.arm().await.unwrap();
            ap.takeoff(5.0, WAIT).await.unwrap();
            let p = ap.telemetry().position.expect("a position over the line");
            assert!((p.rel_alt - 5.0).abs() < 0.5, "{p:?}");
            ap.land(WAIT).await.unwrap();
            assert_eq!(ap.telemetry().landed, Landed::OnGround);
        });
    }
}
