//! Issue 29, the command line's half: outputs that cannot lie (a failed write is exit 1 and
//! leaves the old file as it was), stdout that fails quietly into a closed pipe and loudly
//! into a full disk, inputs that are refused when they are not regular files, absurd flag
//! values that are refused rather than panicking, and the wrong results that used to be
//! reported as success. Every run is a tiny scene at draft quality, so each test takes
//! seconds.
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::time::{Duration, Instant};

mod support;
use support::Scratch;

const BIN: &str = env!("CARGO_BIN_EXE_radcast");
const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn cmd(args: &[&str]) -> Command {
    let mut c = Command::new(BIN);
    c.args(args).current_dir(ROOT);
    c
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Waits for `child` at most `limit`; kills it and panics past that (a hang).
fn wait_for(mut child: Child, limit: Duration, what: &str) -> Output {
    let t0 = Instant::now();
    loop {
        match child.try_wait().expect("waiting for radcast") {
            Some(_) => return child.wait_with_output().expect("the child's output"),
            None if t0.elapsed() > limit => {
                let _ = child.kill();
                let out = child.wait_with_output().expect("the killed child");
                panic!(
                    "{what}: still running after {limit:?}; stderr: {}",
                    text(&out.stderr)
                );
            }
            None => std::thread::sleep(Duration::from_millis(20)),
        }
    }
}

/// Runs `c` with stdout discarded (a pipe nobody reads would stall a large output) and
/// stderr captured, at most `limit`.
fn run_limited(mut c: Command, limit: Duration, what: &str) -> Output {
    let child = c
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the radcast binary runs");
    wait_for(child, limit, what)
}

/// The failure of a user's mistake: status 1 with a message, no panic (101), no signal.
fn assert_user_error(out: &Output, what: &str) -> String {
    let err = text(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(1),
        "{what}: {:?}: {err}",
        out.status
    );
    assert!(err.contains("radcast: error:"), "{what}: {err}");
    assert!(!err.contains("panicked"), "{what}: {err}");
    err
}

/// The render every write test uses: the Cornell box at draft quality, 48x48, one ray a
/// pixel (an EXR of 27 KB, a PNG over 1 KB: more than `ulimit -f 1` lets through).
const RENDER: [&str; 10] = [
    "--threads",
    "1",
    "render",
    "scenes/cornell.toml",
    "--quality",
    "draft",
    "--width",
    "48",
    "--height",
    "48",
];

/// `args` run under `ulimit -f 1` (1 KB): with `ignore_xfsz` SIGXFSZ is ignored (inherited
/// through exec) so that the write fails with EFBIG, as it does on a full disk; else the
/// signal's default ends the process.
fn under_ulimit(args: &[&str], ignore_xfsz: bool) -> Output {
    let trap = if ignore_xfsz { "trap '' XFSZ; " } else { "" };
    Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -f 1; {trap}exec \"$0\" \"$@\""))
        .arg(BIN)
        .args(args)
        .current_dir(ROOT)
        .output()
        .expect("sh runs")
}

/// The names in `dir` other than `keep`: temporary files left behind.
fn leftovers(dir: &Path, keep: &[&str]) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| !keep.contains(&n.as_str()))
        .collect()
}

#[test]
fn a_failed_write_is_exit_1_and_leaves_the_old_file_as_it_was() {
    let scratch = Scratch::new("failed-write");
    let (exr, json) = (scratch.join("old.exr"), scratch.join("old.json"));
    let (exr_s, json_s) = (exr.to_str().unwrap(), json.to_str().unwrap());
    // The old files.
    let mut args = RENDER.to_vec();
    args.extend(["--strata", "1", "-o", exr_s, "--stats", json_s]);
    let out = cmd(&args).output().unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    let (old_exr, old_json) = (std::fs::read(&exr).unwrap(), std::fs::read(&json).unwrap());
    assert!(old_exr.len() > 4096 && old_json.len() > 1024);

    // The image write fails (EFBIG): exit 1, the path and the OS's message once.
    let out = under_ulimit(&args, true);
    let err = assert_user_error(&out, "render under ulimit -f");
    assert_eq!(err.matches("File too large").count(), 1, "{err}");
    assert!(err.contains(&format!("writing {exr_s}")), "{err}");
    assert_eq!(std::fs::read(&exr).unwrap(), old_exr);
    assert_eq!(std::fs::read(&json).unwrap(), old_json);
    assert_eq!(
        leftovers(scratch.path(), &["old.exr", "old.json"]),
        Vec::<String>::new()
    );

    // The same with SIGXFSZ at its default, which would end the process: radcast reads
    // the limit and fails the write before it is reached, the same way.
    let out = under_ulimit(&args, false);
    let err = assert_user_error(&out, "render under ulimit -f, SIGXFSZ not ignored");
    assert!(err.contains("File too large"), "{err}");
    assert_eq!(std::fs::read(&exr).unwrap(), old_exr);
    assert_eq!(
        leftovers(scratch.path(), &["old.exr", "old.json"]),
        Vec::<String>::new()
    );

    // The statistics alone fail (`solve --stats`): exit 1, the old JSON whole.
    let out = under_ulimit(
        &[
            "--threads",
            "1",
            "solve",
            "scenes/cornell.toml",
            "--quality",
            "draft",
            "--stats",
            json_s,
        ],
        true,
    );
    let err = assert_user_error(&out, "solve --stats under ulimit -f");
    assert!(err.contains(json_s), "{err}");
    assert_eq!(std::fs::read(&json).unwrap(), old_json);

    // A symbolic link to /dev/full: no space, exit 1 (it used to exit 0 with a 4 KB PNG).
    let full = scratch.join("full.png");
    std::os::unix::fs::symlink("/dev/full", &full).unwrap();
    let mut a = RENDER.to_vec();
    a.extend(["--strata", "1", "-o", full.to_str().unwrap()]);
    let err = assert_user_error(&cmd(&a).output().unwrap(), "-o a link to /dev/full");
    assert!(err.contains("No space left"), "{err}");
}

#[test]
fn stream_frames_and_records_that_fail_to_write_are_errors() {
    let scratch = Scratch::new("stream-write");
    let dir = scratch.join("frames");
    let stream = |out: &str, extra: &[&str]| {
        let mut a = vec![
            "--threads",
            "1",
            "stream",
            "scenes/cornell.toml",
            "--quality",
            "draft",
            "--deterministic",
            "--frames",
            "30",
            "--width",
            "64",
            "--height",
            "64",
            "--out",
        ];
        a.push(out);
        a.extend_from_slice(extra);
        a.into_iter().map(String::from).collect::<Vec<_>>()
    };
    // PNG frames into a folder under ulimit: the first frame over 1 KB fails, exit 1,
    // and the folder holds only the whole frames before it (no partial one, no temporary).
    let a = stream(dir.to_str().unwrap(), &[]);
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    let err = assert_user_error(&under_ulimit(&a, true), "stream --out DIR under ulimit");
    let failed = err
        .split("frame-")
        .nth(1)
        .and_then(|s| s.get(..5))
        .and_then(|n| n.parse::<usize>().ok())
        .unwrap_or_else(|| panic!("the failed frame is named: {err}"));
    let mut names = leftovers(&dir, &[]);
    names.sort();
    let whole: Vec<String> = (0..failed).map(|f| format!("frame-{f:05}.png")).collect();
    assert_eq!(names, whole, "{err}");

    // The records file, streamed as frames go, over 1 KB: exit 1, the old one whole.
    let csv = scratch.join("old.csv");
    std::fs::write(&csv, "the old records\n").unwrap();
    let a = stream("-", &["--stats", csv.to_str().unwrap()]);
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    // The frames go to a pipe, which the file size limit does not reach.
    let err = assert_user_error(&under_ulimit(&a, true), "stream --stats under ulimit");
    assert!(err.contains("old.csv"), "{err}");
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), "the old records\n");
    assert_eq!(
        leftovers(scratch.path(), &["old.csv", "frames"]),
        Vec::<String>::new()
    );

    // Without a limit the records stream to the file: one row a frame, as before.
    let out = cmd(&a).stdout(Stdio::null()).output().unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    let rows = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(rows.lines().count(), 31, "a header and 30 rows");
    assert!(rows.starts_with("frame,time,display_ms"));
    let json = scratch.join("records.json");
    let a = stream("-", &["--stats", json.to_str().unwrap()]);
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    let out = cmd(&a).stdout(Stdio::null()).output().unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let v = v.as_array().expect("an array of records");
    assert_eq!(v.len(), 30);
    assert_eq!(v[29]["frame"], 29);
}

/// Every command that prints to stdout, on tiny inputs.
fn printing_commands(scratch: &Scratch) -> Vec<Vec<String>> {
    let img = scratch.join("ref.exr");
    if !img.exists() {
        let mut a = RENDER.to_vec();
        a.extend(["--strata", "1", "-o", img.to_str().unwrap()]);
        let out = cmd(&a).output().unwrap();
        assert!(out.status.success(), "{}", text(&out.stderr));
    }
    let img = img.to_str().unwrap();
    let v = |a: &[&str]| a.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    vec![
        v(&["info", "scenes/cornell.toml"]),
        v(&["info", "--json", "scenes/soda/soda-fig6.toml"]),
        v(&["info", "scenes/soda/soda.mgf"]),
        v(&[
            "--threads",
            "1",
            "solve",
            "scenes/cornell.toml",
            "--quality",
            "draft",
        ]),
        v(&["compare", img, img]),
        v(&["compare", "--json", img, img]),
        v(&[
            "--threads",
            "1",
            "stream",
            "scenes/cornell.toml",
            "--quality",
            "draft",
            "--frames",
            "5",
            "--width",
            "16",
            "--height",
            "16",
            "--out",
            "-",
        ]),
        v(&[
            "--threads",
            "1",
            "stream",
            "scenes/cornell.toml",
            "--quality",
            "draft",
            "--frames",
            "5",
            "--width",
            "16",
            "--height",
            "16",
            "--out",
            "-",
            "--format",
            "y4m",
        ]),
        v(&["--help"]),
    ]
}

#[test]
fn every_command_into_a_closed_pipe_ends_quietly() {
    let scratch = Scratch::new("closed-pipe");
    for args in printing_commands(&scratch) {
        // The reader is closed before the command starts: its first write fails.
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let child = cmd(&args.iter().map(String::as_str).collect::<Vec<_>>())
            .stdout(writer)
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let out = wait_for(child, Duration::from_secs(60), &args.join(" "));
        let err = text(&out.stderr);
        assert!(
            out.status.success() || out.status.code() == Some(141),
            "{args:?}: {:?} {err}",
            out.status
        );
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(!err.contains("radcast: error"), "{args:?}: {err}");
    }
}

#[test]
fn stdout_on_a_full_disk_is_exit_1() {
    let scratch = Scratch::new("dev-full");
    for args in printing_commands(&scratch) {
        if args[0] == "--help" {
            // clap prints the help itself (and ignores the error): not radcast's writer.
            continue;
        }
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let out = cmd(&args.iter().map(String::as_str).collect::<Vec<_>>())
            .stdout(full)
            .output()
            .unwrap();
        let err = assert_user_error(&out, &args.join(" "));
        assert!(err.contains("No space left"), "{args:?}: {err}");
    }
}

#[test]
fn outputs_that_coincide_or_cannot_be_written_are_refused_before_any_work() {
    let scratch = Scratch::new("coincide");
    let same = scratch.join("same.exr");
    let s = same.to_str().unwrap();
    let t0 = Instant::now();
    let mut a = RENDER.to_vec();
    a.extend(["-o", s, "--stats", s]);
    let err = assert_user_error(&cmd(&a).output().unwrap(), "-o X --stats X");
    assert!(err.contains("both name"), "{err}");
    // Through a symbolic link, to a file that does not exist yet.
    let link = scratch.join("link.json");
    std::os::unix::fs::symlink("same.exr", &link).unwrap();
    let mut a = RENDER.to_vec();
    a.extend(["-o", s, "--stats", link.to_str().unwrap()]);
    let err = assert_user_error(&cmd(&a).output().unwrap(), "-o X --stats link-to-X");
    assert!(err.contains("both name"), "{err}");
    // An output that is the scene.
    let err = assert_user_error(
        &cmd(&[
            "solve",
            "scenes/cornell.toml",
            "--stats",
            "scenes/cornell.toml",
        ])
        .output()
        .unwrap(),
        "--stats the scene",
    );
    assert!(err.contains("also an input"), "{err}");
    // A folder where the file should be, and a folder that cannot be made.
    let mut a = RENDER.to_vec();
    a.extend(["-o", "out.png", "--stats", scratch.path().to_str().unwrap()]);
    assert_user_error(&cmd(&a).output().unwrap(), "--stats a folder");
    let blocker = scratch.join("file");
    std::fs::write(&blocker, "").unwrap();
    let under = blocker.join("x.png");
    let mut a = RENDER.to_vec();
    a.extend(["-o", under.to_str().unwrap()]);
    assert_user_error(&cmd(&a).output().unwrap(), "-o under a file");
    // None of these solved anything: all were refused at once.
    assert!(t0.elapsed() < Duration::from_secs(20));
    assert!(!same.exists());
    assert_eq!(
        leftovers(scratch.path(), &["link.json", "file"]),
        Vec::<String>::new()
    );
}

#[test]
fn endless_inputs_are_refused_at_once_with_the_file_named() {
    let scratch = Scratch::new("dev-zero");
    let link = |name: &str, to: &str| {
        let p = scratch.join(name);
        std::os::unix::fs::symlink(to, &p).unwrap();
        p.to_str().unwrap().to_string()
    };
    let scene = link("zero.toml", "/dev/zero");
    let mgf_scene = link("zero.mgf", "/dev/urandom");
    let image = link("zero.exr", "/dev/zero");
    let include = scratch.join("include.mgf");
    std::fs::write(&include, "# an include of an endless file\ni /dev/zero\n").unwrap();
    let include = include.to_str().unwrap().to_string();
    let path = link("path.txt", "/dev/zero");
    let fifo_dir = scratch.join("dir.toml");
    std::fs::create_dir(&fifo_dir).unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["info", &scene], "zero.toml"),
        (vec!["info", &mgf_scene], "zero.mgf"),
        (vec!["info", fifo_dir.to_str().unwrap()], "dir.toml"),
        (vec!["info", &include], "include.mgf:2"),
        (vec!["compare", &image, &image], "zero.exr"),
        (
            vec![
                "stream",
                "scenes/cornell.toml",
                "--quality",
                "draft",
                "--frames",
                "1",
                "--out",
                "-",
                "--camera-path",
                &path,
            ],
            "path.txt",
        ),
    ];
    for (args, name) in cases {
        let t0 = Instant::now();
        let out = run_limited(cmd(&args), Duration::from_secs(30), &args.join(" "));
        let err = assert_user_error(&out, &args.join(" "));
        assert!(err.contains(name), "{args:?}: {err}");
        assert!(
            err.contains("not a regular file") || err.contains("Is a directory"),
            "{args:?}: {err}"
        );
        assert!(t0.elapsed() < Duration::from_secs(10), "{args:?}");
    }
}

#[test]
fn xf_arrays_are_bounded_before_they_are_expanded() {
    let scratch = Scratch::new("xf-arrays");
    let f = scratch.join("arrays.mgf");
    std::fs::write(
        &f,
        "v a = \n p 0 0 0\nv b =\n p 1 0 0\nv c =\n p 0 1 0\n\
         xf -a 1000 -t 2 0 0 -a 1000 -t 0 2 0 -a 1000 -t 0 0 2\nf a b c\nxf\n",
    )
    .unwrap();
    let t0 = Instant::now();
    let out = run_limited(
        cmd(&["info", f.to_str().unwrap()]),
        Duration::from_secs(30),
        "xf -a 1e9",
    );
    let err = assert_user_error(&out, "xf -a 1000 x3");
    assert!(err.contains("arrays.mgf:7"), "{err}");
    assert!(err.contains("1000000000 instances"), "{err}");
    // Refused before any instance is made (it took 12 s and 1.45 GB).
    assert!(t0.elapsed() < Duration::from_secs(5));
    // Nested arrays multiply: 1000 x 1001 refused at the inner one.
    std::fs::write(
        &f,
        "v a = \n p 0 0 0\nv b =\n p 1 0 0\nv c =\n p 0 1 0\n\
         xf -a 1000 -t 2 0 0\nxf -a 1001 -t 0 2 0\nf a b c\nxf\nxf\n",
    )
    .unwrap();
    let err = assert_user_error(
        &cmd(&["info", f.to_str().unwrap()]).output().unwrap(),
        "nested",
    );
    assert!(
        err.contains("arrays.mgf:8") && err.contains("1001000 instances"),
        "{err}"
    );
    // A 100 x 100 grid is fine.
    std::fs::write(
        &f,
        "v a = \n p 0 0 0\nv b =\n p 1 0 0\nv c =\n p 0 1 0\n\
         xf -a 100 -t 2 0 0 -a 100 -t 0 2 0\nf a b c\nxf\n",
    )
    .unwrap();
    let out = cmd(&["info", "--json", f.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["mgf_entities"]["faces"], 10_000);
}

/// Writes an image of `w` x `h` pixels of `value`, with `odd` at pixel (1, 0).
fn exr(path: &Path, value: f32, odd: f32) {
    let mut buf = vec![value; 4 * 3 * 3];
    buf[3] = odd;
    image::Rgb32FImage::from_raw(4, 3, buf)
        .unwrap()
        .save_with_format(path, image::ImageFormat::OpenExr)
        .unwrap();
}

#[test]
fn compare_and_bench_error_refuse_references_that_are_not_radiance() {
    let scratch = Scratch::new("bad-ref");
    let good = scratch.join("good.exr");
    exr(&good, 0.5, 0.5);
    let out = cmd(&["compare", good.to_str().unwrap(), good.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(text(&out.stdout).contains("rmse       0.000000"));
    for (name, value, odd, word) in [
        ("nan.exr", 0.5, f32::NAN, "finite"),
        ("inf.exr", 0.5, f32::INFINITY, "finite"),
        ("neg.exr", 0.5, -0.25, "negative"),
        ("black.exr", 0.0, 0.0, "black"),
    ] {
        let p = scratch.join(name);
        exr(&p, value, odd);
        let p = p.to_str().unwrap();
        let err = assert_user_error(
            &cmd(&["compare", p, good.to_str().unwrap()])
                .output()
                .unwrap(),
            name,
        );
        assert!(err.contains(name) && err.contains(word), "{err}");
        let t0 = Instant::now();
        let err = assert_user_error(
            &cmd(&[
                "bench-error",
                "scenes/cornell.toml",
                "--ref",
                p,
                "--no-path-tracer",
            ])
            .output()
            .unwrap(),
            name,
        );
        assert!(err.contains(name) && err.contains(word), "{err}");
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "refused before the ladder"
        );
        if odd.is_nan() {
            // A NaN test image makes a NaN table: refused too.
            let err = assert_user_error(
                &cmd(&["compare", good.to_str().unwrap(), p])
                    .output()
                    .unwrap(),
                "NaN test",
            );
            assert!(err.contains("NaN"), "{err}");
        }
    }
}

#[test]
fn a_camera_key_looking_along_up_is_an_error_at_its_line() {
    let scratch = Scratch::new("key-up");
    let path = scratch.join("up.txt");
    // The Cornell box's up is +y: the second key looks straight down.
    std::fs::write(
        &path,
        "# a walk\n0 278 273 -800 278 273 0\n1 278 500 200 278 0 200\n",
    )
    .unwrap();
    let out = cmd(&[
        "stream",
        "scenes/cornell.toml",
        "--quality",
        "draft",
        "--frames",
        "2",
        "--width",
        "8",
        "--height",
        "8",
        "--out",
        "-",
        "--camera-path",
        path.to_str().unwrap(),
    ])
    .output()
    .unwrap();
    let err = assert_user_error(&out, "key along up");
    assert!(
        err.contains("up.txt:3:") && err.contains("up axis"),
        "{err}"
    );
    assert!(out.stdout.is_empty(), "no frame was written");
}

/// A floor and a ceiling light of side 556 moved by `offset` along x (the camera, at the
/// origin's room, looks towards them).
fn far_room(path: &Path, offset: f64) {
    let o = |x: f64| x + offset;
    let text = format!(
        "[camera]\neye = [278.0, 273.0, -800.0]\ntarget = [{}, 273.0, 0.0]\nup = [0.0, 1.0, 0.0]\n\
         vfov = 40.0\nwidth = 8\nheight = 8\n\
         [materials.white]\ndiffuse = [0.7, 0.7, 0.7]\n\
         [materials.lamp]\nemission = [10.0, 10.0, 10.0]\n\
         [[objects]]\nshape = \"quad\"\norigin = [{}, 0.0, 0.0]\nu = [556.0, 0.0, 0.0]\nv = [0.0, 0.0, 556.0]\nmaterial = \"white\"\n\
         [[objects]]\nshape = \"quad\"\norigin = [{}, 548.0, 0.0]\nu = [0.0, 0.0, 556.0]\nv = [556.0, 0.0, 0.0]\nmaterial = \"lamp\"\n",
        o(278.0),
        o(0.0),
        o(0.0),
    );
    std::fs::write(path, text).unwrap();
}

#[test]
fn a_scene_beyond_f32_resolution_is_warned_about_or_refused() {
    let scratch = Scratch::new("far-room");
    let p = scratch.join("room.toml");
    let info = |offset: f64| {
        far_room(&p, offset);
        cmd(&["info", p.to_str().unwrap()]).output().unwrap()
    };
    // At the origin: no warning.
    let out = info(0.0);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        !text(&out.stderr).contains("warning"),
        "{}",
        text(&out.stderr)
    );
    // Moved by 1e8, where f32 steps by 8 units: a quad of 556 spans 70 steps, a warning.
    let out = info(1e8);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let err = text(&out.stderr);
    assert!(
        err.contains("warning") && err.contains("quad") && err.contains("8.000e0"),
        "{err}"
    );
    // Moved by 1e9 (steps of 64): the quad's loader refuses it, at its line.
    let err = assert_user_error(&info(1e9), "room at 1e9");
    assert!(
        err.contains("room.toml:12") && err.contains("f32 precision"),
        "{err}"
    );
    // An MGF face (a polygon) 200 units long moved by 1e8: 18 steps, a warning too.
    let mgf = scratch.join("far.mgf");
    std::fs::write(
        &mgf,
        "v a =\n p 0 0 0\nv b =\n p 200 0 0\nv c =\n p 0 200 0\nxf -t 1e8 0 0\nf a b c\nxf\n",
    )
    .unwrap();
    let out = cmd(&["info", mgf.to_str().unwrap()]).output().unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    let err = text(&out.stderr);
    assert!(err.contains("polygon") && err.contains("18 steps"), "{err}");
}

#[test]
fn render_says_when_its_solution_did_not_converge() {
    let mut a = RENDER.to_vec();
    a.extend(["--strata", "1", "--max-iterations", "1", "-o"]);
    let scratch = Scratch::new("iteration-cap");
    let o = scratch.join("u.exr");
    a.push(o.to_str().unwrap());
    let out = cmd(&a).output().unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    let err = text(&out.stderr);
    assert!(err.contains("did not converge in 1 iterations"), "{err}");
    // Converged: no such warning.
    let mut a = RENDER.to_vec();
    a.extend(["--strata", "1", "-o", o.to_str().unwrap()]);
    let err = text(&cmd(&a).output().unwrap().stderr);
    assert!(!err.contains("converge"), "{err}");
    // stream in lockstep, one iteration allowed: said at the end.
    let out = cmd(&[
        "--threads",
        "1",
        "stream",
        "scenes/cornell.toml",
        "--quality",
        "draft",
        "--deterministic",
        "--max-iterations",
        "1",
        "--frames",
        "3",
        "--width",
        "8",
        "--height",
        "8",
        "--out",
        "-",
    ])
    .stdout(Stdio::null())
    .output()
    .unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    let err = text(&out.stderr);
    assert!(err.contains("without converging"), "{err}");
}

#[test]
fn absurd_thread_counts_are_clamped_with_a_warning() {
    for flag in [
        vec!["--threads", "100000", "info", "scenes/cornell.toml"],
        vec![
            "stream",
            "scenes/cornell.toml",
            "--quality",
            "draft",
            "--frames",
            "1",
            "--width",
            "8",
            "--height",
            "8",
            "--out",
            "-",
            "--display-threads",
            "100000",
        ],
    ] {
        let t0 = Instant::now();
        let out = run_limited(cmd(&flag), Duration::from_secs(60), &flag.join(" "));
        assert!(out.status.success(), "{}", text(&out.stderr));
        assert!(text(&out.stderr).contains("100000 is more than 8 a core"));
        assert!(t0.elapsed() < Duration::from_secs(20), "{flag:?}");
    }
}

/// A small seeded generator (the fuzz must repeat).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0 >> 33
    }
    fn pick<'a>(&mut self, v: &[&'a str]) -> &'a str {
        v[self.next() as usize % v.len()]
    }
}

/// Values any numeric flag must refuse or survive.
const ABSURD: [&str; 14] = [
    "0",
    "-1",
    "-0",
    "nan",
    "inf",
    "-inf",
    "1e-30",
    "1e30",
    "4294967296",
    "18446744073709551616",
    "-9223372036854775809",
    "0x10",
    "",
    "1.5",
];

/// A flag and the values of it that keep the work small.
type Flag<'a> = (&'a str, &'a [&'a str]);

#[test]
fn fuzzed_numeric_flags_never_panic_or_hang() {
    // Each subcommand's numeric flags with the values that keep the work tiny when
    // accepted (flags that set how much work is asked for, as --spp or --frames, take a
    // large value as a large job, not a fault). The solver's own thresholds (--eps,
    // --phi-ct, --min-area at 1e-30) are the solver half of issue 29 (memory budgets):
    // they are fuzzed here over values that keep the solve small.
    let base: &[(&[&str], &[Flag])] = &[
        (
            &["solve", "scenes/cornell.toml", "--quality", "draft"],
            &[
                ("--eps", &["0.5", "1", "2", "0.1"]),
                ("--min-area", &["1e30", "1e6", "5000"]),
                ("--max-iterations", &["1", "2", "3"]),
                ("--phi-ct", &["1", "0.5", "1e30"]),
                ("--particle-passes", &["1", "2"]),
                ("--smooth", &["65", "64", "1", "1000"]),
            ],
        ),
        (
            &[
                "render",
                "scenes/cornell-glass.toml",
                "--quality",
                "draft",
                "-o",
                "OUT.png",
            ],
            &[
                ("--strata", &["1", "2", "17", "1000"]),
                ("--width", &["1", "8", "65536", "1000000"]),
                ("--height", &["1", "8", "65536", "1000000"]),
                ("--exposure", &["1", "1e-40", "3e38"]),
                ("--max-iterations", &["1", "2"]),
            ],
        ),
        (
            &["reference", "scenes/cornell.toml", "-o", "OUT.exr"],
            &[
                ("--spp", &["1", "2"]),
                ("--width", &["1", "8", "65536"]),
                ("--height", &["1", "8", "65536"]),
                ("--seed", &["1", "18446744073709551615"]),
                ("--exposure", &["1", "1e-40"]),
                ("--photons", &["1", "1000"]),
            ],
        ),
        (
            &[
                "stream",
                "scenes/cornell.toml",
                "--quality",
                "draft",
                "--out",
                "-",
                "--max-iterations",
                "3",
            ],
            &[
                ("--frames", &["1", "3"]),
                ("--fps", &["1", "1e30", "1e-30", "30"]),
                ("--budget", &["1", "0.5", "1.0001", "1e-30"]),
                ("--frame-ms", &["1", "1e-30", "1e30"]),
                ("--display-threads", &["1", "2", "100000"]),
                ("--width", &["1", "8", "65536"]),
                ("--height", &["1", "8", "65536"]),
                ("--seed", &["1", "18446744073709551615"]),
            ],
        ),
        (
            &["--threads", "THREADS", "info", "scenes/furnace.toml"],
            &[],
        ),
    ];
    let scratch = Scratch::new("fuzz-flags");
    let mut rng = Lcg(29);
    let t0 = Instant::now();
    let mut runs = 0;
    let mut refused = 0;
    for (cmdline, flags) in base {
        for round in 0..9 {
            let mut args: Vec<String> = vec!["--threads".into(), "1".into()];
            for a in cmdline.iter() {
                args.push(match *a {
                    "OUT.png" => scratch.join("o.png").display().to_string(),
                    "OUT.exr" => scratch.join("o.exr").display().to_string(),
                    "THREADS" => rng.pick(&ABSURD).to_string(),
                    a => a.to_string(),
                });
            }
            if cmdline[0] == "--threads" {
                args.drain(0..2);
            }
            // Every flag with one of its values; none, one or two of them absurd.
            let absurd: Vec<usize> = (0..round % 3)
                .map(|_| rng.next() as usize % flags.len().max(1))
                .collect();
            let small_image = !flags.is_empty();
            for (k, (flag, ok)) in flags.iter().enumerate() {
                let v = if absurd.contains(&k) {
                    let v = rng.pick(&ABSURD);
                    // The solver half's case (see above): the smallest positive threshold.
                    match (*flag, v) {
                        ("--eps" | "--phi-ct" | "--min-area", "1e-30") => "1e30",
                        _ => v,
                    }
                } else {
                    rng.pick(ok)
                };
                // Keep accepted images tiny: a fuzzed huge side alone, with its partner
                // at 1, is still refused by the size limits or small.
                let v = match (*flag, small_image && !absurd.contains(&k)) {
                    ("--width" | "--height", true) if v != "1" => "8",
                    _ => v,
                };
                args.push(flag.to_string());
                args.push(v.to_string());
            }
            let what = args.join(" ");
            let a: Vec<&str> = args.iter().map(String::as_str).collect();
            let out = run_limited(cmd(&a), Duration::from_secs(60), &what);
            runs += 1;
            let err = text(&out.stderr);
            assert!(!err.contains("panicked"), "{what}: {err}");
            let code = out.status.code();
            assert!(
                matches!(code, Some(0..=2)),
                "{what}: {:?} (a signal, or a panic's 101): {err}",
                out.status
            );
            refused += (code != Some(0)) as usize;
            if code == Some(1) {
                assert!(err.contains("radcast: error:"), "{what}: {err}");
            }
        }
    }
    eprintln!("fuzz: {runs} runs, {refused} refused, {:?}", t0.elapsed());
    // The fuzz exercised both sides: refusals and accepted runs.
    assert!(refused > 0 && refused < runs, "{refused} of {runs} refused");
    assert!(t0.elapsed() < Duration::from_secs(300));
}

/// The solver's thresholds at their most absurd: without the solver's memory budget they
/// allocated until the process aborted; with it they coarsen and end, under 2 GB.
#[test]
fn absurd_solver_thresholds_end_within_a_minute_under_2_gb() {
    for extra in [
        vec!["--phi-ct", "1e-30"],
        vec!["--eps", "1e-30", "--min-area", "0"],
    ] {
        let mut args = vec![
            "render",
            "scenes/cornell-glass.toml",
            "--quality",
            "draft",
            "--width",
            "8",
            "--height",
            "8",
            "-o",
            "/dev/null.exr",
        ];
        args.extend(extra);
        let mut c = Command::new("sh");
        c.arg("-c")
            .arg("ulimit -v 2000000; exec \"$0\" \"$@\"")
            .arg(BIN)
            .args(&args)
            .current_dir(ROOT);
        let out = run_limited(c, Duration::from_secs(60), &args.join(" "));
        assert!(matches!(out.status.code(), Some(0 | 1)), "{:?}", out.status);
    }
}

#[test]
fn the_records_file_is_in_place_only_when_complete() {
    // `view`'s and `stream`'s records go to a temporary file, renamed at the end: while a
    // stream runs, the old file is still the old file.
    let scratch = Scratch::new("records-in-place");
    let csv = scratch.join("r.csv");
    std::fs::write(&csv, "old\n").unwrap();
    let mut child = cmd(&[
        "--threads",
        "1",
        "stream",
        "scenes/cornell.toml",
        "--quality",
        "draft",
        "--width",
        "8",
        "--height",
        "8",
        "--frames",
        "1000000",
        "--out",
        "-",
        "--stats",
        csv.to_str().unwrap(),
    ])
    .stdout(Stdio::piped())
    .stderr(Stdio::null())
    .spawn()
    .unwrap();
    // Read a few frames, then close the pipe: the stream ends normally and the records of
    // the frames it wrote are put in place.
    let mut stdout = child.stdout.take().unwrap();
    let mut buf = vec![0u8; 8 * 8 * 3 * 20];
    std::io::Read::read_exact(&mut stdout, &mut buf).unwrap();
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), "old\n");
    drop(stdout);
    let status: ExitStatus = wait_for(child, Duration::from_secs(60), "stream into head").status;
    assert!(status.success(), "{status:?}");
    let rows = std::fs::read_to_string(&csv).unwrap();
    assert!(
        rows.starts_with("frame,") && rows.lines().count() > 20,
        "{rows}"
    );
}
