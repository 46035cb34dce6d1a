#!/usr/bin/env bash
# Copy a study's small outputs (config, per-cell JSON, pooled table and figure) into a
# folder to commit, leaving its checkpoints and demonstrations behind.
set -euo pipefail
SRC=${1:?usage: export_study.sh STUDY_DIR DEST_DIR}
DEST=${2:?usage: export_study.sh STUDY_DIR DEST_DIR}
mkdir -p "$DEST"
cp "$SRC"/config.json "$DEST"/
for f in study.json study.md study.png; do [ -f "$SRC/$f" ] && cp "$SRC/$f" "$DEST"/; done
rm -rf "$DEST/cells" && cp -r "$SRC/cells" "$DEST/cells"
find "$DEST/cells" -name '*.tmp' -delete
echo "exported $(find "$DEST/cells" -name '*.json' | wc -l) cells to $DEST"
