//! `ParaView` output: VTK XML `PolyData` snapshots (`vtk/grains_NNNNNN.vtp`, one vertex per grain
//! with its data as point data) and a `colony.pvd` collection of them with their times. Open the
//! `.pvd` in `ParaView` and apply a Glyph filter (sphere, scale by `radius`, factor 2) to see the
//! colony grow. Written by hand: the format is a few XML elements, and the one VTK crate on
//! crates.io pulls in far more than this needs.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use colony_ecs::GrainState;
use colony_kernel::Vector;

use crate::CliError;
use crate::output::{num, write_atomic};

/// The `.vtp` text for `grains`.
#[must_use]
pub fn polydata<V: Vector>(grains: &[GrainState<V>]) -> String {
    let n = grains.len();
    let mut s = String::with_capacity(128 * n + 1024);
    let w = &mut s;
    let line = |w: &mut String, text: &str| {
        w.push_str(text);
        w.push('\n');
    };
    line(w, r#"<?xml version="1.0"?>"#);
    line(
        w,
        r#"<VTKFile type="PolyData" version="0.1" byte_order="LittleEndian">"#,
    );
    line(w, "  <PolyData>");
    writeln!(
        w,
        r#"    <Piece NumberOfPoints="{n}" NumberOfVerts="{n}" NumberOfLines="0" NumberOfStrips="0" NumberOfPolys="0">"#
    )
    .expect("write to String");
    line(
        w,
        r#"      <PointData Scalars="radius" Vectors="velocity">"#,
    );
    let array = |w: &mut String,
                 ty: &str,
                 name: &str,
                 comps: usize,
                 values: &mut dyn Iterator<Item = String>| {
        writeln!(
            w,
            r#"        <DataArray type="{ty}" Name="{name}" NumberOfComponents="{comps}" format="ascii">"#
        )
        .expect("write to String");
        let joined: Vec<String> = values.collect();
        w.push_str("          ");
        w.push_str(&joined.join(" "));
        w.push('\n');
        line(w, "        </DataArray>");
    };
    let pad3 = |v: V| -> Vec<String> {
        (0..3)
            .map(|k| {
                if k < V::DIM {
                    num(v.component(k))
                } else {
                    "0".into()
                }
            })
            .collect()
    };
    array(
        w,
        "Float64",
        "radius",
        1,
        &mut grains.iter().map(|g| num(g.radius)),
    );
    array(
        w,
        "Float64",
        "mass",
        1,
        &mut grains.iter().map(|g| num(g.mass)),
    );
    array(
        w,
        "Float64",
        "velocity",
        3,
        &mut grains.iter().flat_map(|g| pad3(g.velocity)),
    );
    array(
        w,
        "Int64",
        "generation",
        1,
        &mut grains.iter().map(|g| g.generation.to_string()),
    );
    array(
        w,
        "Int64",
        "parent",
        1,
        &mut grains
            .iter()
            .map(|g| g.parent.map_or(-1, |p| p as i64).to_string()),
    );
    array(
        w,
        "Int64",
        "id",
        1,
        &mut grains.iter().map(|g| g.id.to_string()),
    );
    line(w, "      </PointData>");
    line(w, "      <Points>");
    array(
        w,
        "Float64",
        "position",
        3,
        &mut grains.iter().flat_map(|g| pad3(g.position)),
    );
    line(w, "      </Points>");
    line(w, "      <Verts>");
    array(
        w,
        "Int64",
        "connectivity",
        1,
        &mut (0..n).map(|k| k.to_string()),
    );
    array(
        w,
        "Int64",
        "offsets",
        1,
        &mut (1..=n).map(|k| k.to_string()),
    );
    line(w, "      </Verts>");
    line(w, "    </Piece>");
    line(w, "  </PolyData>");
    line(w, "</VTKFile>");
    s
}

/// A `.pvd` collection and its snapshots, kept complete on disk after every snapshot.
pub struct VtkSeries {
    dir: PathBuf,
    entries: Vec<(f64, String)>,
}

impl VtkSeries {
    /// A series writing into `dir/vtk/` and `dir/colony.pvd`.
    ///
    /// # Errors
    /// [`CliError::Io`] if `dir/vtk` cannot be created.
    pub fn new(dir: &Path) -> Result<Self, CliError> {
        let vtk = dir.join("vtk");
        std::fs::create_dir_all(&vtk)
            .map_err(|e| CliError::Io(format!("{}: {e}", vtk.display())))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            entries: Vec::new(),
        })
    }

    /// A series continuing the collection in `dir` (from a checkpoint at `time`): entries up to
    /// `time` are kept.
    ///
    /// # Errors
    /// [`CliError::Io`] if `dir/vtk` cannot be created.
    pub fn resume(dir: &Path, time: f64) -> Result<Self, CliError> {
        let mut series = Self::new(dir)?;
        if let Ok(text) = std::fs::read_to_string(dir.join("colony.pvd")) {
            for line in text.lines().filter(|l| l.contains("<DataSet")) {
                let attr = |name: &str| {
                    line.split(&format!("{name}=\""))
                        .nth(1)
                        .and_then(|r| r.split('"').next())
                };
                if let (Some(t), Some(file)) = (
                    attr("timestep").and_then(|t| t.parse::<f64>().ok()),
                    attr("file"),
                ) && t <= time
                {
                    series.entries.push((t, file.to_string()));
                }
            }
        }
        Ok(series)
    }

    /// Writes the snapshot of `grains` at `step`, `time`, then the updated collection.
    ///
    /// # Errors
    /// [`CliError::Io`] naming the file.
    pub fn write<V: Vector>(
        &mut self,
        step: u64,
        time: f64,
        grains: &[GrainState<V>],
    ) -> Result<(), CliError> {
        let name = format!("vtk/grains_{step:08}.vtp");
        write_atomic(&self.dir.join(&name), polydata(grains).as_bytes())?;
        self.entries.push((time, name));
        let mut pvd = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
        );
        for (t, file) in &self.entries {
            writeln!(
                pvd,
                r#"    <DataSet timestep="{}" group="" part="0" file="{file}"/>"#,
                num(*t)
            )
            .expect("write to String");
        }
        pvd.push_str("  </Collection>\n</VTKFile>\n");
        write_atomic(&self.dir.join("colony.pvd"), pvd.as_bytes())
    }
}
