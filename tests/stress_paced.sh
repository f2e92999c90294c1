#!/usr/bin/env bash
# The paced SIL tests beside a CPU hog (docs/sil.md §3.2): one busy process per core at
# ordinary priority (python -c 'while 1: pass'), started here and ended here by PID, and
# N repetitions (default 20) of the three paced tests; prints the pass count of each.
# Exit 0 if every repetition of every test passed.
#   usage: tests/stress_paced.sh [N]        (from the repository root, after make all)
set -u
N=${1:-20}
PY=${PY:-.venv/bin/python}
export PYTHONPATH=harness:${CTF_BUILD:-build}/gen/py CTF_BUILD=${CTF_BUILD:-build}
TESTS=(tests/py/test_sil.py::test_iii_paced_run_has_no_overruns
       tests/py/test_sil.py::test_iii_slow_flight_software_shows_overruns
       tests/py/test_robust.py::test_paced_state_outage_hold_safe_nominal)
hogs=()
stop_hogs() { for p in "${hogs[@]}"; do kill "$p" 2>/dev/null; done; }
trap stop_hogs EXIT
for _ in $(seq "$(nproc)"); do python3 -c 'while 1: pass' & hogs+=($!); done
echo "stress_paced: $(nproc) CPU hogs (PIDs ${hogs[*]}), $N repetitions of ${#TESTS[@]} tests"
declare -A pass
for t in "${TESTS[@]}"; do pass[$t]=0; done
out=$(mktemp)
for r in $(seq "$N"); do
  "$PY" -m pytest -q -rA -p no:cacheprovider "${TESTS[@]}" > "$out" 2>&1
  line="repetition $r:"
  for t in "${TESTS[@]}"; do
    if grep -q "^PASSED $t\$" "$out"; then pass[$t]=$((pass[$t] + 1)); line+=" pass"
    else line+=" FAIL"; grep -E "^(FAILED|ERROR) $t" "$out" | head -1; fi
  done
  echo "$line"
done
rm -f "$out"
rc=0
for t in "${TESTS[@]}"; do
  echo "stress_paced: ${t##*::}: ${pass[$t]}/$N passed"
  [ "${pass[$t]}" -eq "$N" ] || rc=1
done
exit $rc
