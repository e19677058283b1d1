#!/bin/bash
# Issue 14 on one GPU, one device call (docs/lab.md, "Sizes, coarse graining and the 80 mm calibration on a GPU"):
#   bash tools/gpu_lab_series.sh
# Four processes side by side, each writing its JSON/log into $OUT (default out/gpu_lab):
#   - acceptance 3: `warpdem lab calibrate` to seed 000's c = 12.056 kPa, phi = 39 deg in the 80 mm box (Hertz soil);
#   - acceptance 4: the shear box's phi against its side (40-160 mm, linear soil) and the triaxial prism at 2 x;
#   - acceptance 5: c and phi of the cohesive soil (Hertz + SJKR 3e6 J/m^3) and of its 1.5 x coarse-grained copy in
#     one 120 x 120 x 60 mm box.
# A series stops starting batches after BUDGET seconds; every process is stopped at LIMIT seconds.
set -u
OUT=${OUT:-out/gpu_lab}; BUDGET=${BUDGET:-380}; LIMIT=${LIMIT:-560}; DEV=${DEV:-cuda:0}
mkdir -p "$OUT"; export PYTHONPATH=$PWD:${PYTHONPATH:-}
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader > "$OUT/card.txt" 2>&1
timeout $LIMIT python3 -m warpdem lab calibrate scenes/lab_shear_ci.usda --target c=12056,phi=39 \
    --free soil.friction,soil.cohesion_energy_density --set contact.normal=hertz --set lab.side=0.08 \
    --seeds 1,2 --verify-seeds 101,102 --max-evaluations 7 --device $DEV -o "$OUT/calibrate_80mm" \
    > "$OUT/calibrate_80mm.log" 2>&1 &
# 6 mm of shear: at 3 mm six of the 120 mm box's eight tests were still rising at the end (CPU, 2026-12-22)
timeout $LIMIT python3 tools/lab_size_series.py --condition linear --sides 0.04,0.08,0.16,0.12 --seeds 2 --device $DEV \
    --displacement 0.006 --budget $BUDGET --out "$OUT/size_linear.json" > "$OUT/size_linear.log" 2>&1 &
timeout $LIMIT python3 tools/lab_triaxial_ci.py --scale 2 --seeds 2 --device $DEV --out "$OUT/triaxial_x2" \
    > "$OUT/triaxial_x2.log" 2>&1 &
timeout $LIMIT python3 tools/lab_size_series.py --condition hertz_sjkr --sides 0.12 --half-height 0.03 \
    --displacement 0.006 --coarse 1.5,1 --seeds 2 --device $DEV --budget $BUDGET --out "$OUT/coarse_hertz_sjkr.json" \
    > "$OUT/coarse_hertz_sjkr.log" 2>&1 &
wait
ls -la "$OUT" > "$OUT/listing.txt"
