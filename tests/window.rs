//! The window (`radcast view`, built with `--features window`) under Xvfb: keys sent with
//! xdotool move the camera, save a screenshot, record a camera path that `stream` replays,
//! switch stages; resizing and minimising the window do not stop it. Needs Xvfb and
//! xdotool (`.ci/run` installs them); without them the test fails and says so.
#![cfg(feature = "window")]

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::thread::sleep;
use std::time::{Duration, Instant};

mod support;
use support::Scratch;

fn have(tool: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {tool}")])
        .stdout(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Kills the child when dropped (a failed assertion must not leave Xvfb running).
struct Guard(Child);
impl Drop for Guard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn xdotool(display: &str, args: &[&str]) -> String {
    let out = Command::new("xdotool")
        .args(args)
        .env("DISPLAY", display)
        .output()
        .expect("xdotool runs");
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

fn press(display: &str, key: &str) {
    // Held for a few frames: a press and release inside one frame may go unseen.
    xdotool(display, &["keydown", key]);
    sleep(Duration::from_millis(120));
    xdotool(display, &["keyup", key]);
    sleep(Duration::from_millis(120));
}

#[test]
fn the_window_walks_records_and_survives_resizing_under_xvfb() {
    assert!(
        have("Xvfb") && have("xdotool"),
        "this test needs Xvfb and xdotool (Debian: apt-get install xvfb xdotool); \
         or run the suite without --features window"
    );
    let display = format!(":{}", 90 + std::process::id() % 400);
    let _x = Guard(
        Command::new("Xvfb")
            .args([
                display.as_str(),
                "-screen",
                "0",
                "800x600x24",
                "-nolisten",
                "tcp",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("Xvfb starts"),
    );
    sleep(Duration::from_millis(800));
    let scratch = Scratch::new("view");
    let out = scratch.path();
    let stats = out.join("stats.csv");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell.toml");
    let frames = 700;
    let mut view = Guard(
        Command::new(env!("CARGO_BIN_EXE_radcast"))
            .args([
                "view",
                scene.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ])
            .args([
                "--record",
                "--width",
                "160",
                "--height",
                "120",
                "--quality",
                "draft",
            ])
            .args([
                "--frames",
                &frames.to_string(),
                "--stats",
                stats.to_str().unwrap(),
            ])
            .env("DISPLAY", &display)
            .stderr(Stdio::piped())
            .spawn()
            .expect("radcast view starts"),
    );
    // Wait for the window.
    let t0 = Instant::now();
    let wid = loop {
        let w = xdotool(&display, &["search", "--name", "radcast"]);
        if let Some(id) = w.lines().next().filter(|s| !s.is_empty()) {
            break id.to_string();
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no radcast window appeared"
        );
        sleep(Duration::from_millis(100));
    };
    xdotool(&display, &["windowfocus", "--sync", &wid]);
    // The solver runs at idle priority: on a busy machine its first snapshot can take a
    // while, and the title says so until then.
    let t0 = Instant::now();
    loop {
        let title = xdotool(&display, &["getwindowname", &wid]);
        if title.contains("ms/frame") && title.contains("epoch") {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "{title}");
        sleep(Duration::from_millis(100));
    }
    press(&display, "p");
    press(&display, "space");
    xdotool(&display, &["keydown", "w"]);
    sleep(Duration::from_millis(500));
    xdotool(&display, &["keyup", "w"]);
    press(&display, "Left");
    press(&display, "space");
    // Stages, a resize and a minimise, then quit with Esc.
    press(&display, "2");
    xdotool(&display, &["windowsize", &wid, "400", "300"]);
    sleep(Duration::from_millis(300));
    press(&display, "4");
    xdotool(&display, &["windowminimize", &wid]);
    sleep(Duration::from_millis(300));
    xdotool(&display, &["windowmap", &wid]);
    xdotool(&display, &["windowfocus", &wid]);
    sleep(Duration::from_millis(300));
    press(&display, "1");
    press(&display, "Escape");
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = view.0.try_wait().expect("wait") {
            break s;
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "view did not quit");
        sleep(Duration::from_millis(100));
    };
    let mut log = String::new();
    if let Some(mut e) = view.0.stderr.take() {
        use std::io::Read;
        let _ = e.read_to_string(&mut log);
    }
    assert!(status.success(), "view failed: {log}");
    // Esc quit it before --frames ran out.
    let rows = std::fs::read_to_string(&stats).expect("stats written");
    let n = rows.lines().count() - 1;
    assert!(n > 10 && n < frames as usize, "{n} frames\n{log}");
    assert!(log.contains("frame time median"), "{log}");
    // The screenshot shows the box.
    let shot = image::open(out.join("screenshot-001.png"))
        .expect("screenshot")
        .to_rgb8();
    let lit = shot
        .pixels()
        .filter(|p| p.0.iter().any(|&c| c > 40))
        .count();
    assert!(
        lit > shot.len() / 3 / 4,
        "screenshot mostly black ({lit} lit pixels)"
    );
    // The recorded path moved forward and turned, and stream replays it.
    let path = out.join("path-001.txt");
    let recorded =
        radcast::scene::camera_path::CameraPath::read(&path).expect("recorded path reads");
    let keys = recorded.keys();
    assert!(keys.len() > 5, "{} keyframes", keys.len());
    let (first, last) = (keys[0], keys[keys.len() - 1]);
    assert!(
        (last.eye - first.eye).length() > 10.0,
        "{first:?} -> {last:?}"
    );
    let turned = (last.target - last.eye)
        .normalize()
        .dot((first.target - first.eye).normalize());
    assert!(turned < 0.9999, "the Left key did not turn the camera");
    let recorded = std::fs::read_dir(out.join("take-001"))
        .expect("--record frames")
        .count();
    assert!(recorded > 5, "{recorded} recorded frames");
    let replay = Command::new(env!("CARGO_BIN_EXE_radcast"))
        .args([
            "stream",
            scene.to_str().unwrap(),
            "--frames",
            "5",
            "--quality",
            "draft",
        ])
        .args([
            "--width",
            "80",
            "--height",
            "60",
            "--camera-path",
            path.to_str().unwrap(),
        ])
        .args(["--out", out.join("replay").to_str().unwrap()])
        .output()
        .expect("stream runs");
    assert!(
        replay.status.success(),
        "{}",
        String::from_utf8_lossy(&replay.stderr)
    );
}
