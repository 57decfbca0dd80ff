#!/usr/bin/env bash
# The quick profile: every stage of the DVC pipeline on configs/quick.yaml, in minutes, in quick/ (a scratch
# copy of the repository's files with configs/quick.yaml as its params.yaml), so the study's data/, reports/
# and dvc.lock are untouched. Its report, quick/reports/results.md, is stamped "not a result".
#   make quick        (or: bash scripts/quick.sh [dest])
set -euo pipefail
cd "$(dirname "$0")/.."
dest=${1:-quick}
work="$dest.tmp"
rm -rf "$work" && mkdir -p "$work"
# the files git knows (with their working-tree contents), no data, no DVC cache, no lock
git ls-files -z --cached --others --exclude-standard | grep -zv -e '^dvc.lock$' -e "^$dest/" \
    | xargs -0 cp --parents -t "$work"
python scripts/resolve_params.py configs/quick.yaml > "$work/params.yaml"   # the overlay resolved: DVC reads a full file
start=$(date +%s)
(
    cd "$work"
    dvc config --local core.no_scm true   # a copy, not a git checkout
    export PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}"   # the copy's code, whatever dill is installed
    if [ -x /usr/bin/time ]; then /usr/bin/time -v -o reports/time.txt dvc repro --quiet; else dvc repro --quiet; fi
)
rm -rf "$dest" && mv "$work" "$dest"
echo "quick profile: $(( $(date +%s) - start )) s; report: $dest/reports/results.md (not a result)"
[ -f "$dest/reports/time.txt" ] && grep -E "Maximum resident|Elapsed" "$dest/reports/time.txt" | sed 's/^\s*/  /'
exit 0
