#!/usr/bin/env bash
# The scaling study's cases (crates/studies/src/scaling.rs, case_scenario)
# as scenario files in DIR: agents on a grid at Table 9.1's density (a
# square of side 100 sqrt(n / 10) m), seed 10, `record = "metrics"`.
#   scripts/scaling-scenarios.sh DIR
set -euo pipefail
dir=${1:?usage: scaling-scenarios.sh DIR}
mkdir -p "$dir"
case_file() { # n m algorithm threads steps name
  local side
  side=$(python3 -c "import math; print(100.0 * math.sqrt($1 / 10.0))")
  cat > "$dir/$6.toml" <<TOML
name = "$6"
seed = 10
steps = $5
algorithm = "$3"
record = "metrics"
threads = $4

[area]
e_min = 0.0
e_max = $side
n_min = 0.0
n_max = $side

[agents]
count = $1
placement = "grid"

[targets]
count = $2
TOML
}
case_file 10 100 gossip 1 300 n10-gossip
case_file 10 100 sync 1 300 n10-sync
for a in gossip sync; do
  for t in 1 2; do
    case_file 1000 100000 "$a" "$t" 11 "n1000-$a-t$t"
  done
done
case_file 10000 1000000 gossip 2 5 n10000
ls "$dir"
