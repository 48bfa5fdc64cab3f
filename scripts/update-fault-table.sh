#!/usr/bin/env bash
# Rewrites the fault table of docs/safety.md, between <!-- fault-table:begin --> and <!-- fault-table:end -->, with
# what `softankle faults --markdown` prints (the whole matrix, subject 1, seed 1). The ctest test
# FaultTable.TheDocsTableIsTheBuilds fails when the two differ.
#   scripts/update-fault-table.sh [SOFTANKLE]   (default: build/release/softankle)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
bin="${1:-$root/build/release/softankle}"
doc="$root/docs/safety.md"
begin='<!-- fault-table:begin -->'
end='<!-- fault-table:end -->'

[ -x "$bin" ] || { echo "update-fault-table: no softankle at $bin (build it, or name it)" >&2; exit 2; }
grep -qxF "$begin" "$doc" && grep -qxF "$end" "$doc" ||
  { echo "update-fault-table: $doc lacks the lines '$begin' and '$end'" >&2; exit 2; }

table="$(mktemp)"
out="$(mktemp "$doc.XXXXXX")"
trap 'rm -f "$table" "$out"' EXIT
rc=0
"$bin" faults --markdown --quiet >"$table" || rc=$?
# Exit 1: a scenario failed; the table shows it (FAIL) and is written all the same.
if [ "$rc" -gt 1 ]; then echo "update-fault-table: softankle faults --markdown failed (exit $rc)" >&2; exit "$rc"; fi

awk -v table="$table" -v begin="$begin" -v end="$end" '
  $0 == begin { print; while ((getline line < table) > 0) print line; skip = 1; next }
  $0 == end { skip = 0 }
  !skip { print }' "$doc" >"$out"
chmod --reference="$doc" "$out"
mv "$out" "$doc"
echo "update-fault-table: rewrote the table in $doc ($(grep -c '^| ' "$table") lines)"
[ "$rc" -eq 0 ] || echo "update-fault-table: some scenarios FAIL (see the table)" >&2
exit "$rc"
