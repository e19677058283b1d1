#!/bin/bash
# Issue 14 on one GPU, one device call (docs/lab.md, "Sizes, coarse graining and the 80 mm calibration on a GPU"):
#   bash tools/gpu_lab_series.sh
# Four processes side by side, each writing its JSON/log into $OUT (default out/gpu_lab):
#   - acceptance 3: `warpdem lab calibrate` to seed 000's c = 12.056 kPa, phi = 39 deg in the 80 mm box (Hertz soil);
#   - acceptance 4: the shear box's phi against its side (40-160 mm, linear soil) and the triaxial prism at 2 x;
#   - acceptance 5: c and phi of the cohesive soil (Hertz + SJKR 3e6 J/m^3) and of its 1.5 x coarse-grained copy in
#     one 120 x 120 x 60 mm box.
# A series stops starting batches after BUDGET seconds; every process is stopped at LIMIT seconds.
# The default, SERIES=long and SERIES=aspect series found the box-shape guard (warpdem.lab.shear_box.shape_problem,
# 2026-12-22) and predate it: their frictionless boxes wider than twice their height (80 x 30 mm and up) are now
# refused; kept as the record of what was run (docs/lab.md, "The box's shape"). SERIES=platen still runs.
set -u
OUT=${OUT:-out/gpu_lab}; BUDGET=${BUDGET:-380}; LIMIT=${LIMIT:-560}; DEV=${DEV:-cuda:0}
mkdir -p "$OUT"; export PYTHONPATH=$PWD:${PYTHONPATH:-}
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader > "$OUT/card.txt" 2>&1
if [ "${SERIES:-}" = platen ]; then
  # SERIES=platen bash tools/gpu_lab_series.sh: the boxes of the aspect series with rough platens (lid and floor of
  # friction 1.0, lab.platen_friction): does the box's phi stop following its shape?
  for geom in 0.08:0.015 0.12:0.015 0.12:0.0225 0.16:0.015; do
    side=${geom%%:*}; hh=${geom##*:}
    timeout $LIMIT python3 tools/lab_size_series.py --condition linear --sides $side --half-height $hh --seeds 2 \
        --platen-friction 1.0 --device $DEV --displacement ${D:-0.008} --out "$OUT/platen_${side}_$hh.json" \
        > "$OUT/platen_${side}_$hh.log" 2>&1 &
  done
  wait
  exit 0
fi
if [ "${SERIES:-}" = aspect ]; then
  # SERIES=aspect bash tools/gpu_lab_series.sh: the third series (2026-12-22). A frictionless lid carries no shear, so
  # the upper half's trailing wall alone holds the upper soil: the 160 x 160 x 30 mm box gave phi 19.9 deg against
  # 29.0 at 120 x 30 and 30.7 for the 3 x prism. Boxes of side over height 2.7 and 3.6, and the fine cohesive soil.
  for geom in 0.12:0.0225 0.16:0.0225; do
    side=${geom%%:*}; hh=${geom##*:}
    timeout $LIMIT python3 tools/lab_size_series.py --condition linear --sides $side --half-height $hh --seeds 2 \
        --device $DEV --displacement ${D:-0.008} --out "$OUT/size_linear_${side}_$hh.json" \
        > "$OUT/size_linear_${side}_$hh.log" 2>&1 &
  done
  timeout $LIMIT python3 tools/lab_size_series.py --condition hertz_sjkr --sides 0.12 --half-height 0.03 \
      --displacement 0.010 --coarse 1 --seeds 2 --device $DEV --out "$OUT/coarse_hertz_sjkr_1.json" \
      > "$OUT/coarse_hertz_sjkr_1.log" 2>&1 &
  wait
  exit 0
fi
if [ "${SERIES:-}" = long ]; then
  # SERIES=long bash tools/gpu_lab_series.sh: the second series (2026-12-22), each batch its own process.
  # 10 mm of shear in the large boxes (at 6 mm 15 of 16 tests of the 60 mm-high cohesive box were still rising);
  # the 80 mm calibration at 6 mm; the triaxial prism at 3 x at 0.03 m/s (the 2 x prism's strain rate; does its phi stop rising?).
  D=${D:-0.010}
  for side in 0.12 0.16; do
    timeout $LIMIT python3 tools/lab_size_series.py --condition linear --sides $side --seeds 2 --device $DEV \
        --displacement $D --out "$OUT/size_linear_$side.json" > "$OUT/size_linear_$side.log" 2>&1 &
  done
  for f in 1 1.5; do
    timeout $LIMIT python3 tools/lab_size_series.py --condition hertz_sjkr --sides 0.12 --half-height 0.03 \
        --displacement $D --coarse $f --seeds 2 --device $DEV --out "$OUT/coarse_hertz_sjkr_$f.json" \
        > "$OUT/coarse_hertz_sjkr_$f.log" 2>&1 &
  done
  timeout $LIMIT python3 tools/lab_triaxial_ci.py --scale 3 --axial-speed 0.03 --seeds 2 --device $DEV --out "$OUT/triaxial_x3" \
      > "$OUT/triaxial_x3.log" 2>&1 &
  timeout $LIMIT python3 -m warpdem lab calibrate scenes/lab_shear_ci.usda --target c=12056,phi=39 \
      --free soil.friction,soil.cohesion_energy_density --set contact.normal=hertz --set lab.side=0.08 \
      --set lab.displacement=0.006 --seeds 1,2 --verify-seeds 101,102 --max-evaluations 7 --device $DEV \
      -o "$OUT/calibrate_80mm_6mm" > "$OUT/calibrate_80mm_6mm.log" 2>&1 &
  wait
  ls -la "$OUT" > "$OUT/listing.txt"
  exit 0
fi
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
