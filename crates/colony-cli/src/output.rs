//! Output files: every file is written to a temporary name and renamed into place, so an
//! interrupted run never leaves a truncated `summary.json` or `final.json`.

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use colony_ecs::{GrainState, SeriesRow};
use colony_kernel::Vector;
use colony_scenario::{BudStateSpec, GrainSpec, GrowthSpec};
use serde::Serialize;

use crate::CliError;

/// Writes `bytes` to `path` atomically (temporary file in the same directory, then rename).
///
/// # Errors
/// [`CliError::Io`] naming the file.
/// On failure the temporary is removed and `path` is as it was.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CliError> {
    let tmp = temporary_name(path);
    let io = |e: std::io::Error| CliError::Io(format!("{}: {e}", path.display()));
    let mut f = File::create(&tmp).map_err(io)?;
    let written = f
        .write_all(bytes)
        .and_then(|()| f.sync_all())
        .and_then(|()| {
            drop(f);
            fs::rename(&tmp, path)
        });
    if let Err(e) = written {
        let _ = fs::remove_file(&tmp);
        return Err(io(e));
    }
    Ok(())
}

/// `dir/.name.tmp.ext`: hidden, same directory (so the rename is atomic), same extension (so
/// encoders that look at it still work).
#[must_use]
pub fn temporary_name(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let (stem, ext) = match name.rsplit_once('.') {
        Some((s, e)) => (s.to_string(), format!(".{e}")),
        None => (name.clone(), String::new()),
    };
    path.with_file_name(format!(".{stem}.tmp{ext}"))
}

/// Serialises `value` as pretty JSON and writes it atomically.
///
/// # Errors
/// [`CliError::Io`] naming the file.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), CliError> {
    let mut text = serde_json::to_string_pretty(value)
        .map_err(|e| CliError::Io(format!("{}: {e}", path.display())))?;
    text.push('\n');
    write_atomic(path, text.as_bytes())
}

/// `final.json` / `last_good.json`: grains in the scenario's own `grains` format.
#[derive(Serialize)]
pub struct GrainsFile {
    /// 2 or 3.
    pub dimension: usize,
    /// Time of the state (use as `time.t_start` to continue from it).
    pub time: f64,
    /// Grains, in id order.
    pub grains: Vec<GrainSpec>,
}

impl GrainsFile {
    /// The file for `grains` at time `time`.
    #[must_use]
    pub fn new<V: Vector>(time: f64, grains: &[GrainState<V>]) -> Self {
        Self {
            dimension: V::DIM,
            time,
            grains: grains.iter().map(grain_spec).collect(),
        }
    }
}

fn grain_spec<V: Vector>(g: &GrainState<V>) -> GrainSpec {
    GrainSpec {
        id: Some(g.id),
        position: g.position.to_vec(),
        velocity: Some(g.velocity.to_vec()),
        radius: g.radius,
        mass: Some(g.mass),
        growth: g.growth.map(|law| GrowthSpec {
            birth_time: law.birth_time,
            mature_time: law.mature_time,
            max_radius: law.max_radius,
            initial_radius: Some(law.initial_radius),
        }),
        parent: g.parent,
        generation: g.generation,
        birth_time: g.birth_time,
        bud_state: g.bud_state.map(|b| BudStateSpec {
            buds: b.buds,
            last_site: b.last_site.map(Vector::to_vec),
            axis: b.axis.map(Vector::to_vec),
            next_time: g.next_bud_time,
        }),
    }
}

/// `series.csv`, streamed to a temporary file and renamed into place by [`Self::finish`].
///
/// Dropped unfinished (a run that ends on an error), it is put in place with the rows written
/// so far, or, if that fails too (a full disk), its temporary is removed. A killed process
/// leaves the temporary, which `colony resume` reads.
pub struct SeriesWriter {
    path: PathBuf,
    tmp: PathBuf,
    /// `None` once finished.
    out: Option<BufWriter<File>>,
    rows: u64,
}

impl Drop for SeriesWriter {
    fn drop(&mut self) {
        if let Some(out) = self.out.take()
            && Self::put_in_place(out, &self.tmp, &self.path).is_err()
        {
            let _ = fs::remove_file(&self.tmp);
        }
    }
}

const AXES: [&str; 3] = ["x", "y", "z"];

impl SeriesWriter {
    /// Creates the file and writes the header for dimension `V` and `tracked` grains.
    ///
    /// # Errors
    /// [`CliError::Io`] naming the file.
    pub fn create<V: Vector>(path: &Path, tracked: usize) -> Result<Self, CliError> {
        let mut w = Self::open(path)?;
        let axes = &AXES[..V::DIM];
        let mut cols: Vec<String> = ["step", "t", "grains", "mass"].map(String::from).to_vec();
        cols.extend(axes.iter().map(|a| format!("com_{a}")));
        cols.extend(axes.iter().map(|a| format!("momentum_{a}")));
        cols.push("max_overlap".into());
        cols.push("iterations".into());
        for k in 0..tracked {
            cols.push(format!("g{k}_r"));
            cols.extend(axes.iter().map(|a| format!("g{k}_{a}")));
            cols.extend(axes.iter().map(|a| format!("g{k}_u{a}")));
            cols.extend(axes.iter().map(|a| format!("g{k}_v{a}")));
        }
        w.line(&cols.join(","))?;
        Ok(w)
    }

    /// A writer whose file starts with `lines` (a header and earlier rows, verbatim).
    ///
    /// # Errors
    /// [`CliError::Io`] naming the file.
    pub fn create_with_lines(path: &Path, lines: &[&str]) -> Result<Self, CliError> {
        let mut w = Self::open(path)?;
        for l in lines {
            w.line(l)?;
        }
        w.rows = lines.len().saturating_sub(1) as u64;
        Ok(w)
    }

    /// An empty writer on the temporary of `path`.
    fn open(path: &Path) -> Result<Self, CliError> {
        let tmp = temporary_name(path);
        let file =
            File::create(&tmp).map_err(|e| CliError::Io(format!("{}: {e}", path.display())))?;
        Ok(Self {
            path: path.to_path_buf(),
            tmp,
            out: Some(BufWriter::new(file)),
            rows: 0,
        })
    }

    /// Data rows written so far.
    #[must_use]
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Pushes buffered rows to the file (so a checkpoint's row count is on disk).
    ///
    /// # Errors
    /// [`CliError::Io`] naming the file.
    pub fn flush(&mut self) -> Result<(), CliError> {
        self.writer()
            .flush()
            .map_err(|e| CliError::Io(format!("{}: {e}", self.path.display())))
    }

    fn writer(&mut self) -> &mut BufWriter<File> {
        self.out
            .as_mut()
            .expect("a series writer is used only until finished")
    }

    fn line(&mut self, s: &str) -> Result<(), CliError> {
        writeln!(self.writer(), "{s}")
            .map_err(|e| CliError::Io(format!("{}: {e}", self.path.display())))
    }

    /// Appends rows.
    ///
    /// # Errors
    /// [`CliError::Io`] naming the file.
    pub fn write<V: Vector>(&mut self, rows: &[SeriesRow<V>]) -> Result<(), CliError> {
        for row in rows {
            let s = &row.stats;
            let mut f: Vec<String> = vec![
                row.step.to_string(),
                num(row.time),
                s.grains.to_string(),
                num(s.mass),
            ];
            f.extend(s.centre_of_mass.to_vec().into_iter().map(num));
            f.extend(s.momentum.to_vec().into_iter().map(num));
            f.push(num(s.max_overlap));
            f.push(row.iterations.to_string());
            for g in &row.tracked {
                f.push(num(g.radius));
                f.extend(g.position.to_vec().into_iter().map(num));
                f.extend(g.induced_velocity.to_vec().into_iter().map(num));
                f.extend(g.velocity.to_vec().into_iter().map(num));
            }
            self.line(&f.join(","))?;
            self.rows += 1;
        }
        Ok(())
    }

    /// Flushes, syncs and renames the file into place.
    ///
    /// # Errors
    /// [`CliError::Io`] naming the file.
    /// On failure the writer is dropped: see [`SeriesWriter`].
    pub fn finish(mut self) -> Result<(), CliError> {
        let out = self.out.take().expect("finished once");
        Self::put_in_place(out, &self.tmp, &self.path)
            .map_err(|e| CliError::Io(format!("{}: {e}", self.path.display())))
            .inspect_err(|_| {
                let _ = fs::remove_file(&self.tmp);
            })
    }

    fn put_in_place(out: BufWriter<File>, tmp: &Path, path: &Path) -> std::io::Result<()> {
        let file = out
            .into_inner()
            .map_err(std::io::IntoInnerError::into_error)?;
        file.sync_all()?;
        fs::rename(tmp, path)
    }
}

/// A number as CSV text: shortest round-trip form; non-finite values never reach a file (the
/// run stops before), but would be written empty rather than as `NaN`.
#[must_use]
pub fn num(x: f64) -> String {
    if !x.is_finite() {
        String::new()
    } else if x == 0.0 || (1e-4..1e15).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}
