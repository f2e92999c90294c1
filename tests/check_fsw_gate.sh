#!/usr/bin/env bash
# check_fsw_gate.sh BUILD_DIR "WARNFLAGS" SRC...
#
# The flight-core allocation and freestanding gate (called by `make fsw-gate`):
#  1. every fsw/core source includes only the core's own headers and the freestanding /
#     libm headers (math.h, float.h, stddef.h, stdint.h, limits.h);
#  2. every source compiles with -ffreestanding (and the project's warning flags, -Werror);
#  3. the undefined symbols of the objects (nm -u) contain none of the forbidden ones
#     (allocator, printf family, stdio) and every one is in the allowed list (a libm
#     subset, and memcpy/memset/memmove that a freestanding compiler may emit);
#  4. a self-test first proves that this checker FAILS on a tiny file that calls malloc
#     (and one that calls printf), so a broken checker cannot pass silently.
# Prints the symbol list. Exit status 0 = pass, 1 = fail, 2 = usage.
set -u

if [ $# -lt 3 ]; then
    echo "usage: $0 BUILD_DIR \"WARNFLAGS\" SRC..." >&2
    exit 2
fi
out=$1
warn=$2
shift 2
srcs=("$@")
CC=${CC:-gcc}
NM=${NM:-nm}

FORBIDDEN="malloc calloc realloc free aligned_alloc posix_memalign memalign valloc pvalloc
strdup strndup printf fprintf sprintf snprintf vprintf vfprintf vsprintf vsnprintf dprintf
puts fputs putchar fputc putc fwrite fread fopen fclose fflush perror exit abort atexit
__stack_chk_fail __printf_chk __fprintf_chk __sprintf_chk __snprintf_chk"
ALLOWED="sqrt exp sin cos tan fabs atan atan2 asin acos log log10 pow cbrt floor ceil fmod
hypot fmin fmax copysign memcpy memset memmove"
ALLOWED_HEADERS="math.h float.h stddef.h stdint.h limits.h"

mkdir -p "$out" || exit 1
# -fno-stack-protector: a distribution default must not add a libc dependency here.
CFLAGS_GATE="$warn -ffreestanding -fno-stack-protector -O2"

in_list() { # word list...
    local w=$1
    shift
    for x in $*; do [ "$x" = "$w" ] && return 0; done
    return 1
}

# check_symbols LABEL OBJ...: prints the symbols the objects need from outside (undefined
# in some object and defined in none); returns 1 on a violation.
check_symbols() {
    local label=$1 bad=0 sym syms defined
    shift
    defined=$(for o in "$@"; do "$NM" --defined-only -P "$o" | awk '{print $1}'; done | sort -u)
    syms=$(for o in "$@"; do "$NM" -u -P "$o" | awk '{print $1}'; done | sort -u |
           comm -23 - <(echo "$defined"))
    echo "$label: external symbols: $(echo $syms)"
    for sym in $syms; do
        if in_list "$sym" $FORBIDDEN; then
            echo "$label: FORBIDDEN symbol: $sym" >&2
            bad=1
        elif ! in_list "$sym" $ALLOWED; then
            echo "$label: symbol not in the allowed list: $sym" >&2
            bad=1
        fi
    done
    return $bad
}

# --- 4. self-test: the checker must reject malloc and printf -------------------------------
tmpd=$(mktemp -d "${TMPDIR:-/tmp}/fsw-gate.XXXXXX") || exit 1
trap 'rm -rf "$tmpd"' EXIT
cat > "$tmpd/neg_malloc.c" <<'C'
#include <stdlib.h>
void *gate_neg(unsigned n);
void *gate_neg(unsigned n) { return malloc(n); }
C
cat > "$tmpd/neg_printf.c" <<'C'
#include <stdio.h>
int gate_neg2(int n);
int gate_neg2(int n) { return printf("%d\n", n); }
C
for neg in neg_malloc neg_printf; do
    if ! $CC $CFLAGS_GATE -c "$tmpd/$neg.c" -o "$tmpd/$neg.o" 2>"$tmpd/$neg.err"; then
        echo "fsw-gate: self-test: cannot compile $neg.c:" >&2
        cat "$tmpd/$neg.err" >&2
        exit 1
    fi
    if check_symbols "self-test $neg" "$tmpd/$neg.o" >/dev/null 2>&1; then
        echo "fsw-gate: self-test FAILED: the checker accepted $neg.c" >&2
        exit 1
    fi
done
echo "fsw-gate: self-test ok (the checker rejects malloc and printf)"

# --- 1. includes --------------------------------------------------------------------------
# The core's directories are those of the given sources; their headers are checked too.
fail=0
dirs=$(for s in "${srcs[@]}"; do dirname "$s"; done | sort -u)
incflags=""
hdrs=()
for d in $dirs; do
    incflags="$incflags -I$d"
    for h in "$d"/*.h; do [ -f "$h" ] && hdrs+=("$h"); done
done
check_includes() { # FILE
    local f=$1 inc h found d
    while IFS= read -r inc; do
        h=$(echo "$inc" | sed -E 's/^[[:space:]]*#[[:space:]]*include[[:space:]]*[<"]([^>"]+)[>"].*/\1/')
        case "$h" in
            ctf_*.h)
                found=0
                for d in $dirs; do [ -f "$d/$h" ] && found=1; done
                [ $found -eq 1 ] || { echo "fsw-gate: $f includes $h, not a core header" >&2; fail=1; } ;;
            *)
                in_list "$h" $ALLOWED_HEADERS ||
                    { echo "fsw-gate: $f includes <$h> (not freestanding/libm)" >&2; fail=1; } ;;
        esac
    done < <(grep -E '^[[:space:]]*#[[:space:]]*include' "$f")
}
for f in "${srcs[@]}" "${hdrs[@]}"; do
    check_includes "$f"
done

# --- 2. freestanding compile --------------------------------------------------------------
objs=()
for s in "${srcs[@]}"; do
    o="$out/$(basename "${s%.c}").o"
    if ! $CC $CFLAGS_GATE $incflags -c "$s" -o "$o"; then
        echo "fsw-gate: $s does not compile with -ffreestanding" >&2
        fail=1
        continue
    fi
    objs+=("$o")
done

# --- 3. symbols -------------------------------------------------------------------------
if [ ${#objs[@]} -eq 0 ]; then
    echo "fsw-gate: no objects" >&2
    exit 1
fi
check_symbols "fsw core (${#objs[@]} objects)" "${objs[@]}" || fail=1

if [ $fail -ne 0 ]; then
    echo "fsw-gate: FAILED" >&2
    exit 1
fi
echo "fsw-gate: passed (${#objs[@]} sources, freestanding, no allocator, libm only)"
