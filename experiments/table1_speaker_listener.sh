#!/usr/bin/env bash
# Paper Table 1 (cooperative communication): MADDPG vs DDPG on simple_speaker_listener, the paper's protocol
# (25,000 episodes), 3 seeds each in one vmapped program, then 1000 evaluation episodes per seed.
# Usage: bash experiments/table1_speaker_listener.sh [OUT_DIR]   (run from the repository root after `make venv`)
set -euo pipefail
out=${1:-runs/table1}
py=.venv/bin/python
for algo in maddpg ddpg; do
  $py -m jaxmarl_pe.train scenario=simple_speaker_listener num_seeds=3 good=$algo "run_dir=$out/$algo" progress=false
  $py -m jaxmarl_pe.evaluate "run=$out/$algo" episodes=1000
done
echo "results: $out/{maddpg,ddpg}/eval.json (paper: MADDPG 84.0% / 0.133, DDPG 32.0% / 0.456)"
