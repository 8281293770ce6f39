//! Intel Embree 4 as a contender, out of process: `benches/embree_peers.py`
//! (the Python package `embreex`, and `embree_direct.c` on the library
//! embreex ships), pinned to one CPU with `taskset`, started once per scene
//! and asked over a pipe to trace one pass of a ray set at a time, so that
//! Embree takes its turn in the bench's interleaved repeats like every
//! other row. Optional: without Python, embreex or taskset the bench says
//! so and goes on.

use std::cell::RefCell;
use std::io::{BufRead as _, BufReader, Write as _};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::rc::Rc;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use protocol::read_hits_for;
use serde_json::{Value, json};

use crate::contender::{Contender, Pass, RaySet};

/// What the script reports once it has loaded and built the scene.
pub struct Ready {
    pub version: String,
    pub triangles: usize,
    /// The script's OBJ load (Python and numpy; not comparable with a
    /// compiled loader).
    pub load_ms: f64,
    /// Build (commit) time of embreex's scene and of the C scene, pinned
    /// to one CPU.
    pub build_ms: f64,
    pub build_ms_c: f64,
    /// Bytes Embree holds for the scene, and how they were measured.
    pub bytes: usize,
    pub bytes_from: String,
    /// The APIs it can time: "embreex", "c1", "c4", "c8", "c16".
    pub apis: Vec<String>,
    /// ns per ray of embreex's loop and of the C loop on a scene every ray
    /// misses.
    pub overhead_embreex_ns: Option<f64>,
    pub overhead_c1_ns: Option<f64>,
    /// The script's peak resident bytes once the scene is built.
    pub peak_rss: usize,
    /// The CPU it runs on, if pinned.
    pub cpu: Option<usize>,
    pub notes: Vec<String>,
}

/// The running script.
pub struct Embree {
    child: Child,
    stdin: Option<ChildStdin>,
    stdout: BufReader<ChildStdout>,
    pub ready: Ready,
    work: PathBuf,
}

/// The script, beside the bench's sources.
fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("embree_peers.py")
}

/// The last CPU this process may run on (from `/proc/self/status`), the
/// one the script is pinned to.
fn last_cpu() -> Option<usize> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let list = status
        .lines()
        .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))?;
    list.trim()
        .rsplit([',', '-'])
        .next()
        .and_then(|s| s.trim().parse().ok())
}

fn have(program: &str) -> bool {
    Command::new(program)
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok()
}

impl Embree {
    /// Starts the script on `obj` and waits until it has built the scene.
    /// `Err` says why Embree is not measured (a note for the report, not a
    /// failure of the bench).
    pub fn start(obj: &Path, work: &Path) -> Result<Embree> {
        let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
        if !have(&python) {
            bail!("no `{python}` (set PYTHON to a Python 3 with embreex and numpy)");
        }
        let cpu = last_cpu().filter(|_| have("taskset"));
        let mut cmd = match cpu {
            Some(c) => {
                let mut cmd = Command::new("taskset");
                cmd.args(["-c", &c.to_string(), &python]);
                cmd
            }
            None => Command::new(&python),
        };
        cmd.arg(script())
            .arg(obj)
            .arg("--work")
            .arg(work)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit());
        let mut child = cmd.spawn().context("starting embree_peers.py")?;
        let stdin = child.stdin.take();
        let stdout = BufReader::new(child.stdout.take().context("the script's stdout")?);
        let mut embree = Embree {
            child,
            stdin,
            stdout,
            ready: Ready {
                version: String::new(),
                triangles: 0,
                load_ms: f64::NAN,
                build_ms: f64::NAN,
                build_ms_c: f64::NAN,
                bytes: 0,
                bytes_from: String::new(),
                apis: Vec::new(),
                overhead_embreex_ns: None,
                overhead_c1_ns: None,
                peak_rss: 0,
                cpu,
                notes: Vec::new(),
            },
            work: work.to_path_buf(),
        };
        let v = embree.answer()?;
        if v["ready"] != Value::Bool(true) {
            bail!(
                "{}",
                v["error"]
                    .as_str()
                    .unwrap_or("embree_peers.py did not start")
            );
        }
        let r = &mut embree.ready;
        r.version = v["embree"].as_str().unwrap_or("?").to_string();
        r.triangles = v["triangles"].as_u64().unwrap_or(0) as usize;
        r.load_ms = v["load_ms"].as_f64().unwrap_or(f64::NAN);
        r.build_ms = v["build_ms"].as_f64().unwrap_or(f64::NAN);
        r.build_ms_c = v["build_ms_c"].as_f64().unwrap_or(f64::NAN);
        r.bytes = v["bytes"].as_u64().unwrap_or(0) as usize;
        r.bytes_from = v["bytes_from"].as_str().unwrap_or("?").to_string();
        r.apis = strings(&v["apis"]);
        r.overhead_embreex_ns = v["overhead"]["embreex_ns_per_ray"].as_f64();
        r.overhead_c1_ns = v["overhead"]["c1_ns_per_ray"].as_f64();
        r.notes = strings(&v["notes"]);
        r.peak_rss = v["peak_rss"].as_u64().unwrap_or(0) as usize;
        if cpu.is_none() {
            r.notes
                .push("not pinned (no taskset): Embree builds with every CPU".into());
        }
        Ok(embree)
    }

    /// The next JSON line from the script.
    fn answer(&mut self) -> Result<Value> {
        let mut line = String::new();
        let n = self
            .stdout
            .read_line(&mut line)
            .context("reading from embree_peers.py")?;
        if n == 0 {
            bail!("embree_peers.py ended (see its error above)");
        }
        serde_json::from_str(&line).with_context(|| format!("embree_peers.py said {line:?}"))
    }

    /// One pass of `api` over the ray file `rays`; with `hits`, the hit
    /// file it writes.
    fn pass(
        &mut self,
        api: &str,
        rays: &Path,
        occluded: bool,
        hits: Option<&Path>,
    ) -> Result<Duration> {
        let cmd = json!({"api": api, "rays": rays, "occluded": occluded, "hits": hits});
        let stdin = self.stdin.as_mut().context("embree_peers.py's stdin")?;
        writeln!(stdin, "{cmd}").context("writing to embree_peers.py")?;
        stdin.flush().context("writing to embree_peers.py")?;
        let v = self.answer()?;
        if let Some(e) = v["error"].as_str() {
            bail!("embree_peers.py: {e}");
        }
        let s = v["seconds"]
            .as_f64()
            .with_context(|| format!("embree_peers.py said {v}"))?;
        Ok(Duration::from_secs_f64(s.max(0.0)))
    }
}

fn strings(v: &Value) -> Vec<String> {
    v.as_array()
        .map(|a| {
            a.iter()
                .filter_map(|s| s.as_str().map(str::to_string))
                .collect()
        })
        .unwrap_or_default()
}

impl Drop for Embree {
    fn drop(&mut self) {
        // End of input ends the script.
        drop(self.stdin.take());
        let _ = self.child.wait();
    }
}

/// The report's name of an API's row.
pub fn row_name(api: &str) -> String {
    match api {
        "embreex" => "Embree 1-ray (embreex loop)".into(),
        "c1" => "Embree 1-ray (C loop)".into(),
        w => format!("Embree {}-ray packets (C)", w.trim_start_matches('c')),
    }
}

/// One API of the script, as a row of the bench: runs on one thread only.
pub struct EmbreeRow {
    pub embree: Rc<RefCell<Embree>>,
    pub api: String,
}

impl Contender for EmbreeRow {
    fn pass(
        &mut self,
        set: &RaySet,
        pool: &rayon::ThreadPool,
        want_hits: bool,
    ) -> Result<Option<Pass>> {
        if pool.current_num_threads() != 1 {
            return Ok(None);
        }
        let rays = set
            .file
            .as_deref()
            .context("the ray set was not written to a file")?;
        let mut embree = self.embree.borrow_mut();
        let hits_path = want_hits.then(|| embree.work.join(format!("{}.hits", self.api)));
        let time = embree.pass(&self.api, rays, set.occlusion, hits_path.as_deref())?;
        let hits = match &hits_path {
            Some(p) => {
                let h = read_hits_for(p, set.rays.len())?;
                let _ = std::fs::remove_file(p);
                Some(h)
            }
            None => None,
        };
        Ok(Some(Pass { time, hits }))
    }
}
