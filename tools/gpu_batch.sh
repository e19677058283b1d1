#!/usr/bin/env bash
# One GPU session's measurements, stage by stage, every output into $OUT (the device call's folder).
#
#   source .gpu_b/install.sh && export WARPDEM_PEERS=$PWD/.peers PYTHONPATH=$PWD:$PYTHONPATH
#   bash tools/gpu_batch.sh profile tools      # first call
#   bash tools/gpu_batch.sh sizes sweep tests  # second call, same warm machine
#
# Stages: profile (per-kernel times of T, T_narrow, S 1M; ncu bytes of T and S), tools (case T /
# T_narrow timing with pairs once/twice and reorder off/on, shuffled start; full-length force
# runs), sizes (case S 100k-16M), sweep (the paper-sized sweep run), tests (physics tests on cuda:0),
# check (tests/test_worlds.py, test_pair_paths.py and test_launches.py on cuda:0, the determinism checks),
# batchprof (per-kernel times of the 16-world batch on both contact paths and of case T; the batch against
# the single run over neighbour-list skins), ncu_sections (occupancy, warp stalls, launch figures of the
# contact kernels of T and the batch), ab (the working tree against .base/, a copy of the baseline commit,
# alternated: case T, the 16-world batch, case S 1M), bvh (the engaged sweep's step, the tool BVH by LBVH and
# SAH), reduction (the tool force sum alone for each first-stage fan-in).
# Each stage prints its JSON lines (and a summary) to stdout; details go to $OUT/<stage>_*.
set -u
OUT="${OUT:-/tmp/gpu_out}"
mkdir -p "$OUT"
py=python3
nvidia-smi --query-gpu=name,memory.total,clocks.max.sm --format=csv,noheader
for stage in "$@"; do
    echo "== $stage $(date +%T)"
    case "$stage" in
    profile)
        for c in T T_narrow; do
            $py tools/gpu_kernel_times.py --case $c --warm 200 --steps 200 > "$OUT/kt_$c.json" 2> "$OUT/kt_$c.md"
            tail -1 "$OUT/kt_$c.json" | cut -c1-1500
        done
        $py tools/gpu_kernel_times.py --case S --n 1000000 --warm 200 --steps 200 > "$OUT/kt_S.json" 2> "$OUT/kt_S.md"
        tail -1 "$OUT/kt_S.json" | cut -c1-1500
        for c in T S; do
            bash tools/ncu_bytes.sh "$OUT/ncu_$c.csv" --case $c --n 1000000 --steps 10 --warm 50 > "$OUT/ncu_$c.txt" 2>&1
            grep "^|" "$OUT/ncu_$c.txt"
            rm -f "$OUT"/ncu_$c.ncu-rep "$OUT"/ncu_$c.csv.log
        done
        ;;
    variants)
        $py tools/bench_variants.py kernels --cases S T T_narrow --paths particle slot --registers 0 64 80 \
            --steps 1000 2>&1 | grep '"bench"'
        $py tools/bench_variants.py kernels --cases T T_narrow --paths once --registers 0 --steps 1000 2>&1 | grep '"bench"'
        ;;
    reorder)
        $py tools/bench_variants.py reorder --cases T T_narrow --steps 1000 2>&1 | grep '"bench"'
        ;;
    final)
        $py tools/bench_gpu.py --sizes 1000000 4000000 16000000 2>/dev/null
        $py tools/bench_variants.py kernels --cases S T T_narrow --paths particle slot --registers 0 --steps 1000 2>&1 \
            | grep '"bench"'
        $py tools/bench_variants.py kernels --cases S T --paths particle --registers 64 --steps 1000 2>&1 | grep '"bench"'
        $py tools/bench_gpu.py --only-tool-cases --t-cases T_narrow T --bonded-n 1000000 2>/dev/null
        # (after 25,000 steps the sweep is engaged: at 3,000 it has not reached the soil, tools/BENCHMARKS.md 2026-12-25)
        $py tools/gpu_kernel_times.py --case sweep --warm 25000 --steps 200 > "$OUT/kt_sweep.json" 2> "$OUT/kt_sweep.md"
        grep "^|\|graph" "$OUT/kt_sweep.md"
        ;;
    ncu_t)
        bash tools/ncu_bytes.sh "$OUT/ncu_T.csv" --case T --steps 10 --warm 50 > "$OUT/ncu_T.txt" 2>&1
        grep "^|" "$OUT/ncu_T.txt"; rm -f "$OUT"/ncu_T.ncu-rep "$OUT"/ncu_T.csv.log
        ;;
    tools)
        $py tools/bench_gpu.py --only-tool-cases --pairs-once both --reorder-every 0 500 --t-steps 3000 \
            --bonded-n 1000000 > "$OUT/tools_short.jsonl" 2> "$OUT/tools_short.err"
        cat "$OUT/tools_short.jsonl"
        $py tools/bench_gpu.py --only-tool-cases --t-cases T T_narrow --t-steps 3000 --shuffle 1 \
            --reorder-every 0 500 --bonded-n 0 2>/dev/null
        ;;
    forces)
        $py tools/bench_gpu.py --only-tool-cases --t-cases T_narrow T --bonded-n 1000000 --sweep full > "$OUT/tools_full.jsonl" 2> "$OUT/tools_full.err"
        cat "$OUT/tools_full.jsonl"
        ;;
    sizes)
        $py tools/bench_gpu.py --sizes 100000 1000000 4000000 16000000 > "$OUT/sizes.jsonl" 2> "$OUT/sizes.err"
        cat "$OUT/sizes.jsonl"; tail -8 "$OUT/sizes.err"
        ;;
    sweep)
        $py tools/run_sweep_paper.py --device cuda:0 --out "$OUT/sweep" > "$OUT/sweep.txt" 2>&1
        tail -3 "$OUT/sweep.txt"
        ;;
    tests)
        WARPDEM_TEST_DEVICE=cuda:0 $py -m pytest -q -p no:cacheprovider tests > "$OUT/tests.txt" 2>&1
        grep -E "passed|failed|^FAILED|^ERROR" "$OUT/tests.txt" | tail -25
        ;;
    check)
        WARPDEM_TEST_DEVICE=cuda:0 $py -m pytest -q -p no:cacheprovider -o addopts="" tests/test_worlds.py \
            tests/test_pair_paths.py tests/test_launches.py > "$OUT/check_tests.txt" 2>&1
        tail -3 "$OUT/check_tests.txt"
        $py tools/bench_gpu.py --only-determinism > "$OUT/determinism.jsonl" 2> "$OUT/determinism.err"
        cat "$OUT/determinism.jsonl"
        ;;
    batchprof)
        for path in slot particle; do
            $py tools/gpu_kernel_times.py --case batch --worlds 16 --contact-path $path --warm 200 --steps 200 \
                > "$OUT/kt_batch16_$path.json" 2> "$OUT/kt_batch16_$path.md"
            grep "^|\|graph\|rebuilds" "$OUT/kt_batch16_$path.md"
        done
        $py tools/gpu_kernel_times.py --case T --warm 200 --steps 200 > "$OUT/kt_T.json" 2> "$OUT/kt_T.md"
        grep "^|\|graph\|rebuilds" "$OUT/kt_T.md"
        for path in slot particle; do
            $py tools/bench_batch.py --worlds 1 16 --tools group --no-check --contact-path $path \
                --skins 0.001 0.0015 0.002 0.003 2>/dev/null | cut -c1-700
        done
        for skin in 0.001 0.002; do
            $py tools/gpu_kernel_times.py --case T --skin $skin --warm 200 --steps 1000 2>&1 >/dev/null | grep "graph\|rebuilds"
        done
        ;;
    ncu_sections)
        # occupancy, warp stalls and launch figures of the contact kernel of case T and the 16-world batch
        for c in T batch; do
            ncu --clock-control none --profile-from-start off --kernel-name regex:'contact_forces|slot_forces' \
                --launch-count 2 --section LaunchStats --section Occupancy --section WarpStateStats \
                --section SpeedOfLight --section MemoryWorkloadAnalysis \
                $py tools/gpu_kernel_times.py --case $c --worlds 16 --warm 50 --steps 3 --no-graph-timing \
                > "$OUT/ncu_sections_$c.txt" 2>&1
            grep -E "Kernel|contact|slot|Registers|Occupancy|Warp Cycles|Stall|Throughput|Duration|Block Limit|Active Warps" \
                "$OUT/ncu_sections_$c.txt" | head -60
        done
        ;;
    after)
        # a session's changes on this card: the GPU tests they touch, case T / T_narrow forces against the peers
        WARPDEM_TEST_DEVICE=cuda:0 $py -m pytest -q -p no:cacheprovider -o addopts="" tests/test_worlds.py \
            tests/test_reduction.py tests/test_pair_paths.py > "$OUT/after_tests.txt" 2>&1
        grep -E "^FAILED|^E  |passed|failed" "$OUT/after_tests.txt" | head -30
        $py tools/bench_gpu.py --only-tool-cases --t-cases T_narrow T --bonded-n 0 2>/dev/null | cut -c1-500
        ;;
    bvh)
        # the engaged paper-sized sweep's step with the tool mesh's BVH by Warp's GPU default (lbvh) and by SAH,
        # alternated (tools/probes/sweep_interval.py; interactions.tool.TOOL_BVH_CONSTRUCTOR)
        for bvh in lbvh sah lbvh sah; do
            $py tools/probes/sweep_interval.py --only-far --far 20000 --bvh $bvh 2>/dev/null | grep '"far"'
        done
        ;;
    reduction)
        # the tool force sum alone: the tree method and the strided one for each first-stage fan-in (tools/bench_reduction.py)
        $py tools/bench_reduction.py --device cuda:0
        ;;
    ab)
        # the working tree against .base/ (a copy of the baseline commit's warpdem/ and tools/, carried), alternated
        # on this card: kernel times of case T and the 16-world batch, the batch against one run, case T's forces
        for round in 1 2; do
            for tree in .base .; do
                tag=$([ "$tree" = . ] && echo new || echo base)
                (cd "$tree" && PYTHONPATH=$PWD:$PYTHONPATH $py tools/gpu_kernel_times.py --case T --warm 200 --steps 1000 \
                    > "$OUT/ab_T_${tag}_$round.json" 2> "$OUT/ab_T_${tag}_$round.md")
                echo "-- $tag T round $round"; grep "^| contact\|^| strided\|^| tree\|graph" "$OUT/ab_T_${tag}_$round.md"
                (cd "$tree" && PYTHONPATH=$PWD:$PYTHONPATH $py tools/gpu_kernel_times.py --case batch --worlds 16 \
                    --contact-path particle --warm 200 --steps 300 > "$OUT/ab_b16_${tag}_$round.json" \
                    2> "$OUT/ab_b16_${tag}_$round.md")
                echo "-- $tag batch16 round $round"; grep "^| contact\|^| segmented\|^| strided\|^| tree\|graph" "$OUT/ab_b16_${tag}_$round.md"
                (cd "$tree" && PYTHONPATH=$PWD:$PYTHONPATH $py tools/gpu_kernel_times.py --case S --n 1000000 --warm 200 \
                    --steps 500 > "$OUT/ab_S_${tag}_$round.json" 2> "$OUT/ab_S_${tag}_$round.md")
                echo "-- $tag S 1M round $round"; grep "^| contact\|^| integrate\|graph" "$OUT/ab_S_${tag}_$round.md"
            done
        done
        for tree in .base .; do
            (cd "$tree" && PYTHONPATH=$PWD:$PYTHONPATH $py tools/bench_batch.py --worlds 1 16 --tools group --contact-path particle \
                2>/dev/null | grep summary | cut -c1-900)
        done
        ;;
    *) echo "unknown stage $stage" ;;
    esac
done
echo "== done $(date +%T)"
