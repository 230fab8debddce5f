//! The stated toolchain is the one the locked dependencies need.
//!
//! `rust-version` in Cargo.toml is derived, not guessed: it is the newest `rust-version` any
//! locked crate built for this host declares. The test reads the lock through `cargo metadata`
//! (offline, filtered to the host, so it needs nothing beyond what `cargo test` fetched), and
//! fails when a `cargo update` pulls in a crate that needs a newer compiler than the one stated,
//! or when the stated one is newer than anything needs.

use std::process::Command;

fn version(text: &str) -> (u64, u64, u64) {
    let mut parts = text
        .split('.')
        .map(|p| p.parse::<u64>().expect("numeric version part"));
    let major = parts.next().expect("a major version");
    (major, parts.next().unwrap_or(0), parts.next().unwrap_or(0))
}

fn host_triple() -> String {
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let out = Command::new(rustc)
        .arg("-vV")
        .output()
        .expect("rustc -vV runs");
    let text = String::from_utf8(out.stdout).expect("utf-8");
    text.lines()
        .find_map(|l| l.strip_prefix("host: "))
        .expect("rustc -vV names the host")
        .to_string()
}

#[test]
fn rust_version_is_the_newest_any_locked_crate_needs() {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let manifest = concat!(env!("CARGO_MANIFEST_DIR"), "/Cargo.toml");
    let out = Command::new(cargo)
        .args(["metadata", "--format-version", "1", "--locked", "--offline"])
        .args([
            "--filter-platform",
            &host_triple(),
            "--manifest-path",
            manifest,
        ])
        .output()
        .expect("cargo metadata runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).expect("metadata is JSON");
    let packages = meta["packages"].as_array().expect("a package list");
    let stated = packages
        .iter()
        .find(|p| p["name"] == "dfsim")
        .and_then(|p| p["rust_version"].as_str())
        .map(version)
        .expect("dfsim states a rust-version");
    let (needed, by) = packages
        .iter()
        .filter(|p| p["name"] != "dfsim")
        .filter_map(|p| Some((version(p["rust_version"].as_str()?), p["name"].to_string())))
        .max()
        .expect("some locked crate states a rust-version");
    assert_eq!(
        stated, needed,
        "Cargo.toml states rust-version {stated:?}, but the locked crates need {needed:?} ({by}): \
         set rust-version to the newest a locked crate needs"
    );
}
