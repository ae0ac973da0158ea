//! Range and consistency checks, run after parsing. Each failure is `(json path, message)`.

use std::collections::HashSet;
use std::fmt;

use colony_kernel::{DVec2, DVec3, ball_mass};

use crate::Scenario;

type Check = Result<(), (String, String)>;

/// The longest run a scenario may ask for, in steps.
pub const MAX_STEPS: u64 = 1_000_000_000;
/// The most grains a scenario may ask for (founders plus every bud it could make).
pub const MAX_GRAINS: u64 = 100_000_000;
/// The largest grain id (and mother id) a scenario may give, `2⁵²`. Buds take the ids after
/// the largest one, at most [`MAX_GRAINS`] of them, so every id a run writes stays below `2⁵³`:
/// an integer every JSON reader holds exactly (as a double), and no overflow.
pub const MAX_GRAIN_ID: u64 = 1 << 52;

/// A number as a message shows it: the shortest decimal that reads back as the same `f64`, in
/// exponent form (`1e-300`) outside `1e-5 ≤ |x| < 1e16`, where the plain form would run to
/// hundreds of digits.
///
/// ```
/// use colony_scenario::Num;
/// assert_eq!(Num(0.0625).to_string(), "0.0625");
/// assert_eq!(Num(1e-300).to_string(), "1e-300");
/// assert_eq!(Num(-2.5e300).to_string(), "-2.5e300");
/// assert_eq!(Num(f64::INFINITY).to_string(), "inf");
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Num(pub f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let x = self.0;
        let a = x.abs();
        if !x.is_finite() || x == 0.0 || (1e-5..1e16).contains(&a) {
            write!(f, "{x}")
        } else {
            write!(f, "{x:e}")
        }
    }
}

fn fail(path: impl Into<String>, message: impl Into<String>) -> Check {
    Err((path.into(), message.into()))
}

fn finite(path: &str, value: f64) -> Check {
    if value.is_finite() {
        Ok(())
    } else {
        fail(path, format!("expected a finite number, found {value}"))
    }
}

fn vector(path: &str, v: &[f64], dimension: u32) -> Check {
    if v.len() != dimension as usize {
        return fail(
            path,
            format!(
                "expected a vector of {dimension} components (the scenario's dimension), found {}",
                v.len()
            ),
        );
    }
    for (k, &x) in v.iter().enumerate() {
        finite(&format!("{path}[{k}]"), x)?;
    }
    Ok(())
}

/// How far from 1 the length of a direction read back from `final.json` may be: a unit
/// vector written and read as shortest round-trip decimals keeps its length to a few ulps.
pub const UNIT_TOLERANCE: f64 = 1e-9;

/// The length of `v` if it is not a unit vector to within [`UNIT_TOLERANCE`] (a NaN length
/// included), `None` if it is one. A scenario's and a checkpoint's directions are checked by it.
#[must_use]
pub fn off_unit_length(v: &[f64]) -> Option<f64> {
    let length = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    // A NaN length fails the comparison, so it is off too.
    if (length - 1.0).abs() <= UNIT_TOLERANCE {
        None
    } else {
        Some(length)
    }
}

/// A direction (a bud site, a grain's axis) must be a unit vector: the budding kernels place
/// buds along it as given, so a zero one stacks buds on the mother's centre and a long one
/// throws them away.
fn unit(path: &str, v: &[f64]) -> Check {
    match off_unit_length(v) {
        None => Ok(()),
        Some(length) => fail(
            path,
            format!(
                "expected a unit vector (a direction), found one of length {length}",
                length = Num(length)
            ),
        ),
    }
}

/// The mass `density × volume(r)` of a grain of radius `r`, which must be finite: it overflows
/// from about `r = 1e154` in 2-D (`1e102` in 3-D) at unit density, and an infinite mass turns
/// every mass share and every invariant into NaN. The mass is the kernel's own
/// ([`ball_mass`]), so the check is on the value the run will compute.
fn massive(path: &str, density: f64, dimension: u32, r: f64) -> Result<f64, (String, String)> {
    let mass = if dimension == 2 {
        ball_mass::<DVec2>(r, density)
    } else {
        ball_mass::<DVec3>(r, density)
    };
    if mass.is_finite() {
        Ok(mass)
    } else {
        Err((
            path.into(),
            format!(
                "the mass, density {} × volume(radius), overflows to {mass} at this radius, \
                 found {}",
                Num(density),
                Num(r)
            ),
        ))
    }
}

/// The colony's first moment `Σ m x` and momentum `Σ m v`, summed grain by grain in a file's
/// order, from which the centre of mass and the momentum of every output are made: a scenario's
/// grains and a checkpoint's must keep both finite.
#[derive(Clone, Copy, Debug, Default)]
pub struct ColonySums {
    moment: [f64; 3],
    momentum: [f64; 3],
}

impl ColonySums {
    /// Adds a grain of `mass` at `position`, moving at `velocity` (none: at rest).
    ///
    /// # Errors
    /// The field (`position[1]`, `velocity[0]`) whose term takes a sum past the range of `f64`,
    /// and what is wrong.
    pub fn add(
        &mut self,
        mass: f64,
        position: &[f64],
        velocity: Option<&[f64]>,
    ) -> Result<(), (String, String)> {
        let parts = [
            (
                "position",
                "centre of mass",
                Some(position),
                &mut self.moment,
            ),
            ("velocity", "momentum", velocity, &mut self.momentum),
        ];
        for (name, what, v, sums) in parts {
            for ((c, &x), sum) in v.into_iter().flatten().enumerate().zip(sums.iter_mut()) {
                *sum += mass * x;
                if !sum.is_finite() {
                    return Err((
                        format!("{name}[{c}]"),
                        format!(
                            "the colony's {what} sums each grain's mass times its {name}, and \
                             passes the range of f64 at this grain (mass {}, {name} {})",
                            Num(mass),
                            Num(x)
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

impl Scenario {
    /// Checks every value's range and the consistency between values.
    ///
    /// # Errors
    /// The JSON path of the first offending value and what is wrong with it.
    pub fn validate(&self) -> Result<(), (String, String)> {
        if self.dimension != 2 && self.dimension != 3 {
            return fail(
                "dimension",
                format!(
                    "expected 2 (discs) or 3 (spheres), found {}",
                    self.dimension
                ),
            );
        }
        let t = &self.time;
        finite("time.dt", t.dt)?;
        if t.dt <= 0.0 {
            return fail(
                "time.dt",
                format!("the time step must be positive, found {}", Num(t.dt)),
            );
        }
        finite("time.t_start", t.t_start)?;
        finite("time.t_end", t.t_end)?;
        if t.t_end <= t.t_start {
            return fail(
                "time.t_end",
                format!(
                    "the end time must come after the start time {}, found {}",
                    Num(t.t_start),
                    Num(t.t_end)
                ),
            );
        }
        let steps = ((t.t_end - t.t_start) / t.dt).ceil();
        if steps.is_nan() || steps > MAX_STEPS as f64 {
            return fail(
                "time.dt",
                format!(
                    "the run asks for {steps:e} steps of {} from {} to {}; at most {MAX_STEPS:e} \
                     are allowed (raise dt or shorten the run)",
                    Num(t.dt),
                    Num(t.t_start),
                    Num(t.t_end)
                ),
            );
        }
        finite("density", self.density)?;
        if self.density <= 0.0 {
            return fail(
                "density",
                format!("the density must be positive, found {}", Num(self.density)),
            );
        }
        if self.grains.is_empty() {
            return fail("grains", "expected at least one grain");
        }
        let mut seen = HashSet::new();
        let mut sums = ColonySums::default();
        for (k, (g, id)) in self.grains.iter().zip(self.grain_ids()).enumerate() {
            let at = format!("grains[{k}]");
            if id > MAX_GRAIN_ID {
                return fail(
                    format!("{at}.id"),
                    format!(
                        "an id must be at most 2^52 = {MAX_GRAIN_ID} (so that every bud's id \
                         stays an integer any JSON reader holds exactly), found {id}"
                    ),
                );
            }
            if let Some(p) = g.parent.filter(|&p| p > MAX_GRAIN_ID) {
                return fail(
                    format!("{at}.parent"),
                    format!("a mother's id must be at most 2^52 = {MAX_GRAIN_ID}, found {p}"),
                );
            }
            if !seen.insert(id) {
                return fail(
                    format!("{at}.id"),
                    format!(
                        "the id {id} is already taken by an earlier grain (ids default to the index)"
                    ),
                );
            }
            vector(&format!("{at}.position"), &g.position, self.dimension)?;
            if let Some(v) = &g.velocity {
                vector(&format!("{at}.velocity"), v, self.dimension)?;
            }
            finite(&format!("{at}.radius"), g.radius)?;
            if g.radius < 0.0 {
                return fail(
                    format!("{at}.radius"),
                    format!("a radius cannot be negative, found {}", Num(g.radius)),
                );
            }
            let mass = massive(
                &format!("{at}.radius"),
                self.density,
                self.dimension,
                g.radius,
            )?;
            sums.add(mass, &g.position, g.velocity.as_deref())
                .map_err(|(field, message)| (format!("{at}.{field}"), message))?;
            if let Some(m) = g.mass
                && (!m.is_finite() || (m - mass).abs() > 1e-9 * mass.max(f64::MIN_POSITIVE))
            {
                return fail(
                    format!("{at}.mass"),
                    format!(
                        "the mass must equal density × volume(radius) = {expected}, found {m} \
                         (omit it: it is derived)",
                        m = Num(m),
                        expected = Num(mass)
                    ),
                );
            }
            if let Some(growth) = &g.growth {
                let gp = format!("{at}.growth");
                finite(&format!("{gp}.birth_time"), growth.birth_time)?;
                finite(&format!("{gp}.mature_time"), growth.mature_time)?;
                if growth.mature_time < 0.0 {
                    return fail(
                        format!("{gp}.mature_time"),
                        format!(
                            "the growth duration cannot be negative, found {}",
                            Num(growth.mature_time)
                        ),
                    );
                }
                let r0 = growth.initial_radius.unwrap_or(g.radius);
                finite(&format!("{gp}.initial_radius"), r0)?;
                if r0 < 0.0 {
                    return fail(
                        format!("{gp}.initial_radius"),
                        format!("a radius cannot be negative, found {r0}", r0 = Num(r0)),
                    );
                }
                finite(&format!("{gp}.max_radius"), growth.max_radius)?;
                if growth.max_radius < r0 {
                    return fail(
                        format!("{gp}.max_radius"),
                        format!(
                            "the final radius must be at least the initial radius {r0}, found {}",
                            Num(growth.max_radius),
                            r0 = Num(r0)
                        ),
                    );
                }
                massive(
                    &format!("{gp}.max_radius"),
                    self.density,
                    self.dimension,
                    growth.max_radius,
                )?;
                let law = growth.law(g.radius);
                let expected = law.radius_at(t.t_start);
                if (expected - g.radius).abs() > 1e-12 * expected.max(1.0) {
                    return fail(
                        format!("{at}.radius"),
                        format!(
                            "the growth law gives radius {expected} at the start time {}, found {}",
                            Num(t.t_start),
                            Num(g.radius),
                            expected = Num(expected)
                        ),
                    );
                }
            }
        }
        if let Some(r) = &self.relaxation {
            finite("relaxation.tolerance", r.tolerance)?;
            if r.tolerance <= 0.0 {
                return fail(
                    "relaxation.tolerance",
                    format!(
                        "the overlap tolerance must be positive, found {}",
                        Num(r.tolerance)
                    ),
                );
            }
            if r.max_iterations == 0 {
                return fail(
                    "relaxation.max_iterations",
                    "expected at least 1 sweep, found 0",
                );
            }
            finite("relaxation.factor", r.factor)?;
            if !(r.factor > 0.0 && r.factor < 2.0) {
                return fail(
                    "relaxation.factor",
                    format!(
                        "the relaxation factor must lie in (0, 2) for the sweeps to converge, found {}",
                        Num(r.factor)
                    ),
                );
            }
        }
        if let Some(c) = &self.contact_force {
            finite("contact_force.stiffness", c.stiffness)?;
            if c.stiffness <= 0.0 {
                return fail(
                    "contact_force.stiffness",
                    format!("the stiffness must be positive, found {}", Num(c.stiffness)),
                );
            }
            finite("contact_force.damping", c.damping)?;
            if c.damping < 0.0 {
                return fail(
                    "contact_force.damping",
                    format!("the damping cannot be negative, found {}", Num(c.damping)),
                );
            }
        }
        if let Some(b) = &self.budding {
            finite("budding.period", b.period)?;
            if b.period <= 0.0 {
                return fail(
                    "budding.period",
                    format!(
                        "the budding period must be positive, found {}",
                        Num(b.period)
                    ),
                );
            }
            finite("budding.delay", b.delay)?;
            if b.delay < 0.0 {
                return fail(
                    "budding.delay",
                    format!("the delay cannot be negative, found {}", Num(b.delay)),
                );
            }
            finite("budding.daughter.mature_time", b.daughter.mature_time)?;
            if b.daughter.mature_time < 0.0 {
                return fail(
                    "budding.daughter.mature_time",
                    format!(
                        "the growth duration cannot be negative, found {}",
                        Num(b.daughter.mature_time)
                    ),
                );
            }
            finite("budding.daughter.max_radius", b.daughter.max_radius)?;
            if b.daughter.max_radius <= 0.0 {
                return fail(
                    "budding.daughter.max_radius",
                    format!(
                        "a bud's final radius must be positive, found {}",
                        Num(b.daughter.max_radius)
                    ),
                );
            }
            massive(
                "budding.daughter.max_radius",
                self.density,
                self.dimension,
                b.daughter.max_radius,
            )?;
            if b.max_grains == Some(0) {
                return fail("budding.max_grains", "expected at least 1 grain, found 0");
            }
            // Every grain buds at most once a period: the colony at most doubles per period.
            let doublings = ((t.t_end - t.t_start) / b.period).ceil() + 1.0;
            let bound = self.grains.len() as f64 * doublings.exp2();
            let cap = b.max_grains.map_or(f64::INFINITY, |m| m as f64);
            if bound.min(cap) > MAX_GRAINS as f64 {
                return fail(
                    "budding.max_grains",
                    format!(
                        "the colony could reach {:e} grains by t_end; at most {MAX_GRAINS:e} are \
                         allowed (set budding.max_grains, or shorten the run)",
                        bound.min(cap)
                    ),
                );
            }
        }
        if let Some(skin) = self.contacts.skin {
            finite("contacts.skin", skin)?;
            if skin <= 0.0 {
                return fail(
                    "contacts.skin",
                    format!("the skin must be positive, found {skin}", skin = Num(skin)),
                );
            }
        }
        if let Some(m) = &self.medium {
            finite("medium.drag", m.drag)?;
            if m.drag < 0.0 {
                return fail(
                    "medium.drag",
                    format!("the drag cannot be negative, found {}", Num(m.drag)),
                );
            }
        }
        if let Some(n) = &self.nutrients {
            finite("nutrients.growth_layer", n.growth_layer)?;
            if n.growth_layer <= 0.0 {
                return fail(
                    "nutrients.growth_layer",
                    format!(
                        "the growth layer must be positive, found {}",
                        Num(n.growth_layer)
                    ),
                );
            }
            // The edge is the farthest grain surface from the centre of mass, so every grain's
            // centre lies at least its own radius inside it: a layer thinner than every radius
            // pauses every grain, and paused grains keep their radii, so the pause never ends.
            if let Some(smallest) = self.grains.iter().map(|g| g.radius).reduce(f64::min)
                && smallest > n.growth_layer
            {
                return fail(
                    "nutrients.growth_layer",
                    format!(
                        "the growth layer {} is thinner than the smallest grain radius {smallest}: \
                         a grain's centre lies at least its radius inside the colony's edge, so \
                         no grain would ever grow or bud",
                        Num(n.growth_layer),
                        smallest = Num(smallest)
                    ),
                );
            }
        }
        for (k, g) in self.grains.iter().enumerate() {
            if let Some(state) = &g.bud_state {
                for (name, v) in [("last_site", &state.last_site), ("axis", &state.axis)] {
                    if let Some(v) = v {
                        let at = format!("grains[{k}].bud_state.{name}");
                        vector(&at, v, self.dimension)?;
                        unit(&at, v)?;
                    }
                }
                if let Some(t) = state.next_time {
                    finite(&format!("grains[{k}].bud_state.next_time"), t)?;
                }
            }
            if let Some(t) = g.birth_time {
                finite(&format!("grains[{k}].birth_time"), t)?;
            }
        }
        if self.output.checkpoint_every == Some(0) {
            return fail(
                "output.checkpoint_every",
                "expected a positive number of steps, found 0",
            );
        }
        if self.output.png_every == Some(0) {
            return fail(
                "output.png_every",
                "expected a positive number of steps, found 0",
            );
        }
        if self.output.every == Some(0) {
            return fail(
                "output.every",
                "expected a positive number of steps, found 0",
            );
        }
        Ok(())
    }
}
