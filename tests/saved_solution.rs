//! Saved solutions and camera-path renders, through the built binary as a user (or a
//! scheduler's task) runs it: shards of a path write the same bytes as one run, a saved
//! solution renders the same image as an in-process solve, the file round-trips, and every
//! damaged file is refused with its own message naming it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const SCENE: &str = "scenes/cornell-glass.toml";
const PATH: &str = "scenes/paths/cornell-walk.txt";
const SIZE: [&str; 4] = ["--width", "40", "--height", "30"];

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("radcast-saved-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn radcast(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_radcast"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .arg("--quiet")
        .args(args)
        .output()
        .expect("runs radcast")
}

fn ok(args: &[&str]) -> Output {
    let o = radcast(args);
    assert!(
        o.status.success(),
        "radcast {args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 temp path")
}

/// Solves the glass Cornell box at draft and saves it.
fn saved(d: &Path) -> PathBuf {
    let sol = d.join("cg.sol");
    ok(&["solve", SCENE, "--quality", "draft", "--save", s(&sol)]);
    sol
}

fn frames(d: &Path, range: std::ops::Range<u32>) -> Vec<Vec<u8>> {
    range
        .map(|f| std::fs::read(d.join(format!("frame-{f:05}.png"))).expect("frame written"))
        .collect()
}

fn render_path(sol: Option<&Path>, out: &Path, range: &str, threads: &str, extra: &[&str]) {
    let pattern = out.join("frame-{:05}.png");
    let mut a = vec!["--threads", threads, "render", SCENE, "--camera-path", PATH];
    a.extend(["--frames", range, "-o", s(&pattern)]);
    a.extend(SIZE);
    match sol {
        Some(f) => a.extend(["--solution", s(f)]),
        None => a.extend(["--quality", "draft"]),
    }
    a.extend(extra);
    ok(&a);
}

/// Frames 0..6 in one run equal three shards run in another order, on another thread
/// count, one of them solving in-process instead of reading the solution.
#[test]
fn shards_write_the_bytes_of_one_run() {
    let d = dir("shards");
    let sol = saved(&d);
    let (one, shards) = (d.join("one"), d.join("shards"));
    render_path(Some(&sol), &one, "0..6", "2", &[]);
    render_path(Some(&sol), &shards, "4..6", "1", &[]);
    render_path(None, &shards, "0..2", "1", &[]);
    render_path(Some(&sol), &shards, "2..4", "2", &[]);
    let (a, b) = (frames(&one, 0..6), frames(&shards, 0..6));
    for (f, (x, y)) in a.iter().zip(&b).enumerate() {
        assert!(x == y, "frame {f} differs between one run and the shards");
    }
    // The path moves: the frames are not all one image (else the test proves little).
    assert!(a[0] != a[5], "frames 0 and 5 are the same image");
    // 6 frames, none past the range.
    assert!(!one.join("frame-00006.png").exists());
    let _ = std::fs::remove_dir_all(&d);
}

/// `--resume` keeps whole frames and renders again a frame cut short (a preempted write).
#[test]
fn resume_keeps_whole_frames_and_redoes_a_cut_one() {
    let d = dir("resume");
    let sol = saved(&d);
    let out = d.join("f");
    render_path(Some(&sol), &out, "0..3", "2", &[]);
    let want = frames(&out, 0..3);
    let f1 = out.join("frame-00001.png");
    std::fs::write(&f1, &want[1][..want[1].len() / 2]).expect("cut");
    // A kept frame is not touched: mark its time.
    let f0 = out.join("frame-00000.png");
    let t0 = std::fs::metadata(&f0)
        .and_then(|m| m.modified())
        .expect("mtime");
    let o = radcast(&[
        "render",
        SCENE,
        "--solution",
        s(&sol),
        "--camera-path",
        PATH,
        "--frames",
        "0..3",
        "--resume",
        "-o",
        s(&out.join("frame-{:05}.png")),
        SIZE[0],
        SIZE[1],
        SIZE[2],
        SIZE[3],
    ]);
    assert!(o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("1 rendered, 2 kept"), "{err}");
    assert_eq!(frames(&out, 0..3), want);
    let t1 = std::fs::metadata(&f0)
        .and_then(|m| m.modified())
        .expect("mtime");
    assert_eq!(t0, t1, "a whole frame was rewritten");
    let _ = std::fs::remove_dir_all(&d);
}

/// `render --solution` writes the image `render` writes when it solves in-process.
#[test]
fn a_saved_solution_renders_the_in_process_image() {
    let d = dir("same");
    let sol = saved(&d);
    let (a, b) = (d.join("a.png"), d.join("b.exr"));
    let (a2, b2) = (d.join("a2.png"), d.join("b2.exr"));
    let mut base = vec!["render", SCENE];
    base.extend(SIZE);
    for (out, with) in [(&a, false), (&b, false), (&a2, true), (&b2, true)] {
        let mut args = base.clone();
        args.extend(["-o", s(out)]);
        if with {
            args.extend(["--solution", s(&sol)]);
        } else {
            args.extend(["--quality", "draft"]);
        }
        ok(&args);
    }
    assert_eq!(
        std::fs::read(&a).expect("a"),
        std::fs::read(&a2).expect("a2")
    );
    assert_eq!(
        std::fs::read(&b).expect("b"),
        std::fs::read(&b2).expect("b2")
    );
    // stream shows the saved solution with no solver beside it: its records say so.
    let (stats, frames) = (d.join("s.json"), d.join("stream"));
    let mut args = vec!["stream", SCENE, "--solution", s(&sol), "--frames", "2"];
    args.extend(["--out", s(&frames), "--stats", s(&stats)]);
    args.extend(SIZE);
    ok(&args);
    assert!(frames.join("frame-00001.png").exists());
    let rec = std::fs::read_to_string(&stats)
        .expect("stats")
        .replace(' ', "");
    assert!(
        rec.contains("\"solving\":false") && !rec.contains("\"solving\":true"),
        "{rec}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// Save, load, save: the same bytes; and two solves save the same file.
#[test]
fn the_file_round_trips_byte_for_byte() {
    let d = dir("trip");
    let sol = saved(&d);
    let bytes = std::fs::read(&sol).expect("read");
    let loaded = radcast::solution::load(&sol).expect("loads");
    assert_eq!(radcast::solution::encode(&loaded).expect("encodes"), bytes);
    let again = d.join("again.sol");
    radcast::solution::save(&loaded, &again).expect("saves");
    assert_eq!(std::fs::read(&again).expect("read"), bytes);
    let second = saved(&dir("trip2"));
    assert_eq!(
        std::fs::read(&second).expect("read"),
        bytes,
        "solves differ"
    );
    assert_eq!(
        &loaded.scene_hash,
        &radcast::solution::scene_hash(Path::new(SCENE)).expect("hash")
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// Each damaged or foreign file: exit status 1, the file named, its own reason, no image.
#[test]
fn every_bad_file_is_refused_with_its_reason() {
    let d = dir("bad");
    let sol = saved(&d);
    let good = std::fs::read(&sol).expect("read");
    let put = |name: &str, bytes: &[u8]| {
        let p = d.join(name);
        std::fs::write(&p, bytes).expect("write");
        p
    };
    let mut flipped = good.clone();
    let mid = good.len() / 2;
    flipped[mid] ^= 0x01;
    let mut v9 = good.clone();
    v9[8..12].copy_from_slice(&9u32.to_le_bytes());
    let cases: Vec<(PathBuf, &str, &str)> = vec![
        (
            put("short.sol", &good[..good.len() - 100]),
            SCENE,
            "truncated",
        ),
        (put("flip.sol", &flipped), SCENE, "checksum"),
        (put("v9.sol", &v9), SCENE, "format version 9"),
        (sol.clone(), "scenes/cornell.toml", "not a solution of"),
        (PathBuf::from(SCENE), SCENE, "not a radcast solution"),
    ];
    for (file, scene, reason) in cases {
        let out = d.join("out.png");
        let mut args = vec!["render", scene, "--solution", s(&file), "-o", s(&out)];
        args.extend(SIZE);
        let o = radcast(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{file:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(
            err.contains(s(&file)) && err.contains(reason),
            "{file:?}: expected {reason:?} in: {err}"
        );
        assert!(!out.exists(), "{file:?}: an image was written");
        // stream says the same (it shares the loader).
        let o = radcast(&[
            "stream",
            scene,
            "--solution",
            s(&file),
            "--frames",
            "1",
            "--out",
            s(&d.join("stream")),
        ]);
        assert_eq!(o.status.code(), Some(1));
        assert!(String::from_utf8_lossy(&o.stderr).contains(reason));
    }
    let _ = std::fs::remove_dir_all(&d);
}
