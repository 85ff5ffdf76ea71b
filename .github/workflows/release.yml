# Release: one native job per platform builds the FMU library with the xtask
# (`cargo xtask fmu --binary-only`), loads it with the C host and fmpy on
# that runner and uploads it; the merge job packs every library into one FMU
# (`cargo xtask fmu --merge`), validates it and writes the release bundle
# (`cargo xtask release`); the verify jobs run the merged FMU on every
# runner against the bundle's reference results; a tag publishes it all.
name: release

on:
  push:
    tags: ["v*"]
  workflow_dispatch:

permissions:
  contents: read

env:
  CARGO_TERM_COLOR: never
  RUST_TOOLCHAIN: "1.95.0"
  PYTHON_VERSION: "3.11"

jobs:
  library:
    name: library ${{ matrix.platform }}
    runs-on: ${{ matrix.runner }}
    timeout-minutes: 45
    strategy:
      fail-fast: false
      matrix:
        include:
          - platform: linux64
            runner: ubuntu-24.04
          - platform: aarch64-linux
            runner: ubuntu-24.04-arm
          - platform: win64
            runner: windows-2022
          - platform: x86_64-darwin
            runner: macos-15-intel
          - platform: aarch64-darwin
            runner: macos-15
    defaults:
      run:
        shell: bash
    steps:
      - uses: actions/checkout@v5
      - name: Rust toolchain
        run: |
          rustup toolchain install "$RUST_TOOLCHAIN" --profile minimal
          rustup default "$RUST_TOOLCHAIN"
      - uses: actions/setup-python@v6
        with:
          python-version: ${{ env.PYTHON_VERSION }}
      - name: Python packages
        run: python -m pip install -r scripts/release/requirements.txt -r fmu-build/tools/zig-requirements.txt
      - name: Build the library
        run: cargo xtask fmu --binary-only --out "dist/${{ matrix.platform }}"
      - name: Load it with the C host
        run: |
          library="dist/${{ matrix.platform }}/binaries/${{ matrix.platform }}/phhs"
          guid=$(grep -o 'guid="[^"]*"' modelDescription/modelDescription.xml | head -n 1 | cut -d'"' -f2)
          case "${{ matrix.platform }}" in
            win64)
              # host.c loads the library through dlopen: scripts/release/win32
              # maps it onto LoadLibrary.
              python -m ziglang cc -target x86_64-windows-gnu -std=c11 -O1 -Wall -Wextra -Werror \
                -I scripts/release/win32 -o host.exe tests/c_host/host.c
              ./host.exe "$library.dll" "$guid" data/cycles 200 --no-rss --dp-cycles 3 --reloads 2 \
                modelDescription/modelDescription.xml ;;
            *-darwin)
              cc -std=c11 -O1 -Wall -Wextra -Werror -o host tests/c_host/host.c -ldl -lm
              ./host "$library.dylib" "$guid" data/cycles 200 --no-rss --dp-cycles 3 --reloads 2 \
                modelDescription/modelDescription.xml ;;
            *)
              cc -std=c11 -O1 -Wall -Wextra -Werror -o host tests/c_host/host.c -ldl -lm
              ./host "$library.so" "$guid" data/cycles 200 --dp-cycles 3 --reloads 2 \
                modelDescription/modelDescription.xml ;;
          esac
      - name: Load it with fmpy
        run: |
          # fmpy looks in binaries/linux64 on aarch64 Linux too.
          rename=()
          if [ "${{ matrix.platform }}" = aarch64-linux ]; then rename=(--rename aarch64-linux=linux64); fi
          cargo xtask fmu --merge "dist/${{ matrix.platform }}" "${rename[@]}" --out "dist/single-${{ matrix.platform }}.fmu"
          python scripts/release/reference.py validate-fmu --fmu "dist/single-${{ matrix.platform }}.fmu"
          python scripts/release/reference.py write --fmu "dist/single-${{ matrix.platform }}.fmu" \
            --cycle data/cycles/udds.csv --dir "dist/reference-${{ matrix.platform }}"
      - uses: actions/upload-artifact@v7
        with:
          name: library-${{ matrix.platform }}
          path: |
            dist/${{ matrix.platform }}/modelDescription.xml
            dist/${{ matrix.platform }}/binaries/
          if-no-files-found: error
      - uses: actions/upload-artifact@v7
        with:
          name: debug-${{ matrix.platform }}
          path: dist/${{ matrix.platform }}/debug/
          if-no-files-found: error

  merge:
    name: merge and bundle
    needs: library
    runs-on: ubuntu-24.04
    timeout-minutes: 30
    steps:
      - uses: actions/checkout@v5
      - name: Rust toolchain
        run: |
          rustup toolchain install "$RUST_TOOLCHAIN" --profile minimal
          rustup default "$RUST_TOOLCHAIN"
      - uses: actions/setup-python@v6
        with:
          python-version: ${{ env.PYTHON_VERSION }}
      - uses: actions/download-artifact@v7
        with:
          pattern: library-*
          path: dist
      - name: Merge
        run: |
          cargo xtask fmu --merge dist/library-linux64 dist/library-aarch64-linux dist/library-win64 \
            dist/library-x86_64-darwin dist/library-aarch64-darwin --out dist/phhs.fmu
          # fmpy and the FMI Library look in binaries/linux64 on aarch64 Linux
          # as well: a second FMU carries the aarch64 library there.
          cargo xtask fmu --merge dist/library-aarch64-linux --rename aarch64-linux=linux64 \
            --out dist/phhs-aarch64-linux.fmu
      - name: Validate
        run: |
          python -m pip install -r scripts/release/requirements.txt
          python scripts/release/reference.py validate-fmu --fmu dist/phhs.fmu \
            --platform linux64 --platform win64 --platform darwin64
          python scripts/release/reference.py validate-fmu --fmu dist/phhs-aarch64-linux.fmu
      - name: Release bundle
        run: |
          cargo xtask release --fmu dist/phhs.fmu --out dist/bundle
          version=$(grep -m1 '^version' Cargo.toml | cut -d'"' -f2)
          cp dist/phhs-aarch64-linux.fmu "dist/bundle/phhs-$version-aarch64-linux.fmu"
          (cd dist/bundle && sha256sum "phhs-$version-aarch64-linux.fmu" > "phhs-$version-aarch64-linux.fmu.sha256")
      - uses: actions/upload-artifact@v7
        with:
          name: release-bundle
          path: dist/bundle/
          if-no-files-found: error

  verify:
    name: verify ${{ matrix.runner }}
    needs: merge
    runs-on: ${{ matrix.runner }}
    timeout-minutes: 20
    strategy:
      fail-fast: false
      matrix:
        runner: [ubuntu-24.04, ubuntu-24.04-arm, windows-2022, macos-15-intel, macos-15]
    defaults:
      run:
        shell: bash
    steps:
      - uses: actions/checkout@v5
      - uses: actions/setup-python@v6
        with:
          python-version: ${{ env.PYTHON_VERSION }}
      - uses: actions/download-artifact@v7
        with:
          name: release-bundle
          path: bundle
      - name: Run the released FMU against its reference results
        run: |
          python -m pip install -r scripts/release/requirements.txt
          fmu=$(ls bundle/phhs-*.fmu | grep -v aarch64-linux)
          if [ "${{ matrix.runner }}" = ubuntu-24.04-arm ]; then
            fmu=$(ls bundle/phhs-*-aarch64-linux.fmu)
          fi
          reference=$(dirname "$(find bundle/cross-check -name PHHS_ref.csv | head -n 1)")
          # Other platforms' libms may round the last bits differently.
          python scripts/release/reference.py check --fmu "$fmu" --dir "$reference" --rtol 1e-9

  publish:
    name: publish
    needs: [merge, verify]
    if: startsWith(github.ref, 'refs/tags/v')
    runs-on: ubuntu-24.04
    permissions:
      contents: write
    steps:
      - uses: actions/download-artifact@v7
        with:
          name: release-bundle
          path: bundle
      - uses: actions/download-artifact@v7
        with:
          pattern: debug-*
          path: debug
      - name: Attach to the GitHub release
        env:
          GH_TOKEN: ${{ github.token }}
        run: |
          (cd debug && for dir in debug-*; do tar -czf "../bundle/phhs-${GITHUB_REF_NAME#v}-$dir.tar.gz" -C "$dir" .; done)
          gh release create "$GITHUB_REF_NAME" --repo "$GITHUB_REPOSITORY" --title "$GITHUB_REF_NAME" \
            --notes "The PHHS FMU $GITHUB_REF_NAME: phhs-*.fmu for every platform, its sha256, the CycloneDX SBOM, the cross-check reference results and the debug info of each library." \
            bundle/*.fmu bundle/*.sha256 bundle/*.cdx.json bundle/*.zip bundle/*.tar.gz
