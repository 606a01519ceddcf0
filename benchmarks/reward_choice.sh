#!/bin/bash
# Usage: bash benchmarks/reward_choice.sh [OUTDIR]  (slampilot installed; about 1 minute)
# One-step policies trained with the paper's trace reward and with the true-error reward, judged
# on the same 180 trials on belief and truth.
cd "$(dirname "$0")/.."
O=${1:-reward-choice-out}; mkdir -p $O
for r in trace true_error; do
  [ -f $O/$r.policy ] || slampilot train --set psdp.m1=400 --set mdp.reward=$r --out $O/$r.policy --workers 2 --quiet
  slampilot evaluate $O/$r.policy --trials 180 --legs 1 --seed 20060515 --json $O/$r.json --quiet > /dev/null
done
O="$O" python - <<'PY'
import json, os
for r in ["trace", "true_error"]:
    d = json.load(open(os.path.join(os.environ["O"], f"{r}.json")))
    c = d["controllers"]
    print(r, {n: {m: round(c[n][m]["mean"], 4) for m in ("pose_uncertainty", "pose_error_sq", "pose_nees", "map_sse")} for n in ("learned", "hand")},
          "fb:", {m: round(d["fraction_better"][m]["value"], 3) for m in ("pose_uncertainty", "pose_error_sq", "map_sse", "map_uncertainty")})
PY
