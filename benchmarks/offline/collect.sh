#!/usr/bin/env bash
# collect.sh RUNS_DIR NAME [EXTRA_FILE ...]: on the GPU machine, the small files (JSON, YAML, logs,
# plots/) and a slim run.h5 (benchmarks/slim_h5.py --drop snapshots) of every run folder under
# RUNS_DIR, plus the extra files, into $OUT/NAME.tgz.partXX: 15 MiB parts, since a file coming back
# from the device machine is at most 16 MiB (and at most 8 files come back per call).
# Back here: cat NAME.tgz.part* | tar -xz
set -u
src=$1; name=$2
st=/tmp/collect_$name; rm -rf "$st"; mkdir -p "$st"
for d in "$src"/*/; do
  r=$(basename "$d"); mkdir -p "$st/$r"
  cp "$d"/*.json "$d"/*.yaml "$d"/*.log "$d"/*.txt "$st/$r/" 2>/dev/null
  cp -r "$d/plots" "$st/$r/" 2>/dev/null
  [ -f "$d/run.h5" ] && python3 "$(dirname "$0")/../slim_h5.py" "$d/run.h5" "$st/$r/run.h5" --drop snapshots > /dev/null 2>&1
  [ -f "$d/checkpoint.npz" ] && ls -la "$d/checkpoint.npz" > "$st/$r/checkpoint_size.txt"
done
cp "${@:3}" "$st/" 2>/dev/null
du -sh "$st"/* | head -20
tar -C /tmp -czf /tmp/$name.tgz "collect_$name"
split -b 15m -d /tmp/$name.tgz "$OUT/$name.tgz.part"
ls -la "$OUT"
