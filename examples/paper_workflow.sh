#!/usr/bin/env bash
# The paper's section 4 on the command line: a coarse 5-D scan around Table 1, Nelder-Mead from
# the best grid point without the soft start, then with it, and Nelder-Mead from Table 1 itself.
#
#   bash examples/paper_workflow.sh [OUT_DIR]        (about a minute on 2 cores)
#
# Every step resumes if the script is killed and started again (the same commands, the same
# stores and logs). The grid's centre is Table 1 (k 500, b 50, A 1.3, omega 2, theta 5.25), so
# the scan alone shows whether a neighbouring grid point is faster.
set -euo pipefail
out="${1:-paper-workflow}"
mkdir -p "$out"
box=(--bounds joints.k=250:750 --bounds joints.b=25:75 --bounds drive.A=1.0:1.6
     --bounds drive.omega=1:3 --bounds drive.theta=4.75:5.75)

# 1. the coarse scan, 3^5 = 243 points, without the soft start (the paper added it afterwards)
wormsim scan --set drive.soft_start=0 \
  --grid joints.k=250:750:3 --grid joints.b=25:75:3 --grid drive.A=1.0:1.6:3 \
  --grid drive.omega=1:3:3 --grid drive.theta=4.75:5.75:3 --out "$out/scan.zarr"

# 2. Nelder-Mead from the fastest grid point, in the scan's box, without the soft start
resume=(); [ -f "$out/nm-no-soft-start/optimize.json" ] && resume=(--resume)
wormsim optimize --set drive.soft_start=0 --start "$out/scan.zarr" "${box[@]}" \
  --max-evals 150 --out "$out/nm-no-soft-start" "${resume[@]}"

# 3. the soft start on (a = 1 1/s, the default) and one more optimisation from step 2's optimum
resume=(); [ -f "$out/nm-soft-start/optimize.json" ] && resume=(--resume)
wormsim optimize --start "$out/nm-no-soft-start/best.toml" "${box[@]}" \
  --max-evals 150 --out "$out/nm-soft-start" "${resume[@]}"

# 4. is Table 1 a local optimum? Nelder-Mead started at Table 1, soft start on
resume=(); [ -f "$out/nm-from-table1/optimize.json" ] && resume=(--resume)
wormsim optimize --start table1 "${box[@]}" --max-evals 150 --out "$out/nm-from-table1" "${resume[@]}"

# 5. and the one-at-a-time sensitivity of the mean speed at Table 1
python "$(dirname "$0")/table1_sensitivity.py"
