#!/usr/bin/env bash
# Vendor three.js, at the pinned version, into the package for the web page of `ilmshade export`:
# installed from the npm registry into a temporary folder, the files the page uses copied with
# three's LICENSE. Run from the repository root; commit the result.
set -euo pipefail
VERSION=0.170.0
cd "$(dirname "$0")/.."
dest=src/ilmshade/export/vendor/three
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
(cd "$tmp" && npm init -y >/dev/null && npm install --no-audit --no-fund --silent "three@$VERSION")
src="$tmp/node_modules/three"
mkdir -p "$dest"
cp "$src/LICENSE" "$src/build/three.module.min.js" \
   "$src/examples/jsm/controls/OrbitControls.js" \
   "$src/examples/jsm/loaders/GLTFLoader.js" \
   "$src/examples/jsm/utils/BufferGeometryUtils.js" "$dest/"
echo "$VERSION" > "$dest/VERSION"
echo "three.js $VERSION vendored into $dest"
