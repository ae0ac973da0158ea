use super::*;

const PAPER: &str = r#"{
  "name": "paper-two-grains",
  "dimension": 2,
  "time": { "dt": 0.001, "t_end": 1.0 },
  "density": 1.0,
  "grains": [
    { "position": [1.0, 0.0], "radius": 0.1 },
    { "position": [1.1, 0.0], "radius": 0.0,
      "growth": { "birth_time": 0.5, "mature_time": 0.25, "max_radius": 0.1 } }
  ],
  "relaxation": { "tolerance": 1e-10, "max_iterations": 10000, "factor": 1.0,
                  "mass_weighting": "end_of_step" },
  "output": { "dir": "out/paper_two_grains", "every": 1 }
}"#;

fn err(text: &str) -> ScenarioError {
    Scenario::from_json(text, "s.json").unwrap_err()
}

#[test]
fn the_issues_paper_scenario_parses() {
    let s = Scenario::from_json(PAPER, "s.json").unwrap();
    assert_eq!(s.name(), "paper-two-grains");
    assert_eq!(s.grains.len(), 2);
    assert_eq!(s.steps(), 1000);
    assert_eq!(
        s.relaxation.as_ref().unwrap().mass_weighting,
        MassWeighting::EndOfStep
    );
    assert_eq!(s.grain_ids(), vec![0, 1]);
}

#[test]
fn minimal_file_takes_every_default() {
    let s = Scenario::from_json(
        r#"{"dimension": 3, "time": {"dt": 0.5, "t_end": 1.0},
            "grains": [{"position": [0, 0, 0], "radius": 1}]}"#,
        "m.json",
    )
    .unwrap();
    assert_eq!(s.density, 1.0);
    assert_eq!(s.seed, 0);
    assert_eq!(s.time.t_start, 0.0);
    assert!(s.relaxation.is_none() && s.contact_force.is_none());
    assert_eq!(s.output.every(), 1);
    assert_eq!(s.steps(), 2);
}

#[test]
fn steps_shorten_the_last_one() {
    let s = Scenario::from_json(
        r#"{"dimension": 2, "time": {"dt": 0.3, "t_end": 1.0},
            "grains": [{"position": [0, 0], "radius": 1}]}"#,
        "m.json",
    )
    .unwrap();
    assert_eq!(s.steps(), 4);
}

#[test]
fn invalid_json_names_line_and_column() {
    let e = err("{\n  \"dimension\": 2,\n  oops\n}");
    assert_eq!(e.kind, ErrorKind::Parse);
    assert_eq!(e.location.map(|l| l.0), Some(3));
    assert!(e.to_string().starts_with("s.json (line 3, column"), "{e}");
}

#[test]
fn unknown_field_is_named_with_its_path() {
    let e = err(&PAPER.replace(
        "\"max_radius\": 0.1",
        "\"max_radius\": 0.1, \"maxradius\": 1",
    ));
    assert_eq!(e.path, "grains[1].growth.maxradius");
    assert!(e.message.contains("unknown field `maxradius`"), "{e}");
}

#[test]
fn missing_field_is_named_with_its_path() {
    let e = err(&PAPER.replace("\"radius\": 0.1 }", "\"radiu\": 0.1 }"));
    assert!(e.message.contains("radiu"), "{e}");
    let e = err(r#"{"dimension": 2, "grains": []}"#);
    assert!(e.message.contains("missing field `time`"), "{e}");
}

#[test]
fn unknown_field_suggests_the_closest_name() {
    let e = err(&PAPER.replace("\"density\": 1.0", "\"densty\": 1.0"));
    assert!(e.message.ends_with("did you mean `density`?"), "{e}");
}

#[test]
fn validation_errors_carry_line_and_column() {
    let e = err(&PAPER.replace("\"radius\": 0.1 }", "\"radius\": -0.1 }"));
    assert_eq!(e.location, Some((7, 41)), "{e}");
    let e = err(&PAPER.replace("0.001", "-0.001"));
    assert_eq!(e.location, Some((4, 19)), "{e}");
    assert!(
        e.to_string()
            .starts_with("s.json: time.dt (line 4, column 19): "),
        "{e}"
    );
}

#[test]
fn wrong_dimension_vector_is_rejected() {
    let e = err(&PAPER.replace("[1.1, 0.0]", "[1.1, 0.0, 0.0]"));
    assert_eq!(e.path, "grains[1].position");
    assert!(
        e.message.contains("expected a vector of 2 components"),
        "{e}"
    );
}

#[test]
fn non_positive_dt_is_rejected() {
    for dt in ["0.0", "-0.001"] {
        let e = err(&PAPER.replace("0.001", dt));
        assert_eq!(e.path, "time.dt");
        assert!(e.message.contains("must be positive"), "{e}");
    }
}

#[test]
fn the_skin_defaults_by_solver_and_must_be_positive() {
    let s = Scenario::from_json(PAPER, "s.json").unwrap();
    assert_eq!(s.contacts.skin, None);
    assert_eq!(s.contacts.skin(Solver::Pgs), 0.25);
    assert_eq!(s.contacts.skin(Solver::InteriorPoint), 1.0);
    let with = |skin: &str| {
        PAPER.replace(
            "\"density\": 1.0,",
            &format!("\"density\": 1.0, \"contacts\": {{ \"skin\": {skin} }},"),
        )
    };
    let s = Scenario::from_json(&with("0.5"), "s.json").unwrap();
    assert_eq!(s.contacts.skin(Solver::InteriorPoint), 0.5);
    for skin in ["0.0", "-1"] {
        let e = err(&with(skin));
        assert_eq!(e.path, "contacts.skin");
        assert!(e.message.contains("must be positive"), "{e}");
    }
}

#[test]
fn negative_radius_is_rejected() {
    let e = err(&PAPER.replace("\"radius\": 0.1 }", "\"radius\": -0.1 }"));
    assert_eq!(e.path, "grains[0].radius");
    assert!(e.message.contains("cannot be negative"), "{e}");
}

#[test]
fn wrong_type_is_reported_at_its_path() {
    let e = err(&PAPER.replace("\"density\": 1.0", "\"density\": \"heavy\""));
    assert_eq!(e.path, "density");
    assert!(e.message.contains("invalid type"), "{e}");
}

#[test]
fn growth_inconsistent_with_radius_is_rejected() {
    let e = err(&PAPER
        .replace("\"radius\": 0.0,", "\"radius\": 0.05,")
        .replace(
            "\"max_radius\": 0.1 }",
            "\"max_radius\": 0.1, \"initial_radius\": 0.0 }",
        ));
    assert_eq!(e.path, "grains[1].radius");
    let e = err(&PAPER.replace("\"max_radius\": 0.1", "\"max_radius\": -0.1"));
    assert_eq!(e.path, "grains[1].growth.max_radius");
}

#[test]
fn duplicate_ids_are_rejected() {
    let e = err(&PAPER.replace("{ \"position\": [1.1", "{ \"id\": 0, \"position\": [1.1"));
    assert_eq!(e.path, "grains[1].id");
}

#[test]
fn ids_past_two_to_the_53_are_rejected() {
    // 2^64 - 1 once overflowed the next bud's id.
    for id in ["18446744073709551615", "4503599627370497"] {
        let text = PAPER.replace(
            "{ \"position\": [1.1",
            &format!("{{ \"id\": {id}, \"position\": [1.1"),
        );
        let e = err(&text);
        assert_eq!(e.path, "grains[1].id", "{e}");
        assert!(e.message.contains(id), "{e}");
        let text = PAPER.replace(
            "{ \"position\": [1.1",
            &format!("{{ \"parent\": {id}, \"position\": [1.1"),
        );
        assert_eq!(err(&text).path, "grains[1].parent");
    }
    let top = PAPER.replace(
        "{ \"position\": [1.1",
        "{ \"id\": 4503599627370496, \"position\": [1.1",
    );
    assert!(Scenario::from_json(&top, "s.json").is_ok());
}

#[test]
fn relaxation_ranges_are_checked() {
    let e = err(&PAPER.replace("\"factor\": 1.0", "\"factor\": 2.5"));
    assert_eq!(e.path, "relaxation.factor");
    let e = err(&PAPER.replace("\"tolerance\": 1e-10", "\"tolerance\": 0"));
    assert_eq!(e.path, "relaxation.tolerance");
    let e = err(&PAPER.replace("\"end_of_step\"", "\"end\""));
    assert_eq!(e.path, "relaxation.mass_weighting");
    assert!(e.message.contains("unknown variant"), "{e}");
}

#[test]
fn trailing_garbage_is_rejected() {
    let e = err(&format!("{PAPER} 1"));
    assert_eq!(e.kind, ErrorKind::Parse);
}

#[test]
fn missing_file_is_an_io_error() {
    let e = Scenario::load(Path::new("/nonexistent/x.json")).unwrap_err();
    assert_eq!(e.kind, ErrorKind::Io);
    assert!(
        e.to_string()
            .starts_with("/nonexistent/x.json: cannot read"),
        "{e}"
    );
}

#[test]
fn astronomically_long_runs_and_huge_colonies_are_refused() {
    let e = err(&PAPER.replace("\"dt\": 0.001", "\"dt\": 1e-12"));
    assert_eq!(e.path, "time.dt");
    assert!(e.message.contains("at most 1e9"), "{e}");
    let colony = r#"{"dimension": 2, "time": {"dt": 0.1, "t_end": 100.0},
        "grains": [{"position": [0, 0], "radius": 1}],
        "budding": {"period": 1.0, "daughter": {"mature_time": 0.5, "max_radius": 1}}}"#;
    let e = err(colony);
    assert_eq!(e.path, "budding.max_grains");
    assert!(e.message.contains("set budding.max_grains"), "{e}");
    let capped = colony.replace(
        "\"max_radius\": 1}}",
        "\"max_radius\": 1}, \"max_grains\": 1000}",
    );
    assert!(Scenario::from_json(&capped, "c.json").is_ok());
    let e = err(&colony.replace(
        "\"max_radius\": 1}}",
        "\"max_radius\": 1}, \"max_grains\": 1000000000000}",
    ));
    assert_eq!(e.path, "budding.max_grains");
}

/// A valid 2-D scene that sets every optional block, for the tables below.
const FULL: &str = r#"{
  "name": "full", "dimension": 2, "seed": 7,
  "time": { "dt": 0.25, "t_end": 4.0, "t_start": 0.0 },
  "density": 2.0,
  "grains": [
    { "position": [0.0, 0.0], "velocity": [0.0, 0.0], "radius": 1.0,
      "mass": 6.283185307179586,
      "bud_state": { "buds": 1, "last_site": [1.0, 0.0], "axis": [0.0, 1.0] },
      "birth_time": -1.0 },
    { "position": [2.5, 0.0], "radius": 0.5, "parent": 0, "generation": 1,
      "growth": { "birth_time": 0.0, "mature_time": 1.0, "max_radius": 1.0,
                  "initial_radius": 0.5 } }
  ],
  "relaxation": { "solver": "pgs", "tolerance": 1e-8, "max_iterations": 100, "factor": 1.5 },
  "contact_force": { "model": "spring_dashpot", "stiffness": 100.0, "damping": 0.5 },
  "budding": { "period": 1.0, "delay": 0.25, "pattern": "axial",
               "daughter": { "mature_time": 0.75, "max_radius": 0.5 }, "max_grains": 64 },
  "contacts": { "skin": 0.5 },
  "medium": { "drag": 1.0 },
  "nutrients": { "growth_layer": 3.0 },
  "output": { "every": 2, "png_every": 4, "checkpoint_every": 8 }
}"#;

fn full() -> Scenario {
    Scenario::from_json(FULL, "full.json").unwrap()
}

type Edit = fn(&mut Scenario);

fn relaxation(s: &mut Scenario) -> &mut RelaxationSpec {
    s.relaxation.as_mut().unwrap()
}
fn force(s: &mut Scenario) -> &mut ContactForceSpec {
    s.contact_force.as_mut().unwrap()
}
fn budding(s: &mut Scenario) -> &mut BuddingSpec {
    s.budding.as_mut().unwrap()
}
fn growth(s: &mut Scenario) -> &mut GrowthSpec {
    s.grains[1].growth.as_mut().unwrap()
}
fn bud_state(s: &mut Scenario) -> &mut BudStateSpec {
    s.grains[0].bud_state.as_mut().unwrap()
}

#[test]
fn every_check_names_its_path_and_its_problem() {
    const NAN: f64 = f64::NAN;
    // Non-finite values cannot come from JSON text, but a scenario built in code (or read
    // back from a checkpoint) can hold them, so each is edited into the parsed scene.
    let cases: &[(&str, Edit, &str)] = &[
        (
            "dimension",
            |s| s.dimension = 4,
            "expected 2 (discs) or 3 (spheres), found 4",
        ),
        ("time.dt", |s| s.time.dt = NAN, "finite"),
        ("time.dt", |s| s.time.dt = 0.0, "must be positive"),
        ("time.t_start", |s| s.time.t_start = f64::INFINITY, "finite"),
        ("time.t_end", |s| s.time.t_end = NAN, "finite"),
        (
            "time.t_end",
            |s| s.time.t_end = 0.0,
            "after the start time 0",
        ),
        ("time.dt", |s| s.time.dt = 1e-9, "4e9 steps"),
        // Extreme values in exponent form, not hundreds of digits.
        (
            "time.dt",
            |s| s.time.dt = 1e-300,
            "e300 steps of 1e-300 from 0 to 4;",
        ),
        ("time.dt", |s| s.time.dt = -1e-300, "found -1e-300"),
        ("density", |s| s.density = NAN, "finite"),
        ("density", |s| s.density = 0.0, "must be positive"),
        ("grains", |s| s.grains.clear(), "at least one grain"),
        (
            "grains[1].id",
            |s| s.grains[1].id = Some(MAX_GRAIN_ID + 1),
            "at most 2^52",
        ),
        (
            "grains[1].parent",
            |s| s.grains[1].parent = Some(MAX_GRAIN_ID + 1),
            "at most 2^52",
        ),
        (
            "grains[1].id",
            |s| s.grains[1].id = Some(0),
            "the id 0 is already taken",
        ),
        (
            "grains[0].position",
            |s| s.grains[0].position.push(0.0),
            "found 3",
        ),
        (
            "grains[0].position[1]",
            |s| s.grains[0].position[1] = NAN,
            "finite",
        ),
        (
            "grains[0].velocity",
            |s| s.grains[0].velocity = Some(vec![0.0]),
            "found 1",
        ),
        (
            "grains[0].velocity[0]",
            |s| s.grains[0].velocity = Some(vec![NAN, 0.0]),
            "finite",
        ),
        ("grains[0].radius", |s| s.grains[0].radius = NAN, "finite"),
        (
            "grains[0].radius",
            |s| s.grains[0].radius = -1.0,
            "cannot be negative",
        ),
        (
            "grains[0].radius",
            |s| s.grains[0].radius = 1e200,
            "overflows to inf at this radius, found 1e200",
        ),
        (
            // The volume is finite here; the density times it is not.
            "grains[0].radius",
            |s| {
                s.density = 1e10;
                s.grains[0].radius = 1e150;
            },
            "the mass, density 10000000000 × volume(radius), overflows to inf at this radius",
        ),
        (
            "grains[0].position[1]",
            |s| s.grains[0].position[1] = -1e308,
            "the colony's centre of mass sums each grain's mass times its position, and passes \
             the range of f64 at this grain (mass 6.283185307179586, position -1e308)",
        ),
        (
            "grains[0].velocity[0]",
            |s| s.grains[0].velocity = Some(vec![1e308, 0.0]),
            "the colony's momentum sums",
        ),
        (
            "grains[1].position[0]",
            |s| {
                s.grains[0].position[0] = 1.5e307;
                s.grains[1].position[0] = 1e308;
            },
            "at this grain (mass 1.5707963267948966, position 1e308)",
        ),
        (
            "grains[0].mass",
            |s| s.grains[0].mass = Some(6.3),
            "density × volume(radius) = 6.28",
        ),
        (
            "grains[0].mass",
            |s| s.grains[0].mass = Some(NAN),
            "found NaN",
        ),
        (
            "grains[1].growth.birth_time",
            |s| growth(s).birth_time = NAN,
            "finite",
        ),
        (
            "grains[1].growth.mature_time",
            |s| growth(s).mature_time = NAN,
            "finite",
        ),
        (
            "grains[1].growth.mature_time",
            |s| growth(s).mature_time = -1.0,
            "cannot be negative",
        ),
        (
            "grains[1].growth.initial_radius",
            |s| growth(s).initial_radius = Some(NAN),
            "finite",
        ),
        (
            "grains[1].growth.initial_radius",
            |s| growth(s).initial_radius = Some(-0.5),
            "negative",
        ),
        (
            "grains[1].growth.max_radius",
            |s| growth(s).max_radius = NAN,
            "finite",
        ),
        (
            "grains[1].growth.max_radius",
            |s| growth(s).max_radius = 1e160,
            "density 2 × volume(radius), overflows",
        ),
        (
            "grains[1].growth.max_radius",
            |s| growth(s).max_radius = 0.4,
            "initial radius 0.5",
        ),
        (
            "grains[1].radius",
            |s| s.grains[1].radius = 0.6,
            "gives radius 0.5 at the start",
        ),
        (
            "relaxation.tolerance",
            |s| relaxation(s).tolerance = NAN,
            "finite",
        ),
        (
            "relaxation.tolerance",
            |s| relaxation(s).tolerance = 0.0,
            "must be positive",
        ),
        (
            "relaxation.max_iterations",
            |s| relaxation(s).max_iterations = 0,
            "at least 1",
        ),
        (
            "relaxation.factor",
            |s| relaxation(s).factor = NAN,
            "finite",
        ),
        (
            "relaxation.factor",
            |s| relaxation(s).factor = 0.0,
            "in (0, 2)",
        ),
        (
            "relaxation.factor",
            |s| relaxation(s).factor = 2.0,
            "in (0, 2)",
        ),
        (
            "contact_force.stiffness",
            |s| force(s).stiffness = NAN,
            "finite",
        ),
        (
            "contact_force.stiffness",
            |s| force(s).stiffness = 0.0,
            "must be positive",
        ),
        (
            "contact_force.damping",
            |s| force(s).damping = NAN,
            "finite",
        ),
        (
            "contact_force.damping",
            |s| force(s).damping = -0.1,
            "cannot be negative",
        ),
        ("budding.period", |s| budding(s).period = NAN, "finite"),
        (
            "budding.period",
            |s| budding(s).period = 0.0,
            "must be positive",
        ),
        ("budding.delay", |s| budding(s).delay = NAN, "finite"),
        (
            "budding.delay",
            |s| budding(s).delay = -0.1,
            "cannot be negative",
        ),
        (
            "budding.daughter.mature_time",
            |s| budding(s).daughter.mature_time = NAN,
            "finite",
        ),
        (
            "budding.daughter.mature_time",
            |s| budding(s).daughter.mature_time = -1.0,
            "negative",
        ),
        (
            "budding.daughter.max_radius",
            |s| budding(s).daughter.max_radius = NAN,
            "finite",
        ),
        (
            "budding.daughter.max_radius",
            |s| budding(s).daughter.max_radius = 0.0,
            "positive",
        ),
        (
            "budding.max_grains",
            |s| budding(s).max_grains = Some(0),
            "at least 1 grain",
        ),
        ("contacts.skin", |s| s.contacts.skin = Some(NAN), "finite"),
        (
            "contacts.skin",
            |s| s.contacts.skin = Some(0.0),
            "must be positive",
        ),
        (
            "medium.drag",
            |s| s.medium.as_mut().unwrap().drag = NAN,
            "finite",
        ),
        (
            "medium.drag",
            |s| s.medium.as_mut().unwrap().drag = -1.0,
            "cannot be negative",
        ),
        (
            "nutrients.growth_layer",
            |s| s.nutrients.as_mut().unwrap().growth_layer = NAN,
            "finite",
        ),
        (
            "nutrients.growth_layer",
            |s| s.nutrients.as_mut().unwrap().growth_layer = 0.0,
            "positive",
        ),
        (
            "nutrients.growth_layer",
            |s| s.nutrients.as_mut().unwrap().growth_layer = 0.499,
            "thinner than the smallest grain radius 0.5",
        ),
        (
            "grains[0].bud_state.last_site",
            |s| bud_state(s).last_site = Some(vec![1.0]),
            "found 1",
        ),
        (
            "grains[0].bud_state.axis[1]",
            |s| bud_state(s).axis = Some(vec![0.0, NAN]),
            "finite",
        ),
        (
            "grains[0].bud_state.next_time",
            |s| bud_state(s).next_time = Some(f64::INFINITY),
            "finite",
        ),
        (
            "grains[0].birth_time",
            |s| s.grains[0].birth_time = Some(NAN),
            "finite",
        ),
        (
            "output.checkpoint_every",
            |s| s.output.checkpoint_every = Some(0),
            "positive",
        ),
        (
            "output.png_every",
            |s| s.output.png_every = Some(0),
            "positive",
        ),
        ("output.every", |s| s.output.every = Some(0), "positive"),
        (
            "budding.daughter.max_radius",
            |s| budding(s).daughter.max_radius = 1e155,
            "found 1e155",
        ),
    ];
    assert_eq!(full().validate(), Ok(()));
    for (k, (path, edit, fragment)) in cases.iter().enumerate() {
        let mut s = full();
        edit(&mut s);
        let (at, message) = s
            .validate()
            .expect_err(&format!("case {k} ({path}) passed"));
        assert_eq!(at, *path, "case {k}: {message}");
        assert!(message.contains(fragment), "case {k} ({path}): {message}");
    }
}

#[test]
fn values_on_the_accepted_side_of_each_bound_pass() {
    let cases: &[(&str, Edit)] = &[
        ("a radius of 0 (and its mass)", |s| {
            s.grains[0].radius = 0.0;
            s.grains[0].mass = Some(0.0);
        }),
        ("a mass off by less than 1e-9 of itself", |s| {
            s.grains[0].mass = Some(2.0 * std::f64::consts::PI * (1.0 + 5e-10));
        }),
        ("a radius within 1e-12 of the growth law's", |s| {
            s.grains[1].radius = 0.5 + 5e-13;
        }),
        ("a jump (growth duration 0) that has not started", |s| {
            growth(s).mature_time = 0.0;
            growth(s).birth_time = 1.0;
        }),
        ("a final radius equal to the initial one", |s| {
            growth(s).max_radius = 0.5
        }),
        ("an initial radius of 0", |s| {
            s.grains[1].radius = 0.0;
            growth(s).initial_radius = Some(0.0);
        }),
        ("the end just after the start", |s| s.time.t_end = 1e-9),
        ("a position whose first moment is just finite", |s| {
            s.grains[0].position[0] = 2.8e307;
        }),
        ("a radius whose mass is just finite", |s| {
            s.grains[0].radius = 1e153;
            s.grains[0].mass = None;
        }),
        ("exactly the most steps", |s| {
            s.time.dt = 1.0;
            s.time.t_end = MAX_STEPS as f64;
        }),
        ("a factor just inside (0, 2)", |s| {
            relaxation(s).factor = 1.999_999
        }),
        ("a factor just above 0", |s| relaxation(s).factor = 1e-300),
        ("one sweep", |s| relaxation(s).max_iterations = 1),
        ("a growth layer as thin as the smallest radius", |s| {
            s.nutrients.as_mut().unwrap().growth_layer = 0.5
        }),
        ("no damping", |s| force(s).damping = 0.0),
        ("no delay", |s| budding(s).delay = 0.0),
        ("buds that jump to their size", |s| {
            budding(s).daughter.mature_time = 0.0
        }),
        ("a cap of one grain", |s| budding(s).max_grains = Some(1)),
        ("exactly the most grains", |s| {
            s.time.t_end = 1000.0;
            budding(s).max_grains = Some(MAX_GRAINS);
        }),
        ("no drag", |s| s.medium.as_mut().unwrap().drag = 0.0),
        ("steps of 1", |s| {
            s.output.every = Some(1);
            s.output.png_every = Some(1);
            s.output.checkpoint_every = Some(1);
        }),
    ];
    for (what, edit) in cases {
        let mut s = full();
        edit(&mut s);
        assert_eq!(s.validate(), Ok(()), "{what}");
    }
    // Just past the last two bounds.
    let mut s = full();
    s.time.dt = 1.0;
    s.time.t_end = MAX_STEPS as f64 + 1.0;
    assert_eq!(s.validate().unwrap_err().0, "time.dt");
    let mut s = full();
    s.time.t_end = 1000.0;
    budding(&mut s).max_grains = Some(MAX_GRAINS + 1);
    assert_eq!(s.validate().unwrap_err().0, "budding.max_grains");
    let mut s = full();
    s.grains[0].mass = Some(2.0 * std::f64::consts::PI * (1.0 + 2e-9));
    assert_eq!(s.validate().unwrap_err().0, "grains[0].mass");
    let mut s = full();
    s.grains[1].radius = 0.5 + 2e-12;
    assert_eq!(s.validate().unwrap_err().0, "grains[1].radius");
}

#[test]
fn an_empty_relaxation_block_takes_the_documented_defaults() {
    let text = PAPER.replace(
        r#"{ "tolerance": 1e-10, "max_iterations": 10000, "factor": 1.0,
                  "mass_weighting": "end_of_step" }"#,
        "{}",
    );
    assert_ne!(text, PAPER);
    let s = Scenario::from_json(&text, "s.json").unwrap();
    let r = s.relaxation.unwrap();
    assert_eq!(r, RelaxationSpec::default());
    assert_eq!(
        (
            r.solver,
            r.tolerance,
            r.max_iterations,
            r.factor,
            r.mass_weighting
        ),
        (Solver::Pgs, 1e-10, 10_000, 1.0, MassWeighting::EndOfStep)
    );
    let f = full();
    assert_eq!(f.output.every(), 2);
    assert_eq!(f.budding.unwrap().pattern, BudPattern::Axial);
}

#[test]
fn a_three_dimensional_mass_is_checked_against_the_sphere_volume() {
    let text = r#"{"dimension": 3, "time": {"dt": 0.5, "t_end": 1.0}, "density": 3.0,
        "grains": [{"position": [0, 0, 0], "radius": 2.0, "mass": MASS}]}"#;
    // 3 · 4/3 π 2³ = 32 π.
    let exact = 32.0 * std::f64::consts::PI;
    assert!(Scenario::from_json(&text.replace("MASS", &exact.to_string()), "m.json").is_ok());
    for wrong in [
        8.0 * std::f64::consts::PI * 3.0,
        4.0 * std::f64::consts::PI * 3.0,
    ] {
        let e = err(&text.replace("MASS", &wrong.to_string()));
        assert_eq!(e.path, "grains[0].mass", "{e}");
    }
}

#[test]
fn steps_count_from_the_start_time() {
    let s = Scenario::from_json(
        r#"{"dimension": 2, "time": {"dt": 0.5, "t_start": 3.0, "t_end": 5.0},
            "grains": [{"position": [0, 0], "radius": 1}]}"#,
        "m.json",
    )
    .unwrap();
    assert_eq!(s.steps(), 4);
}

#[test]
fn the_json_schema_describes_the_scenario() {
    let schema: serde_json::Value = serde_json::from_str(&json_schema()).unwrap();
    let properties = &schema["properties"];
    for field in [
        "dimension",
        "time",
        "grains",
        "relaxation",
        "budding",
        "output",
    ] {
        assert!(properties.get(field).is_some(), "no {field} in the schema");
    }
    assert_eq!(schema["additionalProperties"], serde_json::json!(false));
}

fn near(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-12)
}

/// The paper's scene with the mother at `(1, 2)` and the bud on the axis `(0.6, 0.8)`.
fn tilted() -> String {
    PAPER
        .replace("[1.0, 0.0]", "[1.0, 2.0]")
        .replace("[1.1, 0.0]", "[1.06, 2.08]")
}

#[test]
fn the_two_grain_case_is_placed_along_the_contact_axis() {
    let s = Scenario::from_json(&tilted(), "s.json").unwrap();
    let c = s.two_grain_case().expect("the closed-form scene");
    assert_eq!((c.mother, c.bud), (0, 1));
    assert_eq!(c.origin, vec![1.0, 2.0]);
    assert!(near(&c.axis, &[0.6, 0.8]), "{:?}", c.axis);
    assert_eq!(c.reference.dimension, 2);
    assert_eq!(c.reference.mother_radius, 0.1);
    assert_eq!(
        c.reference.bud,
        s.grains[1].growth.as_ref().unwrap().law(0.0)
    );
    assert!(near(&c.point(0.5), &[1.3, 2.4]));
    assert!(near(&c.point(-1.0), &[0.4, 1.2]));
    for t in [0.0, 0.55, 0.6, 0.75, 1.0] {
        let r = c.reference.bud.radius_at(t);
        let (m, b) = c.positions_at(t);
        // The pair stays touching along the axis, the mother pushed back by its shift.
        let gap: Vec<f64> = b.iter().zip(&m).map(|(b, m)| b - m).collect();
        let along = (0.1 + r) * 0.6;
        assert!(near(&gap, &[along, (0.1 + r) * 0.8]), "t = {t}: {gap:?}");
        let back = c.reference.mother_shift(r);
        assert!(
            near(&m, &[1.0 - 0.6 * back, 2.0 - 0.8 * back]),
            "t = {t}: {m:?}"
        );
        // The centre of mass weights them by their areas.
        let w = r * r / (0.01 + r * r);
        let com: Vec<f64> = m
            .iter()
            .zip(&b)
            .map(|(m, b)| (1.0 - w) * m + w * b)
            .collect();
        assert!(near(&c.centre_of_mass_at(t), &com), "t = {t}");
    }
    assert!(c.reference.mother_shift(0.1) > 0.0);
}

#[test]
fn the_two_grain_case_takes_either_order_and_only_that_scene() {
    // The growing grain first: the mother is grains[1].
    let mut s = Scenario::from_json(&tilted(), "s.json").unwrap();
    s.grains.swap(0, 1);
    assert_eq!(s.validate(), Ok(()));
    let c = s.two_grain_case().expect("the closed-form scene");
    assert_eq!((c.mother, c.bud), (1, 0));
    assert_eq!(c.origin, vec![1.0, 2.0]);
    assert!(near(&c.axis, &[0.6, 0.8]));
    // Touching to round-off (5e-13 of 0.1) is touching.
    let s = Scenario::from_json(
        &PAPER.replace("[1.1, 0.0]", "[1.1000000000005, 0.0]"),
        "s.json",
    );
    assert!(s.unwrap().two_grain_case().is_some());

    let still = |text: &str| {
        Scenario::from_json(text, "s.json")
            .unwrap()
            .two_grain_case()
    };
    let third = r#"{ "position": [5.0, 0.0], "radius": 0.1 },
    { "position": [1.1, 0.0]"#;
    let cases = [
        ("a third grain", PAPER.replace("{ \"position\": [1.1, 0.0]", third)),
        ("no relaxation", PAPER.replace(
            r#""relaxation": { "tolerance": 1e-10, "max_iterations": 10000, "factor": 1.0,
                  "mass_weighting": "end_of_step" },"#,
            "",
        )),
        ("a contact force", PAPER.replace(
            "\"output\"",
            "\"contact_force\": { \"model\": \"spring_dashpot\", \"stiffness\": 1.0 }, \"output\"",
        )),
        ("neither grows", PAPER.replace(
            r#""radius": 0.0,
      "growth": { "birth_time": 0.5, "mature_time": 0.25, "max_radius": 0.1 } }"#,
            r#""radius": 0.0 }"#,
        )),
        ("both grow", PAPER.replace(
            "\"radius\": 0.1 }",
            "\"radius\": 0.1, \"growth\": { \"mature_time\": 1.0, \"max_radius\": 0.2 } }",
        )),
        ("the mother moves", PAPER.replace(
            "\"radius\": 0.1 }",
            "\"radius\": 0.1, \"velocity\": [0.0, 1e-3] }",
        )),
        ("the bud moves", PAPER.replace(
            "\"radius\": 0.0,",
            "\"radius\": 0.0, \"velocity\": [-1.0, 0.0],",
        )),
        ("apart", PAPER.replace("[1.1, 0.0]", "[1.1000001, 0.0]")),
        ("overlapping", PAPER.replace("[1.1, 0.0]", "[1.0999999, 0.0]")),
        ("coincident points", PAPER
            .replace("\"radius\": 0.1 }", "\"radius\": 0.0 }")
            .replace("[1.1, 0.0]", "[1.0, 0.0]")),
    ];
    for (what, text) in &cases {
        assert_ne!(text, PAPER, "{what}: the edit did not apply");
        assert!(still(text).is_none(), "{what}");
    }
    let at_rest = PAPER.replace(
        "\"radius\": 0.1 }",
        "\"radius\": 0.1, \"velocity\": [0.0, 0.0] }",
    );
    assert!(still(&at_rest).is_some());
}

#[test]
fn the_bounds_hold_away_from_the_origin_and_the_unit_radius() {
    // A 2-D mass at radius 2: 2 · π · 2².
    let mut s = full();
    s.grains[0].radius = 2.0;
    s.grains[0].mass = Some(8.0 * std::f64::consts::PI);
    assert_eq!(s.validate(), Ok(()));
    s.grains[0].mass = Some(4.0 * std::f64::consts::PI);
    assert_eq!(s.validate().unwrap_err().0, "grains[0].mass");
    // The growth law's 1e-12 is relative from radius 1 up.
    let mut s = full();
    s.grains[1].radius = 2.0;
    *growth(&mut s) = GrowthSpec {
        birth_time: 0.0,
        mature_time: 1.0,
        max_radius: 3.0,
        initial_radius: Some(2.0),
    };
    s.grains[1].position = vec![5.0, 0.0];
    assert_eq!(s.validate(), Ok(()));
    s.grains[1].radius = 2.0 + 1.5e-12;
    assert_eq!(s.validate(), Ok(()));
    s.grains[1].radius = 2.0 + 6e-12;
    assert_eq!(s.validate().unwrap_err().0, "grains[1].radius");
    // The step count is the span's, not the end time's.
    let mut s = full();
    s.time = TimeSpec {
        dt: 1.0,
        t_start: 5e8,
        t_end: 5e8 + MAX_STEPS as f64,
    };
    s.budding = None;
    s.grains[1].growth = None;
    assert_eq!(s.validate(), Ok(()));
    // A mother id may be as large as any id.
    let mut s = full();
    s.grains[1].parent = Some(MAX_GRAIN_ID);
    assert_eq!(s.validate(), Ok(()));
}

#[test]
fn the_colony_bound_counts_doublings_from_the_start() {
    // Two founders and a period of 0.5 from t = 1: 2 · 2^(ceil(span / 0.5) + 1) grains at most,
    // 2^26 ≈ 6.7e7 for a span of 12 and 2^27 ≈ 1.3e8, past 1e8, for a span of 12.25.
    let mut s = full();
    s.time = TimeSpec {
        dt: 0.25,
        t_start: 1.0,
        t_end: 13.0,
    };
    s.grains[1].growth = None;
    let b = budding(&mut s);
    b.period = 0.5;
    b.max_grains = None;
    assert_eq!(s.validate(), Ok(()));
    s.time.t_end = 13.25;
    let (path, message) = s.validate().unwrap_err();
    assert_eq!(path, "budding.max_grains");
    assert!(message.contains("1.34217728e8"), "{message}");
}

#[test]
fn the_two_grain_case_measures_touching_by_both_radii_and_the_distance() {
    // A bud of radius 0.05 touches at 0.15, not at 0.05.
    let with_bud = |x: &str| {
        PAPER
            .replace("\"radius\": 0.0,", "\"radius\": 0.05,")
            .replace("[1.1, 0.0]", &format!("[{x}, 0.0]"))
            .replace(
                "\"max_radius\": 0.1",
                "\"max_radius\": 0.1, \"initial_radius\": 0.05",
            )
    };
    let case = |text: &str| {
        Scenario::from_json(text, "s.json")
            .unwrap()
            .two_grain_case()
    };
    assert!(case(&with_bud("1.15")).is_some());
    assert!(case(&with_bud("1.05")).is_none());
    // Round-off is relative to the distance once it passes 1: 5e-12 at 10 touches.
    let large = |x: &str| {
        PAPER
            .replace("\"radius\": 0.1 }", "\"radius\": 10.0 }")
            .replace("[1.0, 0.0]", "[0.0, 0.0]")
            .replace("[1.1, 0.0]", &format!("[{x}, 0.0]"))
    };
    assert!(case(&large("10.000000000005")).is_some());
    assert!(case(&large("10.00000000005")).is_none());
}

#[test]
fn bud_sites_and_axes_must_be_directions() {
    // Until session 19 a zero site stacked an axial colony's buds along one line through the
    // founder, and a long one threw them 1e300 away, both with exit code 0.
    for (edit, path, length) in [
        (
            (|s| bud_state(s).last_site = Some(vec![0.0, 0.0])) as Edit,
            "grains[0].bud_state.last_site",
            "length 0",
        ),
        (
            |s| bud_state(s).axis = Some(vec![3.0, 4.0]),
            "grains[0].bud_state.axis",
            "length 5",
        ),
        (
            |s| bud_state(s).axis = Some(vec![1e300, 1e300]),
            "grains[0].bud_state.axis",
            "length inf",
        ),
    ] {
        let mut s = full();
        edit(&mut s);
        let (at, message) = s.validate().unwrap_err();
        assert_eq!(at, path);
        assert!(
            message.contains("expected a unit vector") && message.contains(length),
            "{message}"
        );
    }
    // A unit vector read back from decimals is one to within a few ulps.
    let mut s = full();
    bud_state(&mut s).axis = Some(vec![0.6, 0.8]);
    bud_state(&mut s).last_site = Some(vec![(0.5f64).sqrt(), -(0.5f64).sqrt()]);
    assert_eq!(s.validate(), Ok(()));
    bud_state(&mut s).axis = Some(vec![0.6, 0.8 + 1e-8]);
    assert_eq!(s.validate().unwrap_err().0, "grains[0].bud_state.axis");
}
