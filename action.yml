# A reusable GitHub Actions composite action: install truck-env and gate a pull request on
# docking success (`truck-env eval` with --min-success and --baseline), JUnit XML uploaded as
# an artifact, the Markdown summary appended to the job summary. ONNX models (.onnx) run in
# Rust without PyTorch; model zips are read with --safe-load unless safe-load is "false". Documented in docs/ci.md; tests/test_gate.py runs
# the eval step's script with a stand-in `truck-env` and checks the command with the real
# parser (the action itself cannot run in this repository's CI).
name: truck-env eval
description: Benchmark controllers on a truck-env suite and fail on a docking-success regression
inputs:
  policy:
    description: named policies or module:function, separated by spaces (fuzzy, fuzzy-tuned, flc-t)
    default: fuzzy
  model:
    description: models to evaluate, separated by spaces; ONNX policies (.onnx, from `truck-env export`, evaluated without PyTorch) or Stable-Baselines3 zips (install PyTorch)
    default: ""
  algo:
    description: the models' algorithm (PPO, SAC, TD3, A2C, DDPG); with safe-load, needed only without a manifest
    default: ""
  mode:
    description: action mode of the models and callables (steer, setpoint, hitch)
    default: ""
  suite:
    description: built-in suite (paper, grid, random, hard)
    default: grid
  episodes:
    description: cases of the random and hard suites
    default: "1000"
  seed:
    description: seed of the random and hard suites
    default: "0"
  dynamics:
    description: paper, kinematic or both, separated by spaces
    default: paper
  tolerance:
    description: docking tolerance preset (standard, strict)
    default: standard
  min-success:
    description: fail if any policy's success rate is below this (empty for no threshold)
    default: ""
  baseline:
    description: a stored truck-env/eval/1 report to gate against (empty for no regression gate)
    default: ""
  alpha:
    description: with baseline, significance level of a drop (McNemar exact, paired)
    default: "0.05"
  max-drop:
    description: with baseline, also fail on any drop in success rate larger than this fraction
    default: ""
  junit:
    description: path of the JUnit XML report (uploaded as an artifact)
    default: truck-env-eval.xml
  artifact-name:
    description: name of the uploaded JUnit artifact (unique per job)
    default: truck-env-eval
  safe-load:
    description: read models with --safe-load (weights only, nothing unpickled); "false" runs whatever the zip contains
    default: "true"
  python-version:
    description: Python for actions/setup-python
    default: "3.11"
  wheel:
    description: a truck-env wheel to install (a path); empty installs truck-env from the package index
    default: ""
  args:
    description: further truck-env eval arguments, separated by spaces
    default: ""
runs:
  using: composite
  steps:
    - uses: actions/setup-python@v5
      with:
        python-version: ${{ inputs.python-version }}
    - name: Install truck-env
      shell: bash
      env:
        TE_WHEEL: ${{ inputs.wheel }}
        TE_MODEL: ${{ inputs.model }}
      run: |
        pkg="${TE_WHEEL:-truck-env}"
        # ONNX models need nothing more (run in Rust); a model zip needs PyTorch.
        for m in $TE_MODEL; do
          case "$m" in *.onnx) ;; *) pkg="${pkg}[sb3]"; break ;; esac
        done
        python -m pip install "$pkg"
    - name: truck-env eval
      id: eval
      shell: bash
      env:
        TE_POLICY: ${{ inputs.policy }}
        TE_MODEL: ${{ inputs.model }}
        TE_ALGO: ${{ inputs.algo }}
        TE_MODE: ${{ inputs.mode }}
        TE_SUITE: ${{ inputs.suite }}
        TE_EPISODES: ${{ inputs.episodes }}
        TE_SEED: ${{ inputs.seed }}
        TE_DYNAMICS: ${{ inputs.dynamics }}
        TE_TOLERANCE: ${{ inputs.tolerance }}
        TE_MIN_SUCCESS: ${{ inputs.min-success }}
        TE_BASELINE: ${{ inputs.baseline }}
        TE_ALPHA: ${{ inputs.alpha }}
        TE_MAX_DROP: ${{ inputs.max-drop }}
        TE_JUNIT: ${{ inputs.junit }}
        TE_SAFE_LOAD: ${{ inputs.safe-load }}
        TE_ARGS: ${{ inputs.args }}
      run: |
        set -euo pipefail
        set -f  # the space-separated lists are words, not globs
        args=(eval --no-progress --suite "$TE_SUITE" --episodes "$TE_EPISODES" --seed "$TE_SEED" --tolerance "$TE_TOLERANCE")
        for p in $TE_POLICY; do args+=(--policy "$p"); done
        zips=0
        for m in $TE_MODEL; do
          args+=(--model "$m")
          case "$m" in *.onnx) ;; *) zips=1 ;; esac
        done
        # ONNX files are data (safe as they are); --safe-load is for model zips.
        if [ "$zips" = 1 ] && [ "$TE_SAFE_LOAD" = "true" ]; then args+=(--safe-load); fi
        for d in $TE_DYNAMICS; do args+=(--dynamics "$d"); done
        if [ -n "$TE_ALGO" ]; then args+=(--algo "$TE_ALGO"); fi
        if [ -n "$TE_MODE" ]; then args+=(--mode "$TE_MODE"); fi
        if [ -n "$TE_MIN_SUCCESS" ]; then args+=(--min-success "$TE_MIN_SUCCESS"); fi
        if [ -n "$TE_BASELINE" ]; then
          args+=(--baseline "$TE_BASELINE" --alpha "$TE_ALPHA")
          if [ -n "$TE_MAX_DROP" ]; then args+=(--max-drop "$TE_MAX_DROP"); fi
        fi
        if [ -n "$TE_JUNIT" ]; then args+=(--junit "$TE_JUNIT"); fi
        for a in $TE_ARGS; do args+=("$a"); done
        echo "truck-env ${args[*]}"
        truck-env "${args[@]}"
    - name: Upload the JUnit report
      if: always() && inputs.junit != ''
      uses: actions/upload-artifact@v4
      with:
        name: ${{ inputs.artifact-name }}
        path: ${{ inputs.junit }}
        if-no-files-found: warn
