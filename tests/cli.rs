//! The binary as a user runs it: outputs, exit codes, error messages.
use std::path::Path;
use std::process::{Command, Output};

mod support;
use support::Scratch;

fn radcast(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_radcast"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("the radcast binary runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// `stream` of the Cornell box at draft quality, `frames` frames of `size` (WxH), raw frames
/// to stdout, then `extra`.
fn draft_stream(frames: u32, (w, h): (u32, u32), extra: &[&str]) -> Output {
    let (frames, w, h) = (frames.to_string(), w.to_string(), h.to_string());
    let mut args = vec![
        "stream",
        "scenes/cornell.toml",
        "--quality",
        "draft",
        "--frames",
        &frames,
        "--width",
        &w,
        "--height",
        &h,
        "--out",
        "-",
    ];
    args.extend(extra);
    radcast(&args)
}

#[test]
fn info_describes_a_toml_and_an_mgf_scene() {
    let out = radcast(&["info", "scenes/cornell-glass.toml"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let s = text(&out.stdout);
    assert!(s.contains("emitters   1"), "{s}");
    assert!(s.contains("sphere   2"), "{s}");
    assert!(
        s.contains("non-diffuse mirror, glass") || s.contains("non-diffuse glass, mirror"),
        "{s}"
    );

    let out = radcast(&["info", "scenes/soda/soda.mgf", "--json"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["mgf_entities"]["faces"], 331);
    assert_eq!(v["mgf_entities"]["spheres"], 274);
    assert_eq!(v["mgf_entities"]["cylinders"], 575);
    assert_eq!(v["mgf_entities"]["cones"], 461);
    assert_eq!(v["mgf_entities"]["rings"], 70);
}

#[test]
fn mgf_warnings_strict_quiet_and_the_chosen_camera() {
    let f = "tests/fixtures/mgf/tolerated/stray_line.mgf";
    let out = radcast(&["info", f]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let (o, e) = (text(&out.stdout), text(&out.stderr));
    assert!(
        e.contains(&format!("radcast: warning: {f}:5: unknown entity \"/usr/")),
        "{e}"
    );
    assert!(o.contains("unknown 1 skipped 0"), "{o}");
    assert!(o.contains("warnings   1 (unknown 1)"), "{o}");
    // The camera block is valid TOML for a scene's [camera].
    let block: String = o
        .lines()
        .skip_while(|l| *l != "[camera]")
        .take_while(|l| !l.starts_with("loaded in"))
        .map(|l| format!("{l}\n"))
        .collect();
    assert!(
        block.contains("eye = [") && block.contains("vfov = "),
        "{o}"
    );
    let scene = format!(
        "{block}[materials.w]\ndiffuse = [0.5, 0.5, 0.5]\n[[objects]]\nshape = \"sphere\"\n\
         center = [0.0, 0.0, 0.0]\nradius = 1.0\nmaterial = \"w\"\n"
    );
    radcast::scene::toml::parse(&scene, Path::new("/v/c.toml")).unwrap();

    // --quiet silences the warnings, not the count.
    let out = radcast(&["info", f, "--quiet"]);
    assert!(out.status.success());
    assert!(
        !text(&out.stderr).contains("warning"),
        "{}",
        text(&out.stderr)
    );
    assert!(text(&out.stdout).contains("warnings   1 (unknown 1)"));

    // --strict makes the unknown entity an error at its line, for info and the other commands.
    for args in [vec!["info", f, "--strict"], vec!["--strict", "solve", f]] {
        let out = radcast(&args);
        assert_eq!(out.status.code(), Some(1), "{args:?}");
        let e = text(&out.stderr);
        assert!(
            e.contains(&format!("{f}:5:")) && e.contains("strict"),
            "{e}"
        );
    }
}

#[test]
fn a_bad_scene_fails_with_file_and_line() {
    let scratch = Scratch::new("a_bad_scene_fails_with_file_and_line");
    let bad = scratch.join("bad.toml");
    std::fs::write(
        &bad,
        "[camera]\neye = [0, 0, 5]\ntarget = [0, 0, 0]\nup = [0, 1, 0]\nvfov = 45\nwidth = 8\n\
         height = 8\n[materials.m]\ndiffuse = [0.5, 0.5, 0.5]\n[[objects]]\nshape = \"sphere\"\n\
         center = [0, 0, 0]\nradius = -1\nmaterial = \"m\"\n",
    )
    .unwrap();
    let out = radcast(&["info", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let e = text(&out.stderr);
    assert!(e.contains(&format!("{}:13:", bad.display())), "{e}");
    assert!(e.contains("radius"), "{e}");
    assert!(!e.contains("panicked"), "{e}");

    let out = radcast(&["info", "no/such/scene.toml"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("no/such/scene.toml"));
}

/// Renders the furnace at 8x8, 16 spp (seed 0) to `out` with `extra` arguments; must succeed.
fn furnace_8x8(out: &Path, extra: &[&str]) {
    let mut args = vec![
        "reference",
        "scenes/furnace.toml",
        "--spp",
        "16",
        "--width",
        "8",
        "--height",
        "8",
        "-o",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = radcast(&args);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(out.exists());
}

#[test]
fn reference_writes_exr_and_png_and_compare_reads_them() {
    let scratch = Scratch::new("reference_writes_exr_and_png_and_compare_reads_them");
    let exr = scratch.join("furnace.exr");
    let png = scratch.join("furnace.png");
    let stats = scratch.join("stats.json");
    furnace_8x8(&exr, &["--stats", stats.to_str().unwrap()]);
    furnace_8x8(&png, &[]);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(v["stats"]["paths"], 8 * 8 * 16);
    assert!(v["rays_per_second"].as_f64().unwrap() > 0.0);

    // The furnace converges to 2 everywhere; the image of itself compares as identical.
    let o = radcast(&[
        "compare",
        exr.to_str().unwrap(),
        exr.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let c: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(c["rmse"], 0.0);
    let img = radcast::imaging::read_image(Path::new(&exr)).unwrap();
    let m = img.mean();
    assert!((m.x - 2.0).abs() < 0.1, "{m}");

    // The PNG is the EXR scaled by the exposure through sRGB: read back, it matches within
    // 8-bit quantisation (the furnace's 2.0 would clip at exposure 1).
    let dim = scratch.join("dim.png");
    furnace_8x8(&dim, &["--exposure", "0.25"]);
    let back = radcast::imaging::read_image(&dim).unwrap();
    for (e, p) in img.pixels.iter().zip(&back.pixels) {
        let want = (*e * 0.25).min(radcast::Rgb::ONE);
        assert!((want - *p).abs().max_element() < 0.01, "{want} vs {p}");
    }

    // Sizes that differ are an error, not a panic.
    let small = scratch.join("small.exr");
    let o = radcast(&[
        "reference",
        "scenes/furnace.toml",
        "--spp",
        "1",
        "--width",
        "4",
        "--height",
        "4",
        "-o",
        small.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let o = radcast(&["compare", exr.to_str().unwrap(), small.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("sizes differ"));
}

#[test]
fn bad_arguments_are_errors() {
    for args in [
        vec![
            "reference",
            "scenes/furnace.toml",
            "--spp",
            "0",
            "-o",
            "x.exr",
        ],
        vec![
            "reference",
            "scenes/furnace.toml",
            "--width",
            "0",
            "-o",
            "x.exr",
        ],
        vec![
            "reference",
            "scenes/furnace.toml",
            "--width",
            "100000",
            "-o",
            "x.exr",
        ],
        vec![
            "reference",
            "scenes/furnace.toml",
            "--exposure",
            "-1",
            "-o",
            "x.png",
        ],
        vec![
            "reference",
            "scenes/furnace.toml",
            "-o",
            "x.bmp",
            "--spp",
            "1",
            "--width",
            "2",
            "--height",
            "2",
        ],
        vec!["--threads", "0", "info", "scenes/furnace.toml"],
    ] {
        let o = radcast(&args);
        assert!(!o.status.success(), "{args:?} should fail");
        assert!(
            !text(&o.stderr).contains("panicked"),
            "{args:?}: {}",
            text(&o.stderr)
        );
    }
}

#[test]
fn solve_prints_statistics_and_writes_json() {
    let scratch = Scratch::new("solve_prints_statistics_and_writes_json");
    let stats = scratch.join("solve.json");
    let out = radcast(&[
        "solve",
        "scenes/cornell.toml",
        "--quality",
        "draft",
        "--stats",
        stats.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let s = text(&out.stdout);
    for key in ["links", "visibility", "iterations", "energy", "time"] {
        assert!(s.contains(key), "{key} missing from:\n{s}");
    }
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&stats).unwrap()).unwrap();
    assert_eq!(v["quality"], "draft");
    assert!(v["stats"]["links"]["total"].as_u64().unwrap() > 0);
    assert!(v["stats"]["converged"].as_bool().unwrap());
    let e = &v["stats"]["energy"];
    assert!(e["balance_error"].as_f64().unwrap() < 1e-3, "{e}");
}

#[test]
fn render_final_and_bench_error_run_end_to_end() {
    let scratch = Scratch::new("render_final_and_bench_error_run_end_to_end");
    let png = scratch.join("final.png");
    let stats = scratch.join("final.json");
    let out = radcast(&[
        "render",
        "scenes/cornell-glass.toml",
        "--quality",
        "draft",
        "--width",
        "32",
        "--height",
        "32",
        "-o",
        png.to_str().unwrap(),
        "--stats",
        stats.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("of pixels traced"),
        "{}",
        text(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&stats).unwrap()).unwrap();
    let f = v["fraction_traced"].as_f64().unwrap();
    assert!(f > 0.0 && f < 1.0, "{f}");

    let reference = scratch.join("furnace-ref.exr");
    let out = radcast(&[
        "reference",
        "scenes/furnace.toml",
        "--spp",
        "4",
        "--width",
        "16",
        "--height",
        "16",
        "-o",
        reference.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let (csv, plot) = (scratch.join("bench.csv"), scratch.join("bench.png"));
    let out = radcast(&[
        "bench-error",
        "scenes/furnace.toml",
        "--ref",
        reference.to_str().unwrap(),
        "--csv",
        csv.to_str().unwrap(),
        "--plot",
        plot.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let table = text(&out.stdout);
    assert!(
        table.contains("| radcast | default") && table.contains("| path tracer |"),
        "{table}"
    );
    let rows = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(rows.lines().count(), 1 + 14, "{rows}");
    assert!(image::open(&plot).is_ok());
    // A missing reference is a clear error, not a panic.
    let out = radcast(&["bench-error", "scenes/furnace.toml", "--ref", "no/such.exr"]);
    assert!(!out.status.success());
    assert!(
        !text(&out.stderr).contains("panicked"),
        "{}",
        text(&out.stderr)
    );
}

#[test]
fn render_flat_writes_a_finite_image() {
    let scratch = Scratch::new("render_flat_writes_a_finite_image");
    let exr = scratch.join("flat.exr");
    let out = radcast(&[
        "render",
        "scenes/cornell.toml",
        "--flat",
        "--quality",
        "draft",
        "--width",
        "32",
        "--height",
        "32",
        "-o",
        exr.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let img = radcast::imaging::read_image(&exr).unwrap();
    assert_eq!((img.width, img.height), (32, 32));
    assert!(img.is_finite());
    assert!(img.mean().max_element() > 0.0);
}

#[test]
fn solve_reports_particles_and_the_flat_reference_renders() {
    let scratch = Scratch::new("solve_reports_particles_and_the_flat_reference_renders");
    let stats = scratch.join("ring.json");
    let out = radcast(&[
        "solve",
        "scenes/ring.toml",
        "--quality",
        "draft",
        "--phi-ct",
        "1e-5",
        "--stats",
        stats.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(text(&out.stdout).contains("particles"));
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&stats).unwrap()).unwrap();
    assert_eq!(v["params"]["phi_ct"].as_f64().unwrap() as f32, 1e-5);
    let p = &v["stats"]["particles"];
    assert!(p["held"].as_u64().unwrap() > 0, "{p}");
    assert!(p["power_stored"].as_f64().unwrap() > 0.0, "{p}");
    // A diffuse scene: no particle record at all.
    let out = radcast(&[
        "solve",
        "scenes/cornell.toml",
        "--quality",
        "draft",
        "--stats",
        stats.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&stats).unwrap()).unwrap();
    assert!(v["stats"]["particles"].is_null());

    let exr = scratch.join("ring-flat-ref.exr");
    let out = radcast(&[
        "reference",
        "scenes/ring.toml",
        "--flat",
        "--photons",
        "200000",
        "--width",
        "40",
        "--height",
        "30",
        "-o",
        exr.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let img = radcast::imaging::read_image(&exr).unwrap();
    assert!(img.is_finite() && img.mean().max_element() > 0.0);
}

#[test]
fn bad_solver_arguments_are_errors() {
    for args in [
        &["solve", "scenes/cornell.toml", "--eps", "-1"][..],
        &["solve", "scenes/cornell.toml", "--eps", "nan"],
        &["solve", "scenes/cornell.toml", "--min-area", "-0.5"],
        &["solve", "scenes/cornell.toml", "--quality", "ultra"],
        &["solve", "scenes/cornell.toml", "--max-iterations", "0"],
        &["solve", "scenes/ring.toml", "--phi-ct", "0"],
        &["solve", "scenes/ring.toml", "--phi-ct", "inf"],
        &["solve", "scenes/ring.toml", "--particle-passes", "0"],
        &[
            "reference",
            "scenes/ring.toml",
            "--flat",
            "--photons",
            "0",
            "-o",
            "x.exr",
        ],
        &["solve", "no/such/scene.toml"],
    ] {
        let out = radcast(args);
        assert!(!out.status.success(), "{args:?} should fail");
        assert!(
            !text(&out.stderr).contains("panicked"),
            "{args:?}: {}",
            text(&out.stderr)
        );
    }
}

#[test]
fn stream_writes_identical_frames_when_deterministic() {
    let scratch = Scratch::new("stream_writes_identical_frames_when_deterministic");
    let path = scratch.join("path.txt");
    std::fs::write(
        &path,
        "# t  eye  target\n0 278 273 -800 278 273 0\n1 300 273 -700 278 273 0\n",
    )
    .unwrap();
    let run = |dir: &str| {
        let out = scratch.join(dir);
        let o = radcast(&[
            "stream",
            "scenes/cornell-glass.toml",
            "--quality",
            "draft",
            "--frames",
            "6",
            "--width",
            "32",
            "--height",
            "32",
            "--deterministic",
            "--camera-path",
            path.to_str().unwrap(),
            "--fps",
            "5",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        (0..6)
            .map(|f| std::fs::read(out.join(format!("frame-{f:05}.png"))).unwrap())
            .collect::<Vec<_>>()
    };
    let (a, b) = (run("stream-a"), run("stream-b"));
    assert_eq!(a.len(), 6);
    assert!(a == b, "deterministic streams differ");

    // Raw frames on stdout: width * height * 3 bytes each; the same with the solver in the
    // background (its threads' priority lowered, which needs no privilege).
    for split in [
        &[][..],
        &["--solver-priority", "low", "--display-threads", "2"],
    ] {
        let o = draft_stream(3, (16, 8), split);
        let e = text(&o.stderr);
        assert!(o.status.success(), "{e}");
        assert!(!e.contains("normal priority"), "{e}");
        assert_eq!(o.stdout.len(), 3 * 16 * 8 * 3);
    }

    // YUV4MPEG2: a header, then per frame "FRAME\n" and three full planes (4:4:4); the
    // stats file has one row per frame.
    let stats = scratch.join("stream-stats.csv");
    let o = draft_stream(
        2,
        (16, 8),
        &[
            "--fps",
            "25",
            "--format",
            "y4m",
            "--stats",
            stats.to_str().unwrap(),
        ],
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let header = b"YUV4MPEG2 W16 H8 F25000:1000 Ip A1:1 C444\n";
    assert!(
        o.stdout.starts_with(header),
        "{:?}",
        &o.stdout[..40.min(o.stdout.len())]
    );
    assert_eq!(o.stdout.len(), header.len() + 2 * (6 + 3 * 16 * 8));
    assert_eq!(&o.stdout[header.len()..header.len() + 6], b"FRAME\n");
    let rows = std::fs::read_to_string(&stats).unwrap();
    assert_eq!(rows.lines().count(), 3, "{rows}");
    assert!(text(&o.stderr).contains("frame time median"));

    // Without the window feature, view says how to get it (with it, tests/window.rs runs it).
    if !cfg!(feature = "window") {
        let o = radcast(&["view", "scenes/cornell.toml"]);
        assert!(!o.status.success());
        let e = text(&o.stderr);
        assert!(
            e.contains("--features window") && !e.contains("panicked"),
            "{e}"
        );
    }

    // A bad camera path names the file and the line.
    std::fs::write(&path, "0 0 0 0 0 0 1\n1 0 0 0 0 0\n").unwrap();
    let o = radcast(&[
        "stream",
        "scenes/cornell.toml",
        "--frames",
        "1",
        "--camera-path",
        path.to_str().unwrap(),
        "--out",
        scratch.join("stream-bad").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let e = text(&o.stderr);
    assert!(e.contains("path.txt:2") && !e.contains("panicked"), "{e}");
}

/// The stats mark the frames the solver ran beside, and the summary gives their frame times
/// apart: in lockstep the solver steps once a frame, so a frame is solving exactly when its
/// snapshot is older than the last.
#[test]
fn stream_stats_mark_the_frames_while_the_solver_runs() {
    let scratch = Scratch::new("stream_stats_mark_the_frames_while_the_solver_runs");
    let stats = scratch.join("solving.csv");
    let o = draft_stream(
        40,
        (16, 8),
        &["--deterministic", "--stats", stats.to_str().unwrap()],
    );
    let e = text(&o.stderr);
    assert!(o.status.success(), "{e}");
    let rows = std::fs::read_to_string(&stats).unwrap();
    let mut lines = rows.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (epoch, solving) = (col("epoch"), col("solving"));
    let rows: Vec<(u64, bool)> = lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[epoch].parse().unwrap(), f[solving] == "1")
        })
        .collect();
    let last = rows.iter().map(|r| r.0).max().unwrap();
    let ran = rows.iter().filter(|r| r.1).count();
    assert!(
        ran > 0 && ran < rows.len(),
        "the draft solve ends within 40 frames: {rows:?}"
    );
    assert!(rows.iter().all(|&(ep, s)| s == (ep < last)), "{rows:?}");
    assert!(
        e.contains(&format!(
            "{ran} frames while the solver ran, frame time median"
        )),
        "{e}"
    );
}

/// `--frame-ms` fits the samples to a frame time: a target no frame can meet leaves the
/// floor, a fifth of the budget, from the third frame on (the first two measure the
/// passes and the samples), and the summary says the target left no room; without a
/// target, or with `--deterministic`, every frame shades the whole budget; a target that
/// is not a positive number is an error.
#[test]
fn stream_fits_its_samples_to_a_frame_time() {
    let scratch = Scratch::new("stream_fits_its_samples_to_a_frame_time");
    let run = |extra: &[&str]| -> (Vec<usize>, String) {
        let stats = scratch.join(format!("paced-{}.csv", extra.len()));
        let mut args = vec!["--budget", "0.5", "--stats", stats.to_str().unwrap()];
        args.extend(extra);
        let o = draft_stream(5, (40, 25), &args);
        assert!(o.status.success(), "{}", text(&o.stderr));
        let rows = std::fs::read_to_string(&stats).unwrap();
        let mut lines = rows.lines();
        let col = lines
            .next()
            .unwrap()
            .split(',')
            .position(|c| c == "requested")
            .expect("a requested column");
        let requested = lines
            .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
            .collect();
        (requested, text(&o.stderr))
    };
    // 40 x 25 pixels, half of them a frame: 500 samples, the floor 100.
    let (whole, e) = run(&[]);
    assert_eq!(whole, vec![500; 5]);
    assert!(!e.contains("paced to"), "{e}");
    let (paced, e) = run(&["--frame-ms", "0.0001"]);
    assert_eq!(paced[2..], [100; 3]);
    assert!(
        e.contains("paced to 0.0001 ms: 100 samples a frame (median; 100 to 500)")
            && e.contains(" of 5 frames at the fewest samples"),
        "{e}"
    );
    let (lockstep, e) = run(&["--frame-ms", "0.0001", "--deterministic"]);
    assert_eq!(lockstep, vec![500; 5]);
    assert!(!e.contains("paced to"), "{e}");
    for bad in ["--frame-ms=-1", "--frame-ms=nan", "--frame-ms=inf"] {
        let o = radcast(&["stream", "scenes/cornell.toml", bad, "--out", "-"]);
        let e = text(&o.stderr);
        assert!(!o.status.success(), "{bad} should fail");
        assert!(e.contains("--frame-ms") && !e.contains("panicked"), "{e}");
    }
}
