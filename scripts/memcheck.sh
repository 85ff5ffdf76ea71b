#!/usr/bin/env bash
# Memory checks of the FMU through its C ABI, from the C host in
# tests/c_host/host.c, on the RELEASE cdylib (the binary an FMU ships):
#
# 1. natively: a whole UDDS run in the fixed mode (13 690 steps of 0.1 s),
#    whole UDDS and JP 10-15 runs in dpSchedule and dpPolicy, a master that
#    adds its step sizes (3000 x 0.1 s and 10^5 x 0.01 s, each closing on the
#    stop time with its residual step) in every mode, FMU states cut inside a
#    stage continued in a second instance, fmi2Reset after fmi2Error, 10 000
#    instantiate/free cycles and 30 DP instantiate/step/free cycles (each
#    decoding its tables, with FMU state restored in a second instance) with
#    the resident set measured before and after, and five unload/reload
#    rounds that use every mode in each load and check that dlclose really
#    unloads the library;
# 2. the same under valgrind memcheck, which fails on any invalid access, on
#    definite or indirect leaks, and unless nothing at all is in use at exit
#    (about a minute for the 10 000 cycles).
#
# usage: scripts/memcheck.sh [--cycles N] [--dp-cycles N] [--reloads N] [--library PATH]
#   --cycles N      fixed-mode instantiate/free cycles under valgrind (default 10000)
#   --dp-cycles N   DP-mode instantiate/step/free cycles under valgrind (default 30)
#   --reloads N     unload/reload rounds under valgrind (default 5)
#   --library PATH  check this shared library (for instance the one unpacked
#                   from target/fmu/phhs.fmu) instead of building target/release.
set -euo pipefail
cd "$(dirname "$0")/.."

cycles_valgrind=10000
dp_cycles_valgrind=30
reloads_valgrind=5
library=""
while [ $# -gt 0 ]; do
    case "$1" in
        --cycles) cycles_valgrind="$2"; shift ;;
        --dp-cycles) dp_cycles_valgrind="$2"; shift ;;
        --reloads) reloads_valgrind="$2"; shift ;;
        --library) library="$2"; shift ;;
        *) echo "usage: $0 [--cycles N] [--dp-cycles N] [--reloads N] [--library PATH]" >&2; exit 2 ;;
    esac
    shift
done

target_dir="${CARGO_TARGET_DIR:-target}"
if [ -z "$library" ]; then
    cargo build --quiet --release --lib --package phhs
    library="$target_dir/release/libphhs.so"
fi
description=modelDescription/modelDescription.xml
guid=$(grep -o 'guid="[^"]*"' "$description" | head -n 1 | cut -d'"' -f2)
cycle_dir=data/cycles

host="$target_dir/c_host/host"
mkdir -p "$(dirname "$host")"
gcc -std=c11 -O1 -g -Wall -Wextra -Werror -o "$host" tests/c_host/host.c -ldl -lm

echo "memcheck: native run, 10000 cycles, 30 DP cycles, 5 reloads ($library)"
"$host" "$library" "$guid" "$cycle_dir" 10000 --dp-cycles 30 --reloads 5 "$description"

if ! command -v valgrind >/dev/null 2>&1; then
    echo "memcheck: valgrind is not installed (apt-get install valgrind)" >&2
    exit 1
fi
echo "memcheck: valgrind memcheck, $cycles_valgrind cycles, $dp_cycles_valgrind DP cycles, $reloads_valgrind reloads"
log="$target_dir/c_host/valgrind.log"
status=0
# --keep-debuginfo: the host unloads the library, and the report needs its symbols.
valgrind --tool=memcheck --error-exitcode=1 --leak-check=full \
    --errors-for-leak-kinds=definite,indirect --show-leak-kinds=definite,indirect \
    --track-origins=yes --keep-debuginfo=yes \
    --log-file="$log" \
    "$host" "$library" "$guid" "$cycle_dir" "$cycles_valgrind" --no-rss \
    --dp-cycles "$dp_cycles_valgrind" --reloads "$reloads_valgrind" "$description" || status=$?
grep -E "ERROR SUMMARY|definitely lost:|indirectly lost:|possibly lost:|still reachable:|suppressed:|in use at exit|All heap blocks were freed" "$log" | sed 's/^==[0-9]*== /memcheck: /'
# The library was unloaded before exit, so anything still allocated is lost
# for good: the host frees all of its own, and so must the FMU.
if [ "$status" -eq 0 ] && ! grep -qE "in use at exit: 0 bytes in 0 blocks|All heap blocks were freed" "$log"; then
    echo "memcheck: memory still in use at exit" >&2
    status=1
fi
if [ "$status" -ne 0 ]; then
    echo "memcheck: FAILED, see $log" >&2
    exit "$status"
fi
echo "memcheck: ok"
