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
