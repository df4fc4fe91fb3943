#!/usr/bin/env bash
# Regenerate the stored mesh references (records here, snapshots under reports/mesh/, which are
# too large to commit: KH 512^2 is 20 MB per snapshot, the blob at n = 8 141 MB (135 MiB), at n = 10 276 MB).
# KH: one thread, about 17 min here; blob n = 8: two threads, about 15 min; blob n = 10: two
# threads, an estimated 40 min on a quiet machine (2.4 x the n = 8 run; it took 81 min on a shared one).
set -euo pipefail
cd "$(dirname "$0")/../.."
mkdir -p reports/mesh
cargo xtask run kh --scheme fvm --n 512 --outputs 2 --threads 1 --force --out reports/mesh/kh-n512
cp reports/mesh/kh-n512/run.json reference/mesh/kh-fvm-n512.json
cargo xtask run blob --scheme fvm --n 8 --threads 2 --force --out reports/mesh/blob-n8
cp reports/mesh/blob-n8/run.json reference/mesh/blob-fvm-n8.json
cargo xtask run blob --scheme fvm --n 10 --threads 2 --force --out reports/mesh/blob-n10
cp reports/mesh/blob-n10/run.json reference/mesh/blob-fvm-n10.json
