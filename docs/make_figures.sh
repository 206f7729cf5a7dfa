#!/usr/bin/env sh
# Regenerate every picture in docs/ from a fresh clone (after `python -m pip install -e '.[plot]'`).
# About a minute on 2 cores; the work files go to a temporary directory.
set -eu
cd "$(dirname "$0")/.."
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

wormsim simulate --out "$work/ref"                          # the reference scenario, 30 s
wormsim plot "$work/ref" --out docs/figures                 # Fig. 4 and the other run figures
wormsim plot --baumgarte --out docs/figures                 # Fig. 6
wormsim animate "$work/ref" --out docs/figures/animation_frame.png --t-start 20
wormsim animate "$work/ref" --out docs/worm.gif --t-start 20 --t-end 26.25   # two drive periods

# the paper's five parameters, three values each around Table 1 (243 runs)
wormsim scan --grid joints.k=log:250:1000:3 --grid joints.b=25:75:3 --grid drive.A=1.0:1.6:3 \
    --grid drive.omega=1.5:2.5:3 --grid drive.theta=4.75:5.75:3 --out "$work/scan.zarr"
wormsim plot "$work/scan.zarr" --out docs/figures           # scan_slices.png, scan_max.png
wormsim plot "$work/scan.zarr" --max-rod-angle 90 --out docs/figures/unfolded   # the same without folded gaits

# Nelder-Mead over the same five keys from Table 1
wormsim optimize --max-evals 60 --out "$work/opt"
wormsim plot "$work/opt" --out docs/figures                 # optimisation.png

# the earthworm: peristalsis alone on directional friction, event-driven (~3 s)
wormsim simulate --config examples/earthworm.toml --set solver.integrator=reference --out "$work/earthworm"
wormsim plot "$work/earthworm" --out "$work/earthworm_figures"
cp "$work/earthworm_figures/node_tracks.png" docs/figures/earthworm_tracks.png

# the reference worm held to servos of 15 N m stall torque and 2 rad/s no-load speed
wormsim simulate --set joints.torque_limit=15 --set joints.speed_limit=2 --out "$work/servo"
wormsim plot "$work/servo" --out "$work/servo_figures"
cp "$work/servo_figures/actuator_torques.png" docs/figures/servo_torques.png

# the reference snake (spatial model), seen from above
wormsim simulate --config examples/snake.toml --out "$work/snake"
wormsim plot "$work/snake" --out "$work/snake_figures"
cp "$work/snake_figures/top_view.png" docs/figures/snake_top_view.png
cp "$work/snake_figures/ground_tracks.png" docs/figures/snake_ground_tracks.png
