//! The study as independent jobs: select points, run one and write its row, read rows
//! back, and run many as child processes a few at a time (what a single `sphlab
//! tradeoff` does; a cluster's batch system does the same with `--point K`).
//!
//! Rows live in `DIR/rows/K.json`, one file per point, written whole to a temporary
//! name and renamed, so a reader never sees half a row and jobs on a shared file system
//! never write the same file.

use super::{Family, Mode, Point, Row, plan, run_point};
use crate::kernel::Kernel;
use crate::scheme::Scheme;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// A problem with the study's input or its row files.
#[derive(Debug, thiserror::Error)]
pub enum BatchError {
    /// A point number outside the plan.
    #[error("--point {id}: the {mode} study has points 0 to {last}")]
    NoSuchPoint {
        /// The number given.
        id: usize,
        /// The mode.
        mode: &'static str,
        /// The last point.
        last: usize,
    },
    /// A row file could not be read or parsed.
    #[error("{path}: {reason}")]
    BadRow {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// Rows of different modes in one directory.
    #[error("{dir}: holds rows of the quick and of the full study; collect one mode per directory")]
    MixedModes {
        /// The directory.
        dir: PathBuf,
    },
    /// No rows to collect.
    #[error("{dir}: no rows (expected rows/K.json files written by `sphlab tradeoff --point K`)")]
    NoRows {
        /// The directory.
        dir: PathBuf,
    },
    /// A file or directory could not be written.
    #[error("{path}: {reason}")]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// A child process failed.
    #[error("point {id} failed: {reason}")]
    Child {
        /// The point.
        id: usize,
        /// Its exit status and the end of its error output.
        reason: String,
    },
}

/// Which points to run: every listed family, scheme and kernel (None: all).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Filter {
    /// Cases.
    pub families: Option<Vec<Family>>,
    /// Schemes.
    pub schemes: Option<Vec<Scheme>>,
    /// Kernels.
    pub kernels: Option<Vec<Kernel>>,
}

impl Filter {
    /// True when the point is selected.
    pub fn admits(&self, p: &Point) -> bool {
        self.families.as_ref().is_none_or(|f| f.contains(&p.family))
            && self.schemes.as_ref().is_none_or(|s| s.contains(&p.scheme))
            && self.kernels.as_ref().is_none_or(|k| k.contains(&p.kernel))
    }
}

/// The selected points of a mode's plan (their numbers are the plan's).
pub fn select(mode: Mode, filter: &Filter) -> Vec<Point> {
    plan(mode)
        .into_iter()
        .filter(|p| filter.admits(p))
        .collect()
}

/// The point numbered `id` in a mode's plan.
pub fn point(mode: Mode, id: usize) -> Result<Point, BatchError> {
    let p = plan(mode);
    p.get(id).copied().ok_or(BatchError::NoSuchPoint {
        id,
        mode: mode.name(),
        last: p.len() - 1,
    })
}

/// Where point `id`'s row goes under `dir`.
pub fn row_path(dir: &Path, id: usize) -> PathBuf {
    dir.join("rows").join(format!("{id}.json"))
}

fn write_err(path: &Path, e: impl std::fmt::Display) -> BatchError {
    BatchError::Write {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}

/// Write a row under `dir` (atomically: a temporary file renamed).
pub fn write_row(dir: &Path, row: &Row) -> Result<PathBuf, BatchError> {
    let path = row_path(dir, row.point.id);
    let parent = path.parent().expect("rows/ is a parent");
    std::fs::create_dir_all(parent).map_err(|e| write_err(parent, e))?;
    let tmp = path.with_extension(format!("json.{}.tmp", std::process::id()));
    let json = serde_json::to_string_pretty(row).map_err(|e| write_err(&path, e))?;
    std::fs::write(&tmp, json).map_err(|e| write_err(&tmp, e))?;
    std::fs::rename(&tmp, &path).map_err(|e| write_err(&path, e))?;
    Ok(path)
}

/// Run point `id` of a mode on `threads` threads in this process and write its row.
pub fn run_and_write(
    mode: Mode,
    id: usize,
    threads: usize,
    dir: &Path,
) -> Result<(Row, PathBuf), BatchError> {
    let p = point(mode, id)?;
    let row = run_point(mode, &p, threads, true);
    let path = write_row(dir, &row)?;
    Ok((row, path))
}

/// Read every row under `dir` (`dir/rows/*.json`), sorted by point number. All rows
/// must be of one mode.
pub fn read_rows(dir: &Path) -> Result<Vec<Row>, BatchError> {
    let rows_dir = dir.join("rows");
    let entries = std::fs::read_dir(&rows_dir).map_err(|_| BatchError::NoRows {
        dir: dir.to_path_buf(),
    })?;
    let mut rows = Vec::new();
    for e in entries {
        let path = e
            .map_err(|e| BatchError::BadRow {
                path: rows_dir.clone(),
                reason: e.to_string(),
            })?
            .path();
        if path.extension().is_none_or(|x| x != "json") {
            continue;
        }
        let text = std::fs::read_to_string(&path).map_err(|e| BatchError::BadRow {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        let row: Row = serde_json::from_str(&text).map_err(|e| BatchError::BadRow {
            path: path.clone(),
            reason: format!("not a row of `sphlab tradeoff --point` ({e})"),
        })?;
        rows.push(row);
    }
    if rows.is_empty() {
        return Err(BatchError::NoRows {
            dir: dir.to_path_buf(),
        });
    }
    if rows.iter().any(|r| r.mode != rows[0].mode) {
        return Err(BatchError::MixedModes {
            dir: dir.to_path_buf(),
        });
    }
    rows.sort_by_key(|r| r.point.id);
    rows.dedup_by_key(|r| r.point.id);
    Ok(rows)
}

fn fmt_duration(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    if s >= 3600 {
        format!("{}h{:02}m", s / 3600, (s % 3600) / 60)
    } else if s >= 60 {
        format!("{}m{:02}s", s / 60, s % 60)
    } else {
        format!("{s}s")
    }
}

/// Run `points` as child processes of `exe` (`exe tradeoff [--quick] --point K --out DIR
/// --threads T`), `jobs` at a time, the heaviest first; with `progress`, a line on stderr
/// with the points done, the time spent and an estimate of the time left (from the
/// points' estimated work). Returns the rows, sorted by point number.
pub fn run_children(
    exe: &Path,
    mode: Mode,
    points: &[Point],
    dir: &Path,
    jobs: usize,
    threads: usize,
    progress: bool,
) -> Result<Vec<Row>, BatchError> {
    std::fs::create_dir_all(dir.join("rows")).map_err(|e| write_err(dir, e))?;
    let mut order: Vec<Point> = points.to_vec();
    order.sort_by(|a, b| b.weight(mode).total_cmp(&a.weight(mode)));
    let total_weight: f64 = order.iter().map(|p| p.weight(mode)).sum();
    let next = AtomicUsize::new(0);
    let done = Mutex::new((0usize, 0.0f64));
    let failure: Mutex<Option<BatchError>> = Mutex::new(None);
    let start = Instant::now();
    let terminal = std::io::stderr().is_terminal();
    // a terminal gets one line rewritten at most 4 times a second; a log, a line every 30 s
    let every = if terminal { 0.25 } else { 30.0 };
    let last = Mutex::new(f64::NEG_INFINITY);
    let report = |d: usize, w: f64| {
        if !progress {
            return;
        }
        let elapsed = start.elapsed().as_secs_f64();
        {
            let mut l = last.lock().expect("not poisoned");
            if elapsed - *l < every && d < order.len() {
                return;
            }
            *l = elapsed;
        }
        let left = if w > 0.0 {
            elapsed * (total_weight - w) / w
        } else {
            f64::NAN
        };
        let eta = if left.is_finite() {
            format!(", about {} left", fmt_duration(left))
        } else {
            String::new()
        };
        let share = (w / total_weight.max(1e-300)).clamp(0.0, 1.0);
        let filled = (share * 24.0).round() as usize;
        let line = format!(
            "tradeoff [{}{}] {d}/{} points ({:.0}% of the work), {} elapsed{eta}",
            "#".repeat(filled),
            ".".repeat(24 - filled),
            order.len(),
            100.0 * share,
            fmt_duration(elapsed)
        );
        // a closed stderr (the reader gone) is no failure of the study
        let mut e = std::io::stderr();
        let _ = if terminal {
            write!(e, "\r{line}    ")
        } else {
            writeln!(e, "{line}")
        };
    };
    std::thread::scope(|s| {
        for _ in 0..jobs.max(1) {
            s.spawn(|| {
                loop {
                    if failure.lock().expect("not poisoned").is_some() {
                        return;
                    }
                    let k = next.fetch_add(1, Ordering::SeqCst);
                    let Some(p) = order.get(k) else { return };
                    let mut cmd = Command::new(exe);
                    cmd.arg("tradeoff");
                    if mode == Mode::Quick {
                        cmd.arg("--quick");
                    }
                    cmd.args(["--point", &p.id.to_string(), "--out"])
                        .arg(dir)
                        .args(["--threads", &threads.to_string()])
                        .stdin(Stdio::null())
                        .stdout(Stdio::null())
                        .stderr(Stdio::piped());
                    let result = cmd.output();
                    let ok = matches!(&result, Ok(o) if o.status.success());
                    if !ok {
                        let reason = match result {
                            Ok(o) => {
                                let err = String::from_utf8_lossy(&o.stderr);
                                let tail: Vec<&str> = err.lines().rev().take(3).collect();
                                format!(
                                    "{}: {}",
                                    o.status,
                                    tail.into_iter().rev().collect::<Vec<_>>().join(" / ")
                                )
                            }
                            Err(e) => format!("cannot start {}: {e}", exe.display()),
                        };
                        *failure.lock().expect("not poisoned") =
                            Some(BatchError::Child { id: p.id, reason });
                        return;
                    }
                    let mut d = done.lock().expect("not poisoned");
                    d.0 += 1;
                    d.1 += p.weight(mode);
                    report(d.0, d.1);
                }
            });
        }
    });
    if progress && terminal {
        let _ = writeln!(std::io::stderr());
    }
    if let Some(e) = failure.into_inner().expect("not poisoned") {
        return Err(e);
    }
    let ids: Vec<usize> = points.iter().map(|p| p.id).collect();
    let rows: Vec<Row> = read_rows(dir)?
        .into_iter()
        .filter(|r| ids.contains(&r.point.id) && r.mode == mode)
        .collect();
    Ok(rows)
}
