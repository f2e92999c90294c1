#!/usr/bin/env bash
# The paced SIL tests beside a CPU hog (docs/sil.md §3.2): one busy process per core at
# ordinary priority (python -c 'while 1: pass'), started here and ended here by PID, and
# N repetitions (default 20) of the three paced tests; prints the pass count of each.
# Exit 0 if every repetition of every test passed. The pytest output of a repetition with a
# failure is kept in $OUT (default a new folder under /tmp), named rep-R.txt.
#   usage: tests/stress_paced.sh [N] [TEST...]   (from the repository root, after make all)
set -u
N=${1:-20}
shift || true
OUT=${OUT:-$(mktemp -d /tmp/stress_paced.XXXXXX)}
mkdir -p "$OUT"
PY=${PY:-.venv/bin/python}
export PYTHONPATH=harness:${CTF_BUILD:-build}/gen/py CTF_BUILD=${CTF_BUILD:-build}
TESTS=(tests/py/test_sil.py::test_iii_paced_run_has_no_overruns
       tests/py/test_sil.py::test_iii_slow_flight_software_shows_overruns
       tests/py/test_robust.py::test_paced_state_outage_hold_safe_nominal)
[ $# -gt 0 ] && TESTS=("$@")
hogs=()
stop_hogs() { for p in "${hogs[@]}"; do kill "$p" 2>/dev/null; done; }
trap stop_hogs EXIT
for _ in $(seq "$(nproc)"); do python3 -c 'while 1: pass' & hogs+=($!); done
echo "stress_paced: $(nproc) CPU hogs (PIDs ${hogs[*]}), $N repetitions of ${#TESTS[@]} tests"
declare -A pass
for t in "${TESTS[@]}"; do pass[$t]=0; done
for r in $(seq "$N"); do
  out=$OUT/rep-$r.txt
  "$PY" -m pytest -q -rA -p no:cacheprovider "${TESTS[@]}" > "$out" 2>&1
  grep -o 'late_ms=[0-9.]*' "$out" | cut -d= -f2 >> "$OUT/late_ms.txt"
  line="repetition $r:"
  for t in "${TESTS[@]}"; do
    if grep -q "^PASSED $t\$" "$out"; then pass[$t]=$((pass[$t] + 1)); line+=" pass"
    else line+=" FAIL"; fi
  done
  echo "$line"
  if [[ $line == *FAIL* ]]; then tail -3 "$out" | sed 's/^/    /'; else rm -f "$out"; fi
done
echo "stress_paced: output of the failed repetitions in $OUT"
echo "stress_paced: largest delay of a plant state behind its schedule (paced_timing):" \
     "$(sort -g "$OUT/late_ms.txt" 2>/dev/null | tail -1) ms"
rc=0
for t in "${TESTS[@]}"; do
  echo "stress_paced: ${t##*::}: ${pass[$t]}/$N passed"
  [ "${pass[$t]}" -eq "$N" ] || rc=1
done
exit $rc
