//! The colony scenario format: JSON types, documented defaults, and validation.
//!
//! A scenario is read in two passes: [`serde`] parses the text into the types below (unknown
//! fields are rejected), then [`Scenario::validate`] checks ranges and consistency. Every error
//! is a [`ScenarioError`] naming the file, the JSON path (`grains[3].growth.max_radius`), the
//! line and column where known, and the problem. Field-by-field documentation with every default
//! lives in `docs/scenario.md`.
//!
//! ```
//! let text = r#"{ "dimension": 2, "time": { "dt": 0.01, "t_end": 1.0 },
//!                 "grains": [ { "position": [0.0, 0.0], "radius": 1.0 } ] }"#;
//! let scenario = colony_scenario::Scenario::from_json(text, "inline.json").unwrap();
//! assert_eq!(scenario.density, 1.0);
//! assert!(scenario.relaxation.is_none());
//!
//! let bad = text.replace("0.01", "-0.01");
//! let err = colony_scenario::Scenario::from_json(&bad, "inline.json").unwrap_err();
//! assert_eq!(err.path, "time.dt");
//! assert!(err.to_string().starts_with("inline.json: time.dt"));
//! ```

use std::fmt;
use std::path::Path;

use colony_kernel::growth::GrowthLaw;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

pub mod locate;
mod reference;
mod validate;

pub use validate::{
    ColonySums, MAX_GRAIN_ID, MAX_GRAINS, MAX_STEPS, Num, UNIT_TOLERANCE, off_unit_length,
};

pub use reference::TwoGrainCase;

/// A whole scenario file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name of the run; default: the file's stem.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// 2 (discs, mass per area) or 3 (spheres, mass per volume). Required.
    pub dimension: u32,
    /// Time stepping. Required.
    pub time: TimeSpec,
    /// Mass density `σ` (seed Eq. 6) shared by every grain; default 1.
    #[serde(default = "default_density")]
    pub density: f64,
    /// Seed of every random choice; default 0.
    #[serde(default)]
    pub seed: u64,
    /// The grains present at the start. Required, at least one.
    pub grains: Vec<GrainSpec>,
    /// The implicit overlap relaxation; absent: not scheduled.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relaxation: Option<RelaxationSpec>,
    /// An explicit contact force; absent: not scheduled.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact_force: Option<ContactForceSpec>,
    /// Budding; absent: no grain buds and the budding stage is empty.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub budding: Option<BuddingSpec>,
    /// Contact detection.
    #[serde(default)]
    pub contacts: ContactsSpec,
    /// A viscous medium; absent: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub medium: Option<MediumSpec>,
    /// Nutrient-limited growth; absent: every grain grows.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nutrients: Option<NutrientSpec>,
    /// Where and how often to write.
    #[serde(default)]
    pub output: OutputSpec,
}

fn default_density() -> f64 {
    1.0
}

/// Time stepping.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    /// Time step (> 0). Required.
    pub dt: f64,
    /// End time (> `t_start`); the last step is shortened to land on it. Required.
    pub t_end: f64,
    /// Start time; default 0.
    #[serde(default)]
    pub t_start: f64,
}

/// One grain.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GrainSpec {
    /// Identifier, unique in the scenario, at most [`MAX_GRAIN_ID`]; default: the grain's index
    /// in `grains`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub id: Option<u64>,
    /// Centre, `dimension` components. Required.
    pub position: Vec<f64>,
    /// Initial velocity, `dimension` components; default zero.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity: Option<Vec<f64>>,
    /// Radius at `time.t_start` (≥ 0). Required.
    pub radius: f64,
    /// Mass; optional and only checked: it must equal `density × volume(radius)`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass: Option<f64>,
    /// Growth law; absent: the grain keeps its radius.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub growth: Option<GrowthSpec>,
    /// Lineage: the id of the mother grain (at most [`MAX_GRAIN_ID`]); default none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parent: Option<u64>,
    /// Lineage: generations since the founders; default 0.
    #[serde(default)]
    pub generation: u32,
    /// Lineage: when the grain was born as a bud; absent for founders.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub birth_time: Option<f64>,
    /// Budding record (buds made, last site, own axis); default: has not budded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bud_state: Option<BudStateSpec>,
}

/// A grain's budding record, as `final.json` writes it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BudStateSpec {
    /// Buds produced so far; default 0.
    #[serde(default)]
    pub buds: u32,
    /// Unit direction of the last bud (length 1 to within 1e-9); default none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub last_site: Option<Vec<f64>>,
    /// The grain's own axis (a bud's direction from its mother at birth), a unit vector;
    /// default none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axis: Option<Vec<f64>>,
    /// When the next bud is due, the growth layer's pauses included; default: maturity +
    /// `delay` + `buds` × `period`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub next_time: Option<f64>,
}

/// Bud-site patterns.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum BudPattern {
    /// Uniform random directions (seeded).
    #[default]
    Random,
    /// Next to the previous bud site.
    Axial,
    /// Alternating poles.
    Bipolar,
}

/// Budding.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BuddingSpec {
    /// Time between a mother's buds (> 0). Required.
    pub period: f64,
    /// Time from maturity to the first bud (≥ 0); default 0.
    #[serde(default)]
    pub delay: f64,
    /// Where buds go; default `"random"`.
    #[serde(default)]
    pub pattern: BudPattern,
    /// Growth of every bud. Required.
    pub daughter: DaughterSpec,
    /// Budding stops once the colony has this many grains (the run goes on to `t_end`);
    /// default: no cap.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_grains: Option<u64>,
}

/// How a bud grows (from radius 0 at its birth).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DaughterSpec {
    /// Growth duration (≥ 0). Required.
    pub mature_time: f64,
    /// Final radius (> 0). Required.
    pub max_radius: f64,
}

/// How contact candidates are found.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Detection {
    /// All pairs for scenes without budding of at most `ALL_PAIRS_MAX` grains, else the grid.
    #[default]
    Auto,
    /// Every pair: exact, no rebuild criterion, O(N²).
    AllPairs,
    /// A uniform cell grid with a skin, rebuilt on a displacement criterion.
    Grid,
}

/// Scenes without budding of at most this many grains use all pairs under `"auto"`.
pub const ALL_PAIRS_MAX: usize = 64;

/// Contact detection.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ContactsSpec {
    /// `"auto"` (default), `"all_pairs"` or `"grid"`.
    #[serde(default)]
    pub detection: Detection,
    /// Verlet skin of the grid, as a fraction of the largest radius (> 0); default 1 with the
    /// `interior_point` solver, 0.25 with the others.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub skin: Option<f64>,
}

impl ContactsSpec {
    /// The skin of a scene relaxed by `solver` that does not set one: 1 for `interior_point`,
    /// 0.25 for the others. Each rebuild of the candidate list during a step starts a new solve;
    /// for `interior_point` that costs a whole interior-point solve however little is left to do,
    /// so a wider skin that rebuilds less pays for its extra pairs, while the projected methods
    /// pay per pair on every iteration (measured in `docs/performance.md`).
    #[must_use]
    pub fn default_skin(solver: Solver) -> f64 {
        match solver {
            Solver::InteriorPoint => 1.0,
            _ => 0.25,
        }
    }

    /// The skin this scene uses with `solver`: its own, or the default.
    #[must_use]
    pub fn skin(&self, solver: Solver) -> f64 {
        self.skin.unwrap_or(Self::default_skin(solver))
    }
}

impl Default for ContactsSpec {
    fn default() -> Self {
        Self {
            detection: Detection::Auto,
            skin: None,
        }
    }
}

/// A viscous medium.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MediumSpec {
    /// Linear drag coefficient `c` (force per speed, ≥ 0): `F = −c v`. Required.
    pub drag: f64,
}

/// Nutrient-limited growth.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct NutrientSpec {
    /// Only grains whose centre lies within this distance of the colony's edge grow and bud
    /// (> 0); the edge is the largest distance of a grain's surface from the centre of mass.
    pub growth_layer: f64,
}

/// The growth law of seed Eq. (5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GrowthSpec {
    /// When growth starts; default 0.
    #[serde(default)]
    pub birth_time: f64,
    /// How long growth takes (≥ 0; 0 is a jump). Required.
    pub mature_time: f64,
    /// Final radius (≥ the initial radius). Required.
    pub max_radius: f64,
    /// Radius before birth; default: the grain's `radius`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_radius: Option<f64>,
}

impl GrowthSpec {
    /// The kernel's growth law for a grain whose scenario `radius` is `radius`.
    #[must_use]
    pub fn law(&self, radius: f64) -> GrowthLaw {
        GrowthLaw {
            birth_time: self.birth_time,
            mature_time: self.mature_time,
            initial_radius: self.initial_radius.unwrap_or(radius),
            max_radius: self.max_radius,
        }
    }
}

/// Which mass a grain's share of a separation is weighted by.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum MassWeighting {
    /// The mass at the end of the step (the seed's choice): first order in `dt`.
    #[default]
    EndOfStep,
    /// The mass at the middle of the step: second order in `dt`.
    Midpoint,
}

/// The relaxation solvers.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Solver {
    /// The seed's pair projection, all pairs at once (Jacobi), `factor` of each overlap.
    Jacobi,
    /// Jacobi with each grain's move averaged over its active contacts.
    JacobiAveraged,
    /// Pair projections in graph-colour order (Gauss-Seidel; `factor` > 1 is SOR).
    GaussSeidel,
    /// Projected Gauss-Seidel on the least-displacement problem linearised at the step's start,
    /// with accumulated (and so retractable) separations, warm-started from the last step.
    #[default]
    Pgs,
    /// `pgs` on the grains with rigid-cluster coarse levels that carry a jammed colony's
    /// expansion in a few cycles.
    Multilevel,
    /// Experimental: Nesterov-accelerated projected gradient on the linearised dual.
    Apgd,
    /// Projected conjugate gradients (MPRGP) on the linearised dual.
    Mprgp,
    /// Primal–dual interior point on the linearised problem, each step a sparse Cholesky
    /// factorisation, finished by an exact active-set solve: its step count grows only slowly
    /// with the colony.
    InteriorPoint,
    /// Damped inertial motion in pseudo-time (FIRE) pushed by the pair projections, `factor`
    /// the largest pseudo-time step: for heavy overlaps (a dense packing), where it needs a few
    /// hundred iterations; it reaches a state without overlap near the least-displacement one,
    /// not that state.
    Fire,
}

/// The implicit overlap relaxation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RelaxationSpec {
    /// The solver; default `"pgs"`.
    #[serde(default)]
    pub solver: Solver,
    /// Largest overlap accepted before the explicit step (> 0); default 1e-10.
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
    /// Sweeps allowed per step before the run stops as not converged (≥ 1); default 10000.
    #[serde(default = "default_max_iterations")]
    pub max_iterations: u32,
    /// Relaxation factor `α` in (0, 2): the fraction of each overlap removed per sweep; default 1.
    #[serde(default = "default_factor")]
    pub factor: f64,
    /// `"end_of_step"` (default, the seed's) or `"midpoint"`.
    #[serde(default)]
    pub mass_weighting: MassWeighting,
}

fn default_tolerance() -> f64 {
    1e-10
}
fn default_max_iterations() -> u32 {
    10_000
}
fn default_factor() -> f64 {
    1.0
}

impl Default for RelaxationSpec {
    fn default() -> Self {
        Self {
            tolerance: default_tolerance(),
            max_iterations: default_max_iterations(),
            factor: default_factor(),
            mass_weighting: MassWeighting::default(),
            solver: Solver::default(),
        }
    }
}

/// The contact force models.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ContactModel {
    /// Linear spring-dashpot on the normal overlap.
    SpringDashpot,
}

/// An explicit contact force, integrated by symplectic Euler.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ContactForceSpec {
    /// The model; only `"spring_dashpot"`. Required.
    pub model: ContactModel,
    /// Spring constant `k` (> 0). Required.
    pub stiffness: f64,
    /// Dashpot coefficient `γ` (≥ 0); default 0.
    #[serde(default)]
    pub damping: f64,
    /// Split a step beyond the explicit stability limit into sub-steps; default false (the run
    /// stops with the critical time step in the message).
    #[serde(default)]
    pub substep: bool,
}

/// Outputs.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Output directory; default `out/<name>`. `--out` overrides it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dir: Option<String>,
    /// Write a `series.csv` row every this many steps (≥ 1), and always after the last; default 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub every: Option<u64>,
    /// Also write `ParaView` snapshots (`vtk/*.vtp` and `colony.pvd`) at those steps; default false.
    #[serde(default)]
    pub vtk: bool,
    /// Also draw `png/colony_NNNNNNNN.png` every this many steps (≥ 1); default: only at the end.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub png_every: Option<u64>,
    /// Write a complete checkpoint every this many steps (≥ 1) under `checkpoints/`; default
    /// none (an interrupt still writes one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checkpoint_every: Option<u64>,
}

impl OutputSpec {
    /// The logging interval in steps.
    #[must_use]
    pub fn every(&self) -> u64 {
        self.every.unwrap_or(1)
    }
}

/// What kind of failure a [`ScenarioError`] is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorKind {
    /// The file could not be read.
    Io,
    /// The text is not JSON, or not of the scenario's shape (unknown or missing field, wrong type).
    Parse,
    /// Well-formed, but a value is out of range or inconsistent.
    Invalid,
}

/// A scenario that cannot be used, with where and why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ScenarioError {
    /// The file, as the user named it.
    pub file: String,
    /// JSON path of the offending value (`grains[1].radius`); empty for the whole file.
    pub path: String,
    /// 1-based line and column, where known.
    pub location: Option<(usize, usize)>,
    /// What is wrong and what was expected.
    pub message: String,
    /// The kind of failure.
    pub kind: ErrorKind,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if !self.path.is_empty() {
            write!(f, ": {}", self.path)?;
        }
        if let Some((line, column)) = self.location {
            write!(f, " (line {line}, column {column})")?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for ScenarioError {}

/// The JSON Schema of a scenario file (draft 2020-12), generated from these types; editors use
/// it for completion and checking. `docs/scenario.schema.json` is this, kept in sync by a test.
#[must_use]
pub fn json_schema() -> String {
    let schema = schemars::schema_for!(Scenario);
    let mut text = serde_json::to_string_pretty(&schema).expect("a schema serialises");
    text.push('\n');
    text
}

impl Scenario {
    /// Reads, parses and validates a scenario file.
    ///
    /// # Errors
    /// A [`ScenarioError`] if the file cannot be read, parsed or validated.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError {
            file: file.clone(),
            path: String::new(),
            location: None,
            message: format!("cannot read the scenario: {e}"),
            kind: ErrorKind::Io,
        })?;
        let mut scenario = Self::from_json(&text, &file)?;
        if scenario.name.is_none() {
            scenario.name = path.file_stem().map(|s| s.to_string_lossy().into_owned());
        }
        Ok(scenario)
    }

    /// Parses and validates scenario text; `file` names it in errors.
    ///
    /// # Errors
    /// A [`ScenarioError`] if the text cannot be parsed or validated.
    pub fn from_json(text: &str, file: &str) -> Result<Self, ScenarioError> {
        let mut de = serde_json::Deserializer::from_str(text);
        let scenario: Self = serde_path_to_error::deserialize(&mut de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            parse_error(file, &path, &inner)
        })?;
        de.end().map_err(|e| parse_error(file, "", &e))?;
        scenario
            .validate()
            .map_err(|(path, message)| ScenarioError {
                file: file.to_string(),
                location: locate::locate(text, &path),
                path,
                message,
                kind: ErrorKind::Invalid,
            })?;
        Ok(scenario)
    }

    /// The run's name: `name`, else `"scenario"`.
    #[must_use]
    pub fn name(&self) -> &str {
        self.name.as_deref().unwrap_or("scenario")
    }

    /// Each grain's id: its `id`, else its index.
    #[must_use]
    pub fn grain_ids(&self) -> Vec<u64> {
        self.grains
            .iter()
            .enumerate()
            .map(|(k, g)| g.id.unwrap_or(k as u64))
            .collect()
    }

    /// Number of steps from `t_start` to `t_end` (the last may be shorter than `dt`).
    #[must_use]
    pub fn steps(&self) -> u64 {
        let span = (self.time.t_end - self.time.t_start) / self.time.dt;
        // A span within round-off of a whole number of steps takes that many, not one more.
        let n = (span * (1.0 - 1e-12)).ceil();
        n.clamp(1.0, MAX_STEPS as f64) as u64
    }
}

fn parse_error(file: &str, path: &str, e: &serde_json::Error) -> ScenarioError {
    let suffix = format!(" at line {} column {}", e.line(), e.column());
    let full = e.to_string();
    let mut message = full.strip_suffix(&suffix).unwrap_or(&full).to_string();
    if let Some(hint) = locate::suggestion(&message) {
        message = format!("{message}; {hint}");
    }
    // serde_path_to_error writes "." for the root and "?" for a segment it could not name.
    let path = path.trim_end_matches('?').trim_end_matches('.').to_string();
    ScenarioError {
        file: file.to_string(),
        path,
        location: (e.line() > 0).then(|| (e.line(), e.column())),
        message,
        kind: ErrorKind::Parse,
    }
}

#[cfg(test)]
mod tests;
