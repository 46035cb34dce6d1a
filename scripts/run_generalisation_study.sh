#!/usr/bin/env bash
# The generalisation study (issue 12), in the order its rows matter, so that a study cut
# short by the end of a session has the most important cells; rerun to resume (cells in
# OUT are reused).
#   A: the 1500-step setting (acpl's default before the study) on the five sub-tasks without a push, and the paper's setting, 3 seeds
#   B: seed 0 on two sub-tasks: the 1500-step setting on the push, the contrast frames
#   C: seed 0: twice the training steps on the pushes and pick-spoon, the authors' frame
#      facing the base on the pushes; then the 1500-step setting and the paper on the pushes, seeds 1-2
#   D: everything else in the config (seed-major)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-runs/generalisation}
CFG=studies/generalisation.json
STUDY=".venv/bin/acpl study $CFG --out $OUT"
$STUDY --variants steps-1500 paper --tasks place-cup-on-saucer pour-tea place-teapot pick-spoon stir-spoon
$STUDY --variants steps-1500 global-approach ee-approach --tasks place-cup-on-saucer rotate-grasp-cup --seeds 0
$STUDY --variants steps-3000 --tasks rotate-grasp-cup rotate-grasp-teapot pick-spoon --seeds 0
$STUDY --variants yaw-approach --tasks rotate-grasp-cup rotate-grasp-teapot --seeds 0
$STUDY --variants steps-1500 paper --tasks rotate-grasp-cup rotate-grasp-teapot
$STUDY
