//! Saved solutions: a converged radiosity snapshot in a file, so that a scene is solved once
//! and rendered anywhere (`radcast solve --save`, then `render`/`stream`/`view --solution`).
//!
//! A solution file is a fixed header and a payload:
//!
//! | bytes | what |
//! |---|---|
//! | 0..8 | magic, `RADCSOL` and a zero byte |
//! | 8..12 | format version, u32 little-endian ([`FORMAT_VERSION`]) |
//! | 12..20 | payload length in bytes, u64 little-endian |
//! | 20..24 | CRC-32 (IEEE) of the payload, u32 little-endian |
//! | 24.. | payload: a [`Solution`] in postcard's wire format |
//!
//! The payload holds what rendering needs and what tells whether it fits a scene: the
//! [`Snapshot`] (leaf radiances, the particles' contribution included as the solver deposited
//! it, and the display grids of its reconstruction, so a load does not rebuild them), the
//! solver's parameters as JSON (a record of how it was made), the SHA-256 of the scene's text
//! and of every file it imports ([`scene_hash`]), and the radcast version that wrote it.
//!
//! Postcard, because its wire format is specified and stable since 1.0, it is actively kept,
//! and its floats are fixed little-endian bytes: a load gives back the exact bits, so saving a
//! loaded solution gives the same file. CRC-32 (crc32fast, already in the tree through PNG)
//! because the checksum guards against accidents (a short copy, a flipped bit), not against
//! forgery: it catches every burst of up to 32 flipped bits and runs at memory speed.
//!
//! Invariants: [`decode`] returns a snapshot only when the magic, the version, the length and
//! the checksum are right, the payload decodes exactly to its end and the snapshot passes
//! [`Snapshot::check`]; [`load_for`] also requires the scene's hash and object count. Every
//! other case is a [`SolutionError`] naming the file, never a panic.

use crate::radiosity::Snapshot;
use crate::scene::Scene;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::fmt;
use std::path::{Path, PathBuf};

/// The file's first bytes.
pub const MAGIC: [u8; 8] = *b"RADCSOL\0";
/// The version of the layout and the payload this radcast reads and writes. Bump it whenever
/// [`Solution`] or anything it holds changes shape.
pub const FORMAT_VERSION: u32 = 1;
/// Bytes before the payload.
pub const HEADER_LEN: usize = 24;

/// What a solution file holds.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Solution {
    /// The radcast version that wrote it (`CARGO_PKG_VERSION`).
    pub radcast_version: String,
    /// [`scene_hash`] of the scene it solves.
    pub scene_hash: [u8; 32],
    /// The solver's parameters, as the `--stats` files print them (JSON).
    pub params: String,
    /// The converged solution with its display grids.
    pub snapshot: Snapshot,
}

impl Solution {
    /// A solution of the scene whose hash is `scene_hash`, written by this radcast.
    pub fn new(snapshot: Snapshot, scene_hash: [u8; 32], params: String) -> Self {
        Solution {
            radcast_version: env!("CARGO_PKG_VERSION").to_string(),
            scene_hash,
            params,
            snapshot,
        }
    }
}

/// Why a solution file could not be used; shown as `FILE: what is wrong`.
#[derive(Debug)]
pub struct SolutionError {
    /// The solution file.
    pub file: PathBuf,
    /// What is wrong.
    pub problem: Problem,
}

/// What is wrong with a solution file.
#[derive(Debug)]
pub enum Problem {
    /// The file (or, for [`Problem::SceneFile`], the scene) could not be read or written.
    Io(std::io::Error),
    /// A file the scene imports could not be read while hashing it.
    SceneFile(PathBuf, std::io::Error),
    /// The file does not start with [`MAGIC`].
    NotASolution,
    /// The file ends inside its header (it holds this many bytes).
    HeaderCut(usize),
    /// Another format version.
    Version(u32),
    /// Shorter than its header says.
    Truncated {
        /// Payload bytes the header announces.
        expected: u64,
        /// Payload bytes present.
        found: u64,
    },
    /// Longer than its header says.
    Trailing(u64),
    /// The payload's checksum differs from the header's.
    Checksum {
        /// The header's.
        expected: u32,
        /// The payload's.
        found: u32,
    },
    /// The checksum is right but the payload does not decode to a valid solution.
    Corrupt(String),
    /// The solution could not be serialised (a type postcard cannot represent).
    Encode(String),
    /// The solution is of another scene.
    OtherScene {
        /// The scene file it was checked against.
        scene: PathBuf,
        /// Why it does not fit.
        why: String,
    },
}

impl fmt::Display for SolutionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let file = self.file.display();
        match &self.problem {
            Problem::Io(e) => write!(f, "{file}: {e}"),
            Problem::SceneFile(p, e) => {
                write!(
                    f,
                    "{file}: cannot read {} to hash the scene: {e}",
                    p.display()
                )
            }
            Problem::NotASolution => write!(
                f,
                "{file}: not a radcast solution (it does not start with the solution file's \
                 magic bytes; `radcast solve SCENE --save FILE` writes one)"
            ),
            Problem::Version(v) => write!(
                f,
                "{file}: a solution of format version {v}, and this radcast reads version \
                 {FORMAT_VERSION}: solve the scene again with `radcast solve SCENE --save FILE`"
            ),
            Problem::HeaderCut(n) => write!(
                f,
                "{file}: truncated: {n} bytes, shorter than the {HEADER_LEN}-byte header"
            ),
            Problem::Encode(m) => write!(f, "{file}: cannot serialise the solution: {m}"),
            Problem::Truncated { expected, found } => write!(
                f,
                "{file}: truncated: the header announces {expected} bytes of solution and the \
                 file holds {found}"
            ),
            Problem::Trailing(n) => write!(
                f,
                "{file}: corrupted: {n} bytes after the end of the solution"
            ),
            Problem::Checksum { expected, found } => write!(
                f,
                "{file}: corrupted: the contents' checksum is {found:08x}, the header says \
                 {expected:08x}"
            ),
            Problem::Corrupt(m) => write!(f, "{file}: corrupted: {m}"),
            Problem::OtherScene { scene, why } => write!(
                f,
                "{file}: not a solution of {} ({why}): solve it with `radcast solve {} --save \
                 FILE`",
                scene.display(),
                scene.display()
            ),
        }
    }
}

impl std::error::Error for SolutionError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.problem {
            Problem::Io(e) | Problem::SceneFile(_, e) => Some(e),
            _ => None,
        }
    }
}

fn error(file: &Path, problem: Problem) -> SolutionError {
    SolutionError {
        file: file.to_path_buf(),
        problem,
    }
}

/// The bytes of a solution file holding `s`. Postcard fails only on a type it cannot
/// represent (none here: the error is for a future field that would be one).
pub fn encode(s: &Solution) -> Result<Vec<u8>, postcard::Error> {
    let payload = postcard::to_allocvec(s)?;
    let mut out = Vec::with_capacity(HEADER_LEN + payload.len());
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    out.extend_from_slice(&payload);
    Ok(out)
}

/// Reads the bytes of a solution file; `file` names it in errors.
pub fn decode(bytes: &[u8], file: &Path) -> Result<Solution, SolutionError> {
    let err = |p| error(file, p);
    if bytes.len() < MAGIC.len() || bytes[..MAGIC.len()] != MAGIC {
        return Err(err(Problem::NotASolution));
    }
    let word = |at: usize, n: usize| bytes.get(at..at + n);
    // The version comes first: another version may lay out the rest differently.
    let Some(v) = word(8, 4) else {
        return Err(err(Problem::HeaderCut(bytes.len())));
    };
    let version = u32::from_le_bytes([v[0], v[1], v[2], v[3]]);
    if version != FORMAT_VERSION {
        return Err(err(Problem::Version(version)));
    }
    let (Some(len), Some(crc)) = (word(12, 8), word(20, 4)) else {
        return Err(err(Problem::HeaderCut(bytes.len())));
    };
    let expected = u64::from_le_bytes(len.try_into().unwrap_or_default());
    let crc = u32::from_le_bytes(crc.try_into().unwrap_or_default());
    let payload = &bytes[HEADER_LEN..];
    let found = payload.len() as u64;
    if found < expected {
        return Err(err(Problem::Truncated { expected, found }));
    }
    if found > expected {
        return Err(err(Problem::Trailing(found - expected)));
    }
    let sum = crc32fast::hash(payload);
    if sum != crc {
        return Err(err(Problem::Checksum {
            expected: crc,
            found: sum,
        }));
    }
    let (s, rest) = postcard::take_from_bytes::<Solution>(payload).map_err(|e| {
        err(Problem::Corrupt(format!(
            "the payload does not decode: {e}"
        )))
    })?;
    if !rest.is_empty() {
        return Err(err(Problem::Corrupt(format!(
            "{} bytes of payload past the solution",
            rest.len()
        ))));
    }
    s.snapshot
        .check()
        .map_err(|m| err(Problem::Corrupt(format!("the snapshot is malformed: {m}"))))?;
    Ok(s)
}

/// Writes `s` to `file`, through a temporary file beside it renamed into place
/// ([`crate::imaging::write_atomic`]), so that a reader never sees half a solution and a
/// failed write leaves the old file.
pub fn save(s: &Solution, file: &Path) -> Result<(), SolutionError> {
    let bytes = encode(s).map_err(|e| error(file, Problem::Encode(e.to_string())))?;
    crate::imaging::write_atomic(file, |w| std::io::Write::write_all(w, &bytes))
        .map_err(|e| error(file, Problem::Io(e)))
}

/// The largest solution file read: a bound, so that `/dev/zero` or a runaway file is an
/// error rather than an allocation failure (the Soda Shoppe's is under a megabyte).
pub const MAX_SOLUTION_BYTES: u64 = 4 << 30;

/// Reads and checks the solution file `file` (a regular file of at most
/// [`MAX_SOLUTION_BYTES`]).
pub fn load(file: &Path) -> Result<Solution, SolutionError> {
    let bytes = crate::imaging::io::read_capped(file, MAX_SOLUTION_BYTES)
        .map_err(|e| error(file, Problem::Io(e)))?;
    decode(&bytes, file)
}

/// Reads `file` and checks that it solves `scene`, loaded from `scene_path`: the same
/// [`scene_hash`] and as many objects.
pub fn load_for(file: &Path, scene_path: &Path, scene: &Scene) -> Result<Solution, SolutionError> {
    let s = load(file)?;
    let hash = scene_hash(scene_path).map_err(|(p, e)| error(file, Problem::SceneFile(p, e)))?;
    let other = |why: String| {
        error(
            file,
            Problem::OtherScene {
                scene: scene_path.to_path_buf(),
                why,
            },
        )
    };
    if s.scene_hash != hash {
        return Err(other(format!(
            "its scene hash is {}, the scene's {}",
            hex(&s.scene_hash[..6]),
            hex(&hash[..6])
        )));
    }
    if s.snapshot.objects() != scene.objects.len() {
        return Err(other(format!(
            "it holds {} objects, the scene {}",
            s.snapshot.objects(),
            scene.objects.len()
        )));
    }
    Ok(s)
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// The SHA-256 of a scene's content: the scene file's bytes and those of every file it
/// imports (TOML `[[import]]`, MGF `i`), each once, in the order first met, each preceded by
/// its length. Paths are not hashed, so a copied scene folder keeps its hash. The error names
/// the file that could not be read.
pub fn scene_hash(path: &Path) -> Result<[u8; 32], (PathBuf, std::io::Error)> {
    let mut h = Sha256::new();
    let mut seen = std::collections::HashSet::new();
    let mut todo = vec![path.to_path_buf()];
    while let Some(p) = todo.pop() {
        let key = p.canonicalize().unwrap_or_else(|_| p.clone());
        if !seen.insert(key) {
            continue;
        }
        let bytes = crate::imaging::io::read_capped(&p, crate::imaging::io::MAX_INPUT_BYTES)
            .map_err(|e| (p.clone(), e))?;
        h.update((bytes.len() as u64).to_le_bytes());
        h.update(&bytes);
        let dir = p.parent().unwrap_or(Path::new(""));
        // Depth first in file order: push the imports reversed.
        let mut imports = imports_of(&p, &String::from_utf8_lossy(&bytes));
        imports.reverse();
        todo.extend(imports.into_iter().map(|f| dir.join(f)));
    }
    Ok(h.finalize().into())
}

/// The files `text` (the content of `path`) imports, as written (relative to its folder).
/// Text the loaders would reject imports nothing here: such a scene does not load.
fn imports_of(path: &Path, text: &str) -> Vec<String> {
    if Scene::is_mgf(path) {
        // An include is the entity `i FILE [transform]`, one a line.
        text.lines()
            .filter_map(|l| {
                let mut w = l.split('#').next().unwrap_or("").split_whitespace();
                (w.next() == Some("i")).then(|| w.next().map(str::to_string))?
            })
            .collect()
    } else {
        let Ok(t) = text.parse::<toml::Table>() else {
            return Vec::new();
        };
        t.get("import")
            .and_then(|v| v.as_array())
            .into_iter()
            .flatten()
            .filter_map(|i| i.get("file")?.as_str().map(str::to_string))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::radiosity::{Quality, Solver};
    use crate::scene::fixtures;

    fn solution() -> Solution {
        let scene = fixtures::furnace_sphere(1.0, 0.5, 8);
        let mut s = Solver::new(&scene, Quality::Draft.params(&scene)).expect("objects");
        s.solve(|_| {});
        Solution::new(s.snapshot(), [7; 32], "{}".into())
    }

    #[test]
    fn encode_decode_encode_is_the_same_bytes() {
        let a = encode(&solution()).expect("encodes");
        let back = decode(&a, Path::new("x")).expect("decodes");
        assert_eq!(encode(&back).expect("encodes"), a);
        assert_eq!(back.scene_hash, [7; 32]);
    }

    #[test]
    fn every_damage_is_its_own_error() {
        let a = encode(&solution()).expect("encodes");
        let f = Path::new("s.sol");
        let p = |b: &[u8]| decode(b, f).map(|_| ()).unwrap_err().problem;
        assert!(matches!(p(b"P6\n"), Problem::NotASolution));
        assert!(matches!(
            p(&a[..HEADER_LEN + 10]),
            Problem::Truncated { .. }
        ));
        assert!(matches!(p(&a[..10]), Problem::HeaderCut(10)));
        let mut long = a.clone();
        long.push(0);
        assert!(matches!(p(&long), Problem::Trailing(1)));
        let mut flip = a.clone();
        flip[HEADER_LEN + a.len() / 2 - 12] ^= 0x10;
        assert!(matches!(p(&flip), Problem::Checksum { .. }));
        let mut v2 = a.clone();
        v2[8] = 2;
        assert!(matches!(p(&v2), Problem::Version(2)));
        let msg = decode(&v2, f).map(|_| ()).unwrap_err().to_string();
        assert!(
            msg.starts_with("s.sol: ") && msg.contains("version 2"),
            "{msg}"
        );
    }

    /// A payload cut short but given a fresh checksum (so only the decoder can tell): an
    /// error, not a panic or a shorter snapshot.
    #[test]
    fn a_valid_checksum_over_a_bad_payload_is_corrupt() {
        let enc = encode(&solution()).expect("encodes");
        // Drop the last node's display-grid corners ([side][corner] of three f32).
        let payload = &enc[HEADER_LEN..enc.len() - 2 * 4 * 3 * 4];
        let mut f = enc[..HEADER_LEN].to_vec();
        f[12..20].copy_from_slice(&(payload.len() as u64).to_le_bytes());
        f[20..24].copy_from_slice(&crc32fast::hash(payload).to_le_bytes());
        f.extend_from_slice(payload);
        let e = decode(&f, Path::new("x")).map(|_| ()).unwrap_err();
        assert!(matches!(e.problem, Problem::Corrupt(_)), "{e}");
    }

    #[test]
    fn the_scene_hash_covers_imports() {
        let dir = std::env::temp_dir().join(format!("radcast-hash-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let scene = dir.join("s.toml");
        std::fs::write(&scene, "[[import]]\nfile = \"a.mgf\"\n").expect("write");
        std::fs::write(dir.join("a.mgf"), "i b.mgf\n").expect("write");
        std::fs::write(dir.join("b.mgf"), "# one\n").expect("write");
        let h0 = scene_hash(&scene).expect("hash");
        std::fs::write(dir.join("b.mgf"), "# two\n").expect("write");
        let h1 = scene_hash(&scene).expect("hash");
        assert_ne!(h0, h1, "an edit two imports down changes the hash");
        std::fs::remove_file(dir.join("b.mgf")).expect("rm");
        assert!(scene_hash(&scene).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
