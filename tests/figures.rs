//! The numbers behind `docs/figures/` are what the code produces: `colony figures` rewrites
//! `convergence.csv` byte for byte (the PNGs are drawn from the same runs).

mod common;

use common::{colony, repo};

#[test]
fn the_convergence_table_in_docs_is_reproduced() {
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
    let produced = std::fs::read_to_string(out.join("convergence.csv")).unwrap();
    let committed = std::fs::read_to_string(repo("docs/figures/convergence.csv")).unwrap();
    assert!(
        produced == committed,
        "docs/figures/convergence.csv is stale: rerun `cargo run --release -- figures`.\n\
         committed:\n{committed}\nproduced:\n{produced}"
    );
    for png in ["fig1.png", "fig3.png", "fig4.png", "convergence.png"] {
        let len = std::fs::metadata(out.join(png)).map_or(0, |m| m.len());
        assert!(len > 0, "{png} was not written");
    }
}
