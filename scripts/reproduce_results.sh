#!/usr/bin/env bash
# Every number and figure of docs/results.md comes from these commands (run at the commits that
# page names; on later code they give the later defaults' numbers).
# Each sweep resumes where it stopped (results.sqlite in its folder); delete a folder to redo it.
set -euo pipefail
cd "$(dirname "$0")/.."
TWOLIP=${TWOLIP:-.venv/bin/twolip}
TASKS="TwoPileNim CheckmateTactic StopTheFall ReachForTheStar Chase"

# Figure 3 / A.2 and the main table: the offline methods, 1-10 demonstrations, 10 seeds.
time $TWOLIP curves --tasks $TASKS --methods guided dsl lpp fcn \
  --num-demos 1,2,3,4,5,10 --seeds 10 --generated 10 --jobs 2 --out results/offline --quiet
# The LPP baseline against the LPP anchor, seed by seed (docs/results.md, "Against the LPP anchor").
.venv/bin/python scripts/compare_lpp_anchor.py offline=results/offline/results.sqlite

# The oracle DSL and the guided proposer with 10 demonstrations on 100 generated instances.
time $TWOLIP curves --tasks $TASKS --methods dsl guided \
  --num-demos 10 --seeds 5 --generated 100 --jobs 2 --out results/generated100 --quiet

# Which generated ReachForTheStar layouts the 10-demonstration policies fail (docs/results.md, "100 generated").
time .venv/bin/python studies/diagnose_reach_backoff.py > results/generated100/reach_backoff.txt
# Whether Chase rules of about 20 literals play as well as the learned one (docs/results.md, "100 generated").
time .venv/bin/python studies/diagnose_chase_compact.py > results/generated100/chase_compact.txt

# Figure 2: held-out success against the number of features (oracle DSL program budgets).
time $TWOLIP curves --tasks $TASKS --methods guided dsl:100 dsl:500 \
  dsl:1000 dsl:2000 dsl:5000 --num-demos 10 --seeds 5 --generated 10 \
  --jobs 2 --out results/features --quiet

# Figure 4b (MAP vs mixture) and Figure A.3 (repair-round budget on ReachForTheStar, 10 demos).
time $TWOLIP ablate --tasks $TASKS --num-demos 1,2,3,5,10 --seeds 5 --generated 10 --max-rounds 8 \
  --jobs 2 --out results/ablation --quiet

# Figure 4a: a ReachForTheStar library reused on ReachTheCorner without repair.
time $TWOLIP transfer --seeds 10 --num-demos 10 --generated 10 --jobs 2 --out results/transfer --quiet

# Larger boards (docs/results.md, "Larger boards"; results/larger/README.md) and the oracle's Chase there.
time .venv/bin/python studies/study_larger_boards.py --jobs 2 > results/larger/larger_boards.txt
time .venv/bin/python studies/diagnose_chase_larger.py > results/larger/chase_diagnosis.txt
# The headline cases on four more sets of larger boards (results/larger/board_seeds.csv).
for s in 2027 2028 2029 2030; do
  .venv/bin/python studies/study_larger_boards.py --tasks CheckmateTactic StopTheFall \
    --methods dsl --cases headline --gen-seed $s --arm-name seed$s --out /tmp/board_cs_$s.csv
  .venv/bin/python studies/study_larger_boards.py --tasks Chase --cases ten --gen-seed $s \
    --arm-name seed$s --out /tmp/board_chase_$s.csv
done
{ head -1 /tmp/board_cs_2027.csv
  for s in 2027 2028 2029 2030; do tail -n +2 /tmp/board_cs_$s.csv; tail -n +2 /tmp/board_chase_$s.csv; done
} > results/larger/board_seeds.csv
for s in 2027 2028 2029 2030; do
  .venv/bin/python studies/diagnose_chase_larger.py --gen-seed $s; echo
done > results/larger/chase_diagnosis_seeds.txt
# The LPP baseline beside the oracle on the five board sets (results/larger/README.md, "The LPP baseline on larger boards").
for s in 2026 2027 2028 2029 2030; do
  .venv/bin/python studies/study_larger_boards.py --methods dsl lpp --cases headline \
    --gen-seed $s --arm-name seed$s --out /tmp/lpp_boards_$s.csv
done
{ head -1 /tmp/lpp_boards_2026.csv
  for s in 2026 2027 2028 2029 2030; do tail -n +2 /tmp/lpp_boards_$s.csv; done
} > results/larger/lpp_boards.csv
for s in 2026 2027 2028 2029 2030; do
  .venv/bin/python studies/diagnose_chase_larger.py --method lpp --gen-seed $s; echo
done > results/larger/chase_diagnosis_lpp.txt
for s in $(seq 2031 2040); do
  .venv/bin/python studies/study_larger_boards.py --tasks Chase --methods dsl lpp \
    --cases headline --gen-seed $s --arm-name seed$s --out /tmp/lpp_chase_$s.csv
done
{ head -1 /tmp/lpp_chase_2031.csv
  for s in $(seq 2031 2040); do tail -n +2 /tmp/lpp_chase_$s.csv; done
} > results/larger/lpp_chase_more.csv
# The oracle's Chase with the demonstrations' mirror images (not adopted: 20 vs 22 of 30).
time .venv/bin/python studies/study_larger_boards.py --tasks Chase --methods dsl --cases ten \
  --jobs 1 --arm '{"dataset": {"mirror": true}}' --arm-name oracle-mirror \
  --out results/larger/oracle_mirror_chase.csv

# Which held-out episodes 5 demonstrations can teach (docs/results.md, the 5-demonstration targets).
time .venv/bin/python studies/diagnose_case_coverage.py CheckmateTactic 5 \
  > results/offline/case_coverage_checkmate.txt
time .venv/bin/python studies/diagnose_case_coverage.py Chase 5 > results/offline/case_coverage_chase.txt
# Why ReachForTheStar fails with 5 demonstrations (screen-map-1000 and screen-map-1000-rays, both
# without mirror images, then screen-map-1000-rays-rotations with them).
time { .venv/bin/python studies/diagnose_reach_fewshot.py --mirror never
  .venv/bin/python studies/diagnose_reach_fewshot.py --strategy screen-map-1000-rays \
    --mirror never --guided-only
  .venv/bin/python studies/diagnose_reach_fewshot.py --strategy screen-map-1000-rays-rotations \
    --guided-only; } > results/offline/reach_fewshot.txt

# Why the token-grown rule needs the backup posterior at 10 demonstrations (studies/results/fewshot/).
time .venv/bin/python studies/diagnose_token_abstain.py > studies/results/fewshot/token_abstain.txt
# Which role of the backup posterior helps or costs the oracle's Chase rule (studies/results/fewshot/README.md).
time .venv/bin/python studies/diagnose_backup_ties.py > studies/results/fewshot/backup_ties.txt
