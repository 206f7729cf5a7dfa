#!/usr/bin/env bash
# The prototype of examples/prototype.toml from gait search to a design report, every step resumable:
#   1. a scan of the wave's amplitude, frequency and phase lag (64 gaits);
#   2. CMA-ES on the servo's gains and the wave within the servo's rating (RMS torque at most 1/5 of the
#      stall torque, as its maker advises; peak below 1.4 N m), rods within 90 deg of the heading;
#   3. the Pareto front of speed against cost of transport under the same constraints (NSGA-II, its first
#      generation holding the optimiser's best);
#   4. the best constrained gait again with the reference integrator, its figures and its design report.
# Usage: bash examples/prototype_workflow.sh [OUT]   (default OUT: prototype-out; about 3 minutes on 2 cores)
set -euo pipefail
OUT=${1:-prototype-out}
HERE=$(cd "$(dirname "$0")" && pwd)
CONFIG="$HERE/prototype.toml"
KEYS=joints.k,joints.b,drive.A,drive.omega,drive.theta
BOUNDS=(--bounds joints.k=1:20 --bounds joints.b=0.01:0.5 --bounds drive.A=0.2:1.4 --bounds drive.omega=1:10
        --bounds drive.theta=4:6.2)
LIMITS=(--constraint "rms_joint_torque<=0.3" --constraint "peak_joint_torque<=1.4")
mkdir -p "$OUT"

wormsim scan --config "$CONFIG" --grid drive.A=0.3:1.2:4 --grid drive.omega=2:8:4 --grid drive.theta=4.5:5.7:4 \
    --out "$OUT/scan.zarr" --quiet
wormsim plot "$OUT/scan.zarr" --out "$OUT/figures/scan" --force

resume() { [ -e "$1" ] && echo --resume || true; }
wormsim optimize --config "$CONFIG" --method cma --vary "$KEYS" "${BOUNDS[@]}" "${LIMITS[@]}" --start "$OUT/scan.zarr" \
    --max-evals 600 --popsize 12 --out "$OUT/opt" $(resume "$OUT/opt/optimize.json") --quiet
wormsim plot "$OUT/opt" --out "$OUT/figures/opt" --force

wormsim pareto --config "$CONFIG" --objectives mean_speed,cost_of_transport --vary "$KEYS" "${BOUNDS[@]}" \
    "${LIMITS[@]}" --start "$OUT/opt/best.toml" --popsize 20 --max-evals 800 --out "$OUT/pareto" \
    $(resume "$OUT/pareto/pareto.json") --quiet
wormsim plot "$OUT/pareto" --out "$OUT/figures/pareto" --force

wormsim simulate --config "$OUT/opt/best.toml" --set solver.integrator=reference --out "$OUT/best" --force
wormsim plot "$OUT/best" --out "$OUT/figures/best" --force
wormsim report "$OUT/best" --out "$OUT/design.html" --title "Twelve-module worm robot, AX-12A servos" --force
echo "design report: $OUT/design.html"
