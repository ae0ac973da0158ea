//! The numbers behind `docs/figures/` are what the code produces: `colony figures` rewrites
//! `convergence.csv`, `fig1.csv`, `fig3.csv` and `fig4.csv` byte for byte (the PNGs are drawn
//! from the same runs), and
//! `fig4.csv` says what `docs/paper_figures.md` says of it. The guide's picture of the small
//! colony is redrawn byte for byte by the two commands beside it, and the README's picture of
//! the default colony by its first command.

mod common;

use common::{colony, repo};

#[test]
fn the_figures_tables_in_docs_are_reproduced_and_say_what_the_docs_say() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("figures");
    // From the repository root, where the figures' default scenarios live.
    let run = colony(
        &repo(""),
        &["figures", "--out", out.to_str().unwrap()],
        None,
    );
    assert!(
        run.status.success(),
        "colony figures failed: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    for csv in ["convergence.csv", "fig1.csv", "fig3.csv", "fig4.csv"] {
        let produced = std::fs::read_to_string(out.join(csv)).unwrap();
        let committed = std::fs::read_to_string(repo(&format!("docs/figures/{csv}"))).unwrap();
        assert!(
            produced == committed,
            "docs/figures/{csv} is stale: rerun `cargo run --release -- figures`.\n\
             committed:\n{committed}\nproduced:\n{produced}"
        );
    }
    check_fig4(&std::fs::read_to_string(out.join("fig4.csv")).unwrap());
    for png in ["fig1.png", "fig3.png", "fig4.png", "convergence.png"] {
        let len = std::fs::metadata(out.join(png)).map_or(0, |m| m.len());
        assert!(len > 0, "{png} was not written");
    }
}

/// `docs/guide.md` shows `docs/figures/colony_small_2d.png` as made by `colony run
/// scenarios/colony_small_2d.json --force` and `colony render out/colony_small_2d --out …`, run
/// from the repository root. The same two commands, run in a scratch directory with the same
/// relative output directory (the picture's title is that path), must draw it byte for byte:
/// a change that moves the colony's grains makes the committed picture stale, and this says so.
#[test]
fn the_guides_small_colony_picture_is_what_its_commands_draw() {
    let render = [
        "render",
        "out/colony_small_2d",
        "--out",
        "colony_small_2d.png",
    ];
    assert_run_redraws(
        "colony_small_2d",
        &[&render],
        "colony_small_2d.png",
        "docs/figures/colony_small_2d.png",
        "`cargo run --release -- run scenarios/colony_small_2d.json --force` and `cargo run \
         --release -- render out/colony_small_2d --out docs/figures/colony_small_2d.png`",
    );
}

/// The README shows `docs/figures/yeast_colony_2d.png` as `colony.png` of its first command,
/// `cargo run --release -- run scenarios/yeast_colony_2d.json --force`, run from the repository
/// root (the scene writes to `out/yeast_colony_2d`, and the picture's title is that path). The
/// same run in a scratch directory, here a debug build (about two minutes), must draw it byte
/// for byte: the README's picture is then what its command makes, and a debug build grows the
/// same 8192-grain colony as the release build that drew it.
#[test]
fn the_readmes_colony_picture_is_what_its_command_draws() {
    assert_run_redraws(
        "yeast_colony_2d",
        &[],
        "out/yeast_colony_2d/colony.png",
        "docs/figures/yeast_colony_2d.png",
        "`cargo run --release -- run scenarios/yeast_colony_2d.json --force` and copy \
         out/yeast_colony_2d/colony.png there",
    );
}

/// In one scratch directory, runs `scenarios/SCENE.json` into `out/SCENE` (the scene's own output
/// directory, relative as from the repository root) and then each of `then`, each required to
/// succeed; then requires the picture they left at `produced` (relative to that directory) to
/// be the committed `committed` byte for byte. `remake` says in the failure how to redraw it.
fn assert_run_redraws(
    scene: &str,
    then: &[&[&str]],
    produced: &str,
    committed: &str,
    remake: &str,
) {
    let dir = tempfile::tempdir().unwrap();
    let file = repo(&format!("scenarios/{scene}.json"));
    let out_dir = format!("out/{scene}");
    let run = ["run", file.to_str().unwrap(), "--out", &out_dir];
    for args in std::iter::once(&run[..]).chain(then.iter().copied()) {
        let out = colony(dir.path(), args, None);
        assert!(
            out.status.success(),
            "colony {} failed: {}",
            args[0],
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let drawn = std::fs::read(dir.path().join(produced)).unwrap();
    let kept = std::fs::read(repo(committed)).unwrap();
    assert!(
        drawn == kept,
        "{committed} is stale: rerun {remake} ({} bytes drawn, {} committed)",
        drawn.len(),
        kept.len()
    );
}

/// What `docs/paper_figures.md` says of Fig. 4, read from its numbers: for every growth time
/// `T`, the centre of mass at `t = 1` converges to the closed form `1 + π a/4` as `dt` falls,
/// at first order (each error at most its coarser neighbour's, and within 1 % of the leading
/// term `a dt / 4T` of `closed_form.md` from `dt = 10⁻³` on), and the centre of mass moves
/// at round-off speed only (under 10⁻¹⁵: momentum is conserved).
fn check_fig4(csv: &str) {
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("mature_time,dt,com,com_exact,com_error,predicted_error,peak_com_speed")
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 45, "5 growth times by 9 steps");
    let a = 0.1;
    let closed_form = 1.0 + std::f64::consts::PI * a / 4.0;
    for run in rows.chunks(9) {
        let mature_time = run[0][0];
        for (k, r) in run.iter().enumerate() {
            let (dt, com, exact, error, predicted, speed) = (r[1], r[2], r[3], r[4], r[5], r[6]);
            assert_eq!(r[0], mature_time);
            assert!((exact - closed_form).abs() < 1e-15, "{r:?}");
            assert!(((com - exact).abs() - error).abs() <= 1e-15, "{r:?}");
            assert!(
                (predicted - a * dt / (4.0 * mature_time)).abs() <= 1e-12 * predicted,
                "{r:?}"
            );
            assert!(
                speed < 1e-15,
                "T = {mature_time}, dt = {dt}: |v_com| = {speed}"
            );
            if dt <= 1e-3 {
                assert!(
                    (error / predicted - 1.0).abs() < 0.01,
                    "T = {mature_time}, dt = {dt}: error {error}, predicted {predicted}"
                );
            }
            if k > 0 {
                assert!(dt < run[k - 1][1]);
                assert!(error <= run[k - 1][4], "T = {mature_time}: {run:?}");
            }
        }
    }
}
