//! Mutation fuzzing of the TOML scene files (issue 29; MGF files have their own in
//! `tests/mgf.rs`): every bundled and accuracy-suite scene, mutated a few hundred times in
//! the ways hand edits and broken tools go wrong (a number made absurd, a line dropped or
//! doubled, a byte replaced, the file cut short). Loading must never panic; an error names
//! the mutated file; a scene that loads validates, so nothing non-finite reaches a solver.

use radcast::sampling::Rng;
use radcast::scene::Scene;
use std::path::{Path, PathBuf};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The TOML scenes to mutate: those under `scenes/` and `scenes/accuracy/`.
fn scenes() -> Vec<PathBuf> {
    let mut out = Vec::new();
    for dir in ["scenes", "scenes/accuracy"] {
        let mut v: Vec<PathBuf> = std::fs::read_dir(Path::new(ROOT).join(dir))
            .expect("scene folder")
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        v.sort();
        out.extend(v);
    }
    out
}

/// One mutation of `text`, chosen by `rng`.
fn mutate(text: &str, rng: &mut Rng) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    if lines.is_empty() {
        return String::new();
    }
    let i = rng.next_u32() as usize % lines.len();
    match rng.next_u32() % 6 {
        // A number made absurd.
        0 | 1 => {
            const ABSURD: [&str; 8] = ["nan", "inf", "-inf", "1e39", "-1e39", "-1", "0", "1e-45"];
            let bad = ABSURD[rng.next_u32() as usize % ABSURD.len()];
            let line = &lines[i];
            if let Some(start) = line.find(|c: char| c.is_ascii_digit()) {
                let end = line[start..]
                    .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == '-'))
                    .map_or(line.len(), |e| start + e);
                lines[i] = format!("{}{bad}{}", &line[..start], &line[end..]);
            }
        }
        2 => {
            lines.remove(i);
        }
        3 => {
            let l = lines[i].clone();
            lines.insert(i, l);
        }
        4 => {
            let mut b = lines[i].clone().into_bytes();
            if !b.is_empty() {
                let k = rng.next_u32() as usize % b.len();
                b[k] = b"=[]\",.#x0 "[rng.next_u32() as usize % 10];
            }
            lines[i] = String::from_utf8_lossy(&b).into_owned();
        }
        _ => lines.truncate(i),
    }
    lines.join("\n")
}

#[test]
fn mutated_toml_scenes_never_panic_and_errors_name_the_file() {
    let mut rng = Rng::new(29, 1);
    let (mut loaded, mut refused) = (0, 0);
    for src in scenes() {
        let text = std::fs::read_to_string(&src).expect("scene");
        // Beside the original, so relative imports (the MGF room) still resolve.
        let name = src.file_name().expect("a file").to_string_lossy();
        let path = src.with_file_name(format!(".fuzz-{}-{name}", std::process::id()));
        for _ in 0..80 {
            std::fs::write(&path, mutate(&text, &mut rng)).expect("write mutant");
            let r = std::panic::catch_unwind(|| Scene::load(&path));
            let Ok(r) = r else {
                let _ = std::fs::remove_file(&path);
                panic!("loading a mutant of {} panicked", src.display());
            };
            match r {
                Ok(scene) => {
                    assert!(
                        scene.validate().is_ok(),
                        "{}: loaded, invalid",
                        src.display()
                    );
                    loaded += 1;
                }
                Err(e) => {
                    let msg = e.to_string();
                    assert!(msg.contains(".fuzz-"), "error without its file: {msg}");
                    refused += 1;
                }
            }
        }
        let _ = std::fs::remove_file(&path);
    }
    // Both outcomes happened: the mutations are neither all harmless nor all fatal.
    assert!(
        loaded > 0 && refused > 0,
        "{loaded} loaded, {refused} refused"
    );
}
