# Regression check against committed golden data: build dfsim (cached), run a stratified
# slice of a campaign on the runner's 2 cores, compare it with golden/smoke, show the
# failures as JUnit test results, and keep the Parquet as an artefact.
#
# Copy to .github/workflows/golden.yml. To record new golden data after an intended
# change: dfsim golden campaigns/smoke.toml --sample 6 --out golden/smoke (after
# removing the old folder), and commit it with the change that explains it.
name: golden

on:
  push:
    branches: [main]
  pull_request:

permissions:
  contents: read
  checks: write # for the JUnit report

jobs:
  golden:
    runs-on: ubuntu-latest
    env:
      CARGO_TERM_COLOR: always
    steps:
      - uses: actions/checkout@v4

      - uses: dtolnay/rust-toolchain@stable

      - name: Cache cargo registry and target
        uses: Swatinem/rust-cache@v2

      - name: Build
        run: cargo build --locked --release

      - name: Run the slice (same run_ids as golden/smoke)
        run: ./target/release/dfsim run campaigns/smoke.toml --sample 6 --threads 2 --out slice

      - name: Compare with the golden data
        # JUnit for the check page, the text table for the log; exit 1 on a regression.
        run: |
          status=0
          ./target/release/dfsim compare slice golden/smoke --format junit --out compare.xml || status=$?
          ./target/release/dfsim compare slice golden/smoke || true
          exit "$status"

      - name: Publish the comparison as test results
        if: always()
        uses: mikepenz/action-junit-report@v4
        with:
          report_paths: compare.xml
          check_name: golden comparison

      - name: Upload the slice's Parquet
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: golden-slice
          path: |
            slice/metrics/
            slice/manifest.json
            compare.xml
          if-no-files-found: warn
