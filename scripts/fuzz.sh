#!/usr/bin/env bash
# The long fuzzing run of the parsers (issue 12), outside CI: builds the fuzz test binaries
# once, then runs them again and again with fresh random seeds and many cases per property
# until CPU_SECONDS of CPU are spent, and prints per property: executions, inputs the parser
# accepted, failures (panics, broken promises, hangs, crashes) and seeds. Exits non-zero if
# anything failed, printing the failing seed and the minimal input proptest found (for a
# crash, which proptest cannot shrink, the input that killed the process).
#
#   bash scripts/fuzz.sh [CPU_SECONDS]      default 3600, the hour the issue asks for
#
# CPU is the user + system time of the test processes (bash's `times` for its children); the
# binaries run one at a time, one property at a time (--test-threads=1), so it is about their
# wall time on one core. Runs under `nice -n 19` (the machine is shared with benchmarks;
# HANDCLAY_FUZZ_NICE=0 to not), each test process limited to 8 GiB of address space so a huge
# allocation fails fast instead of swapping. The same tests run in CI with a fixed seed and a
# few hundred cases each (`cargo test`): see fuzz/src/lib.rs.
set -euo pipefail
cd "$(dirname "$0")/.."

budget=${1:-3600}
if ! [[ "$budget" =~ ^[0-9]+$ ]] || ((budget == 0)); then
    echo "usage: $0 [CPU_SECONDS]  (a positive whole number; default 3600)" >&2
    exit 2
fi
nice_level=${HANDCLAY_FUZZ_NICE:-19}
if [[ -z "${HANDCLAY_FUZZ_NICED:-}" && "$nice_level" != 0 ]]; then
    HANDCLAY_FUZZ_NICED=1 exec nice -n "$nice_level" bash "$0" "$@"
fi

# Crates and their fuzz test targets.
packages=(handclay-config handclay-geometry handclay-carve handclay-clay
    handclay-robot-bridge handclay-rig-node)
logs=$(mktemp -d "${TMPDIR:-/tmp}/handclay-fuzz.XXXXXX")

echo "fuzz: building the fuzz test binaries (test profile, --locked)"
pkg_args=()
for p in "${packages[@]}"; do pkg_args+=(-p "$p"); done
cargo test --locked "${pkg_args[@]}" --test fuzz --test fuzz_config --no-run \
    --message-format=json >"$logs/build.json"
bins=()
crates=()
while IFS= read -r line; do
    exe=$(sed -n 's/.*"executable":"\([^"]*\)".*/\1/p' <<<"$line")
    crate=$(sed -n 's/.*"package_id":"[^"]*#\([^@"]*\)@.*/\1/p' <<<"$line")
    [[ -n "$exe" ]] && bins+=("$exe") && crates+=("${crate:-?}")
done < <(grep '"reason":"compiler-artifact"' "$logs/build.json" |
    grep -E '"name":"(fuzz|fuzz_config)","src_path"')
if ((${#bins[@]} != ${#packages[@]})); then
    echo "fuzz: expected ${#packages[@]} fuzz binaries, the build gave ${#bins[@]}" >&2
    exit 1
fi

# CPU_MS: the children's CPU so far (user + system, ms). `times` must run in this shell: in
# a $(subshell) it would count that subshell's children, none.
cpu_ms() {
    times >"$logs/times"
    CPU_MS=$(tail -n 1 "$logs/times" | awk '{
        t = 0
        for (i = 1; i <= 2; i++) { split($i, a, "m"); sub("s", "", a[2]); t += a[1] * 60 + a[2] }
        printf "%d\n", t * 1000 }')
}

declare -A executions accepted failures seeds crate_of
order=()
round_seeds=()
failed=0
cases=${HANDCLAY_FUZZ_CASES:-2000}
cpu_ms
start_ms=$CPU_MS
spent=0
round=0
echo "fuzz: ${#bins[@]} binaries, budget ${budget} s of CPU, nice ${nice_level}, logs in $logs"
while ((spent < budget * 1000)); do
    round=$((round + 1))
    seed=0x$(od -An -N8 -tx8 /dev/urandom | tr -d ' \n')
    round_seeds+=("$seed")
    cpu_ms
    round_start=$CPU_MS
    echo "fuzz: round $round, seed $seed, $cases cases per property"
    for i in "${!bins[@]}"; do
        bin=${bins[$i]}
        # The properties' lines go to stderr; libtest's own (unterminated "test x ... ") to stdout.
        log="$logs/round$round-${crates[$i]}.log"
        rc=0
        # --foreground: the test stays in this process group, so Ctrl-C reaches it.
        (
            ulimit -v 8388608
            HANDCLAY_FUZZ_SEED=$seed HANDCLAY_FUZZ_CASES=$cases \
                timeout --foreground $((budget + 600)) "$bin" --test-threads=1 --nocapture
        ) >"$log.stdout" 2>"$log" || rc=$?
        # Started properties, and how each ended.
        started=$(sed -n 's/^fuzz \([a-z0-9_]*\): [0-9]* cases, seed .*/\1/p' "$log")
        for name in $started; do
            if [[ -z "${executions[$name]+x}" ]]; then
                order+=("$name")
                executions[$name]=0 accepted[$name]=0 failures[$name]=0 seeds[$name]=0
                crate_of[$name]=${crates[$i]}
            fi
            seeds[$name]=$((seeds[$name] + 1))
            result=$(grep "^fuzz-result $name " "$log" | tail -n 1 || true)
            if [[ -n "$result" ]]; then
                read -r _ _ status n acc _ <<<"$result"
                executions[$name]=$((executions[$name] + n))
                accepted[$name]=$((accepted[$name] + acc))
                if [[ "$status" != ok ]]; then
                    failures[$name]=$((failures[$name] + 1))
                    failed=1
                    echo "fuzz: FAILED: $name (seed $seed):"
                    sed -n "/^fuzz $name: \(FAILED\|HUNG\)/,/reproduces it)/p" "$log" |
                        sed 's/^/    /'
                fi
            else
                # Died with no result line: a crash (say, a failed allocation) or a hang past
                # the timeout. Replay it alone, writing each input down before it runs.
                failures[$name]=$((failures[$name] + 1))
                failed=1
                echo "fuzz: CRASHED: $name (seed $seed, exit $rc); the last lines:"
                tail -n 5 "$log" | sed 's/^/    /'
                (
                    ulimit -v 8388608
                    HANDCLAY_FUZZ_SEED=$seed HANDCLAY_FUZZ_CASES=$cases \
                        HANDCLAY_FUZZ_LAST_INPUT="$logs/$name.input" \
                        timeout --foreground $((budget + 600)) "$bin" --exact "$name" --test-threads=1
                ) >"$logs/$name.replay.log" 2>&1 || true
                echo "    the input it died on (HANDCLAY_FUZZ_SEED=$seed HANDCLAY_FUZZ_CASES=$cases):"
                sed 's/^/    /' "$logs/$name.input" 2>/dev/null || echo "    (none written)"
                echo
            fi
        done
        if ((rc != 0)) && [[ -z "$started" ]]; then
            echo "fuzz: ${crates[$i]}: the test binary failed (exit $rc) before any property:"
            tail -n 20 "$log" | sed 's/^/    /'
            failed=1
        fi
        cpu_ms
        spent=$((CPU_MS - start_ms))
        ((spent < budget * 1000)) || break
    done
    # Rounds of about a twentieth of the budget: fresh seeds often, little time lost to
    # starting processes.
    cpu_ms
    round_ms=$((CPU_MS - round_start))
    if ((round_ms * 20 < budget * 1000 && cases < 10000000)); then
        cases=$((cases * 2))
    fi
done

echo
printf 'fuzz: %d s of CPU in %d rounds (user + system time of the test processes)\n' \
    $((spent / 1000)) "$round"
printf '%-28s %-22s %12s %10s %9s %6s\n' target crate executions accepted failures seeds
total=0
for name in "${order[@]}"; do
    printf '%-28s %-22s %12d %10d %9d %6d\n' "$name" "${crate_of[$name]}" \
        "${executions[$name]}" "${accepted[$name]}" "${failures[$name]}" "${seeds[$name]}"
    total=$((total + executions[$name]))
done
printf '%-28s %-22s %12d\n' total '' "$total"
echo "seeds used (one per round, every property): ${round_seeds[*]}"
if ((failed)); then
    echo "fuzz: FAILURES above; logs kept in $logs" >&2
    exit 1
fi
rm -rf "$logs"
echo "fuzz: no failures"
