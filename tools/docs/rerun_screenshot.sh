#!/usr/bin/env bash
# Makes docs/rerun-demo.png: the bundled model on the demo drive (seed 2026, 600 frames) with
# its ground truth, as rerun's own headless viewer draws it (software rendering is enough).
# Needs a build with rerun (`cargo build --release -p vo-engine -p vo-synth --features
# rerun`) and .venv with rerun-sdk (tools/test.sh sets it up).
set -euo pipefail
cd "$(dirname "$0")/../.."
py=.venv/bin/python
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
./target/release/vo-synth --out "$work/seq" --frames 600 --width 384 --height 128 --seed 2026 --quiet
./target/release/vo-infer --model models/deepvo-synth --images "$work/seq/image_2" --out "$work/est.txt" \
  --view-gt "$work/seq/poses.txt" --rerun "$work/demo.rrd"
"$py" - "$work/demo.rbl" <<'PY'
import sys
import rerun.blueprint as rrb
rrb.Blueprint(
    rrb.Horizontal(
        rrb.Spatial2DView(origin="/frames/estimate", name="frame 599 of the demo drive"),
        rrb.Spatial3DView(origin="/world", name="trajectory: estimate (orange), ground truth (green)"),
        # The viewer's start-up notices cover this column; it is cropped away below.
        rrb.TextDocumentView(origin="/notes", name="notices"),
        column_shares=[1, 2, 0.65],
    ),
    rrb.TimePanel(timeline="frame", play_state="following", state="collapsed"),
    rrb.SelectionPanel(state="collapsed"),
    rrb.BlueprintPanel(state="collapsed"),
).save("vo-infer", sys.argv[1])
PY
.venv/bin/rerun --headless --screenshot-to "$work/shot.png" --window-size 1920x600 "$work/demo.rrd" "$work/demo.rbl"
"$py" - "$work/shot.png" docs/rerun-demo.png <<'PY'
import sys
from PIL import Image
im = Image.open(sys.argv[1])
im = im.resize((im.width // 2, im.height // 2), Image.LANCZOS)
im.crop((0, 0, 1570, im.height)).save(sys.argv[2], optimize=True)
PY
echo "wrote docs/rerun-demo.png"
